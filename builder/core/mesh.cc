#include "builder/core/mesh.h"

namespace mm {

void TriMesh::Append(const TriMesh& other) {
  const bool colors_ok = has_colors() == other.has_colors() || positions_mm.empty();
  const bool uv_ok = (surface_uv.size() == positions_mm.size()) && other.surface_uv.size() == other.positions_mm.size();
  const bool part_ok =
      (triangle_part.size() == triangles.size()) && other.triangle_part.size() == other.triangles.size();
  const bool was_empty = positions_mm.empty();
  const int offset = static_cast<int>(positions_mm.size());
  positions_mm.insert(positions_mm.end(), other.positions_mm.begin(), other.positions_mm.end());
  for (const Eigen::Vector3i& t : other.triangles) triangles.push_back(t + Eigen::Vector3i::Constant(offset));
  if (colors_ok && other.has_colors()) {
    colors.insert(colors.end(), other.colors.begin(), other.colors.end());
  } else {
    colors.clear();
  }
  if (uv_ok || was_empty) {
    surface_uv.insert(surface_uv.end(), other.surface_uv.begin(), other.surface_uv.end());
  } else {
    surface_uv.clear();
  }
  if (part_ok || was_empty) {
    triangle_part.insert(triangle_part.end(), other.triangle_part.begin(), other.triangle_part.end());
  } else {
    triangle_part.clear();
  }
  // Texture mapping is not merged (meshes from files are never appended).
  texcoords.clear();
  triangle_texcoords.clear();
  texture.release();
}

}  // namespace mm
