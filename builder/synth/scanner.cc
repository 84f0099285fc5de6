#include "builder/synth/scanner.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "builder/synth/synth_random.h"
#include "builder/core/cylindrical_raycast.h"
#include "formats/error.h"
#include "formats/options.h"
#include "formats/units.h"

namespace mm {

void ScannerOptions::Check() const {
  const OptionChecker check("ScannerOptions");
  if (rows < 8) check.Reject("rows", rows, "must be >= 8");
  if (columns < 8) check.Reject("columns", columns, "must be >= 8");
  if (!(mm_per_h_step > 0)) check.Reject("mm_per_h_step", mm_per_h_step, "must be > 0");
  if (!(radius_noise_mm >= 0)) check.Reject("radius_noise_mm", radius_noise_mm, "must be >= 0");
  if (!(min_incidence_cos >= 0 && min_incidence_cos <= 1)) check.Reject("min_incidence_cos", min_incidence_cos, "must be in 0..1");
  if (!(min_signal >= 0)) check.Reject("min_signal", min_signal, "must be >= 0");
  if (!(camera_elevation_deg >= 0 && camera_elevation_deg < 80)) {
    check.Reject("camera_elevation_deg", camera_elevation_deg, "must be in 0..80");
  }
  if (!(camera_distance_mm > 0)) check.Reject("camera_distance_mm", camera_distance_mm, "must be > 0");
  if (!(shading >= 0 && shading <= 1)) check.Reject("shading", shading, "must be in 0..1");
}

ScanResult ScanMesh(const TriMesh& mesh, const ScannerOptions& options) {
  options.Check();
  const int H = options.rows, W = options.columns;
  const double dh = options.mm_per_h_step;
  const double dphi = 2.0 * kPi / W;
  const Eigen::Vector3d origin = options.axis_origin_mm.cast<double>();
  const bool with_truth = mesh.surface_uv.size() == mesh.positions_mm.size() &&
                          mesh.triangle_part.size() == mesh.triangles.size();

  // The outermost hit of every pixel's radial ray (builder/core/cylindrical_raycast.h).
  const CylinderGrid grid{H, W, dh, dphi, origin};
  const CylindricalHits hits = RaycastCylindrical(mesh, grid);
  const std::size_t n_pix = static_cast<std::size_t>(H) * W;
  const std::vector<double>& best_t = hits.radius_mm;
  const std::vector<int>& best_tri = hits.triangle;
  const std::vector<float>& best_b1 = hits.b1;
  const std::vector<float>& best_b2 = hits.b2;
  const std::vector<double>& col_sin = hits.col_sin;
  const std::vector<double>& col_cos = hits.col_cos;

  ScanResult result;
  CylindricalScan& scan = result.scan;
  scan.Resize(H, W);
  scan.mm_per_h_step = options.mm_per_h_step;
  scan.radians_per_phi_step = static_cast<float>(dphi);
  scan.axis_origin_mm = options.axis_origin_mm;
  ScanGroundTruth& truth = result.truth;
  truth.height = H;
  truth.width = W;
  truth.part.assign(n_pix, 0);
  truth.u.assign(n_pix, 0.0f);
  truth.v.assign(n_pix, 0.0f);
  truth.radius_mm.assign(n_pix, 0.0f);

  std::vector<double> incidence(n_pix, 0.0);
  std::vector<Eigen::Vector3f> albedo(n_pix, Eigen::Vector3f::Zero());
  for (std::size_t idx = 0; idx < n_pix; ++idx) {
    const int f = best_tri[idx];
    if (f < 0) continue;
    ++result.stats.hits;
    const Eigen::Vector3i& tri = mesh.triangles[static_cast<std::size_t>(f)];
    const float b1 = best_b1[idx], b2 = best_b2[idx], b0 = 1.0f - b1 - b2;
    const Eigen::Vector3d p0 = mesh.positions_mm[static_cast<std::size_t>(tri[0])].cast<double>();
    const Eigen::Vector3d n = (mesh.positions_mm[static_cast<std::size_t>(tri[1])].cast<double>() - p0)
                                  .cross(mesh.positions_mm[static_cast<std::size_t>(tri[2])].cast<double>() - p0)
                                  .normalized();
    const int j = static_cast<int>(idx % static_cast<std::size_t>(W));
    const Eigen::Vector3d d(col_sin[static_cast<std::size_t>(j)], 0, col_cos[static_cast<std::size_t>(j)]);
    incidence[idx] = std::abs(n.dot(d));
    truth.radius_mm[idx] = static_cast<float>(best_t[idx]);
    if (mesh.has_colors()) {
      albedo[idx] = b0 * mesh.colors[static_cast<std::size_t>(tri[0])] + b1 * mesh.colors[static_cast<std::size_t>(tri[1])] +
                    b2 * mesh.colors[static_cast<std::size_t>(tri[2])];
    } else {
      albedo[idx] = Eigen::Vector3f::Constant(0.6f);
    }
    if (with_truth) {
      truth.part[idx] = mesh.triangle_part[static_cast<std::size_t>(f)];
      Eigen::Vector2f uv[3];
      for (int k = 0; k < 3; ++k) uv[k] = mesh.surface_uv[static_cast<std::size_t>(tri[k])];
      // Unwrap the periodic azimuth coordinate of skin triangles at the seam.
      for (int k = 1; k < 3; ++k) {
        if (uv[k].x() - uv[0].x() > kPi) uv[k].x() -= static_cast<float>(2 * kPi);
        if (uv[k].x() - uv[0].x() < -kPi) uv[k].x() += static_cast<float>(2 * kPi);
      }
      Eigen::Vector2f s = b0 * uv[0] + b1 * uv[1] + b2 * uv[2];
      if (s.x() < -kPi && truth.part[idx] <= 2) s.x() += static_cast<float>(2 * kPi);
      if (s.x() >= kPi && truth.part[idx] <= 2) s.x() -= static_cast<float>(2 * kPi);
      truth.u[idx] = s.x();
      truth.v[idx] = s.y();
    }
  }

  // Camera views from above and below the laser (same azimuth): a lit point with no clear line of sight
  // to either view gives no data. The test runs in the column's own (h, r) profile.
  const double elev = options.camera_elevation_deg * kPi / 180.0;
  std::vector<float> col_max(static_cast<std::size_t>(W), 0.0f);
  for (std::size_t idx = 0; idx < n_pix; ++idx) {
    if (best_t[idx] > 0) {
      float& m = col_max[idx % static_cast<std::size_t>(W)];
      m = std::max(m, static_cast<float>(best_t[idx]));
    }
  }
  auto visible_from = [&](int i, int j, double r0, int direction) {
    const double cam_h = (H / 2.0 - i) * dh + direction * options.camera_distance_mm * std::sin(elev);
    const double cam_r = options.camera_distance_mm * std::cos(elev);
    const double h0 = (H / 2.0 - i) * dh;
    const double slope = (cam_r - r0) / (cam_h - h0);  // radius change per mm of height along the sight line
    for (int k = i - direction;; k -= direction) {
      if (k < 0 || k >= H) return true;
      const double h = (H / 2.0 - k) * dh;
      const double r_line = r0 + (h - h0) * slope;
      if (r_line > col_max[static_cast<std::size_t>(j)] + 0.5) return true;
      const std::size_t idx = static_cast<std::size_t>(k) * W + j;
      if (best_t[idx] > r_line + 0.4) return false;
    }
  };

  Rng noise(options.noise_seed);
  const double shade = options.shading;
  for (int i = 0; i < H; ++i) {
    for (int j = 0; j < W; ++j) {
      const std::size_t idx = static_cast<std::size_t>(i) * W + j;
      // One normal deviate per pixel, hit or not, so the noise field does not depend on the content.
      const double eps = noise.Normal() * options.radius_noise_mm;
      if (best_tri[idx] < 0) continue;
      const double cosi = incidence[idx];
      const Eigen::Vector3f& c = albedo[idx];
      const double lum = 0.2126 * c.x() + 0.7152 * c.y() + 0.0722 * c.z();
      if (cosi < options.min_incidence_cos) {
        ++result.stats.grazing;
        continue;
      }
      if (lum * cosi < options.min_signal) {
        ++result.stats.dark;
        continue;
      }
      if (options.camera_elevation_deg > 0) {
        const double r0 = best_t[idx];
        if (!visible_from(i, j, r0, +1) && !visible_from(i, j, r0, -1)) {
          ++result.stats.occluded;
          continue;
        }
      }
      ++result.stats.valid;
      scan.valid[idx] = 1;
      scan.radius_mm[idx] = static_cast<float>(best_t[idx] + eps);
      const double light = (1.0 - shade) + shade * cosi;
      scan.red[idx] = static_cast<float>(std::min(1.0, c.x() * light));
      scan.green[idx] = static_cast<float>(std::min(1.0, c.y() * light));
      scan.blue[idx] = static_cast<float>(std::min(1.0, c.z() * light));
    }
  }
  return result;
}

}  // namespace mm
