// A triangle mesh as the builder uses it: positions in mm, optional per-vertex colours, optional texture
// coordinates with a texture image, and (for the synthetic head) per-vertex generator surface coordinates
// and per-triangle part ids that make every correspondence known (docs/SYNTH.md).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

namespace mm {

struct TriMesh {
  std::vector<Eigen::Vector3f> positions_mm;  // #V by 3
  std::vector<Eigen::Vector3i> triangles;     // #F by 3, vertex indices, counter-clockwise seen from outside
  std::vector<Eigen::Vector3f> colors;        // #V by 3 (linear RGB 0..1) or empty

  // Texture mapping (optional): #T texture coordinates (u right, v up, 0..1), #F corner indices into them,
  // and the image (CV_8UC3 BGR as cv::imread gives it, sRGB encoded).
  std::vector<Eigen::Vector2f> texcoords;
  std::vector<Eigen::Vector3i> triangle_texcoords;
  cv::Mat texture;

  // Synthetic meshes only: generator surface coordinates per vertex and a part id per triangle
  // (builder/synth/head_model.h: SurfacePart). Empty for meshes read from files.
  std::vector<Eigen::Vector2f> surface_uv;  // #V by 2
  std::vector<std::uint8_t> triangle_part;  // #F

  std::size_t vertex_count() const { return positions_mm.size(); }
  bool has_colors() const { return colors.size() == positions_mm.size() && !colors.empty(); }
  bool has_texture() const {
    return !texture.empty() && !texcoords.empty() && triangle_texcoords.size() == triangles.size();
  }
  // Appends `other` (indices shifted); optional channels are kept only when both meshes have them.
  void Append(const TriMesh& other);
};

}  // namespace mm
