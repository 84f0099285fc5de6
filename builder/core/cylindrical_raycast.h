// A cylindrical renderer of a triangle mesh: for each (h, phi) step of a cylinder grid, the outermost point
// of the mesh on the radial ray from the vertical axis, as the laser of seed paper section 2.1 reaches it
// first from outside. The synthetic scanner (builder/synth/scanner.h) adds its measurement model to these
// hits; the bootstrapping (builder/correspondence/correspondence.h) renders its linear combination of
// section 2.3 with it.
#pragma once

#include <vector>

#include "builder/core/cylinder.h"
#include "builder/core/mesh.h"
#include "formats/scan.h"

namespace mm {

// The outermost hit of every pixel's ray (row-major, index row * columns + col).
struct CylindricalHits {
  CylinderGrid grid;
  std::vector<double> radius_mm;         // distance from the axis of the hit, -1 = the ray misses the mesh
  std::vector<int> triangle;             // index into the mesh's triangles, -1 = miss
  std::vector<float> b1, b2;             // barycentric coordinates of the hit for vertices 1 and 2
  std::vector<double> col_sin, col_cos;  // sin and cos of each column's azimuth (the ray direction)

  Eigen::Vector3d RayDirection(int col) const {
    return {col_sin[static_cast<std::size_t>(col)], 0.0, col_cos[static_cast<std::size_t>(col)]};
  }
};

// Rasterises every triangle in (row, column) space and intersects the pixels' radial rays exactly
// (Moller-Trumbore), keeping the outermost hit. Mesh positions are in the grid's scanner frame (mm).
CylindricalHits RaycastCylindrical(const TriMesh& mesh, const CylinderGrid& grid);

// A noise-free cylindrical scan of the mesh: every hit pixel valid with the hit's radius and the mesh colour
// interpolated there (clamped to 1; 0.6 grey where the mesh has no colours); grid and steps from `like`.
CylindricalScan RenderCylindricalScan(const TriMesh& mesh, const CylindricalScan& like);

}  // namespace mm
