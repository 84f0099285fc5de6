#include "builder/core/cylindrical_raycast.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "formats/units.h"

namespace mm {
namespace {

// One triangle, relative to the axis origin, with its pixel footprint.
struct TriangleFootprint {
  Eigen::Vector3d p0, e1, e2;  // first vertex and the two edges (mm, axis-relative)
  int row_first = 0, row_last = -1;
  int col_first = 0, col_last = -1;  // may run past the seam: wrapped per pixel
};

// The rows and (unwrapped) columns the triangle can cover; false for a degenerate triangle.
bool Footprint(const TriMesh& mesh, const Eigen::Vector3i& tri, const CylinderGrid& grid, TriangleFootprint* out) {
  const int H = grid.rows, W = grid.columns;
  Eigen::Vector3d p[3];
  double row[3], col[3], rad[3];
  for (int k = 0; k < 3; ++k) {
    p[k] = mesh.positions_mm[static_cast<std::size_t>(tri[k])].cast<double>() - grid.axis_origin_mm;
    rad[k] = AxisDistance(p[k]);
    const Eigen::Vector2d pixel = grid.PixelOfAxisRelative(p[k]);
    row[k] = pixel.x();
    col[k] = pixel.y();
  }
  out->p0 = p[0];
  out->e1 = p[1] - p[0];
  out->e2 = p[2] - p[0];
  if (out->e1.cross(out->e2).squaredNorm() < 1e-16) return false;
  const double r_min = std::min({rad[0], rad[1], rad[2]});
  double c_lo = std::min({col[0], col[1], col[2]}), c_hi = std::max({col[0], col[1], col[2]});
  if (c_hi - c_lo > W / 2.0) {  // straddles the seam at the back: unwrap
    for (double& c : col) {
      if (c < W / 2.0) c += W;
    }
    c_lo = std::min({col[0], col[1], col[2]});
    c_hi = std::max({col[0], col[1], col[2]});
  }
  if (r_min < 2.0 || c_hi - c_lo > W / 8.0) {  // near the axis: the azimuth range is unreliable
    c_lo = 0;
    c_hi = W - 1;
  }
  out->row_first = std::max(0, static_cast<int>(std::ceil(std::min({row[0], row[1], row[2]}) - 1e-9)));
  out->row_last = std::min(H - 1, static_cast<int>(std::floor(std::max({row[0], row[1], row[2]}) + 1e-9)));
  out->col_first = static_cast<int>(std::ceil(c_lo - 1e-9));
  out->col_last = static_cast<int>(std::floor(c_hi + 1e-9));
  return true;
}

// Intersects the footprint's rays with the triangle (Moller-Trumbore) and keeps the outermost hits.
void IntersectFootprint(const TriangleFootprint& t, int triangle_index, CylindricalHits* hits) {
  const CylinderGrid& grid = hits->grid;
  const int W = grid.columns;
  for (int i = t.row_first; i <= t.row_last; ++i) {
    const double h = grid.HeightOfRow(i);
    for (int jj = t.col_first; jj <= t.col_last; ++jj) {
      const int j = ((jj % W) + W) % W;
      const Eigen::Vector3d d = hits->RayDirection(j);
      const Eigen::Vector3d o(0, h, 0);
      const Eigen::Vector3d pv = d.cross(t.e2);
      const double det = t.e1.dot(pv);
      if (std::abs(det) < 1e-14) continue;
      const double inv = 1.0 / det;
      const Eigen::Vector3d tv = o - t.p0;
      const double b1 = tv.dot(pv) * inv;
      if (b1 < -1e-9 || b1 > 1 + 1e-9) continue;
      const Eigen::Vector3d qv = tv.cross(t.e1);
      const double b2 = d.dot(qv) * inv;
      if (b2 < -1e-9 || b1 + b2 > 1 + 1e-9) continue;
      const double dist = t.e2.dot(qv) * inv;
      const std::size_t idx = static_cast<std::size_t>(i) * W + j;
      if (dist > 0 && dist > hits->radius_mm[idx]) {
        hits->radius_mm[idx] = dist;
        hits->triangle[idx] = triangle_index;
        hits->b1[idx] = static_cast<float>(b1);
        hits->b2[idx] = static_cast<float>(b2);
      }
    }
  }
}

}  // namespace

CylindricalHits RaycastCylindrical(const TriMesh& mesh, const CylinderGrid& grid) {
  CylindricalHits hits;
  hits.grid = grid;
  const int W = grid.columns;
  hits.col_sin.resize(static_cast<std::size_t>(W));
  hits.col_cos.resize(static_cast<std::size_t>(W));
  for (int j = 0; j < W; ++j) {
    const double phi = grid.AzimuthOfColumn(j);
    hits.col_sin[static_cast<std::size_t>(j)] = std::sin(phi);
    hits.col_cos[static_cast<std::size_t>(j)] = std::cos(phi);
  }
  const std::size_t n_pix = static_cast<std::size_t>(grid.rows) * W;
  hits.radius_mm.assign(n_pix, -1.0);
  hits.triangle.assign(n_pix, -1);
  hits.b1.assign(n_pix, 0.0f);
  hits.b2.assign(n_pix, 0.0f);
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    TriangleFootprint footprint;
    if (Footprint(mesh, mesh.triangles[f], grid, &footprint)) {
      IntersectFootprint(footprint, static_cast<int>(f), &hits);
    }
  }
  return hits;
}

CylindricalScan RenderCylindricalScan(const TriMesh& mesh, const CylindricalScan& like) {
  CylinderGrid grid = CylinderGrid::Of(like);
  grid.radians_per_phi_step = 2.0 * kPi / like.width;  // the scanner's own step
  const CylindricalHits hits = RaycastCylindrical(mesh, grid);
  CylindricalScan scan;
  scan.Resize(like.height, like.width);
  scan.mm_per_h_step = like.mm_per_h_step;
  scan.radians_per_phi_step = static_cast<float>(grid.radians_per_phi_step);
  scan.axis_origin_mm = like.axis_origin_mm;
  for (std::size_t idx = 0; idx < hits.triangle.size(); ++idx) {
    const int f = hits.triangle[idx];
    if (f < 0) continue;
    const Eigen::Vector3i& tri = mesh.triangles[static_cast<std::size_t>(f)];
    const float b1 = hits.b1[idx], b2 = hits.b2[idx], b0 = 1.0f - b1 - b2;
    Eigen::Vector3f c = Eigen::Vector3f::Constant(0.6f);
    if (mesh.has_colors()) {
      c = b0 * mesh.colors[static_cast<std::size_t>(tri[0])] + b1 * mesh.colors[static_cast<std::size_t>(tri[1])] +
          b2 * mesh.colors[static_cast<std::size_t>(tri[2])];
    }
    scan.valid[idx] = 1;
    scan.radius_mm[idx] = static_cast<float>(hits.radius_mm[idx]);
    scan.red[idx] = static_cast<float>(std::min(1.0, static_cast<double>(c.x())));
    scan.green[idx] = static_cast<float>(std::min(1.0, static_cast<double>(c.y())));
    scan.blue[idx] = static_cast<float>(std::min(1.0, static_cast<double>(c.z())));
  }
  return scan;
}

}  // namespace mm
