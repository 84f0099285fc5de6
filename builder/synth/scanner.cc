#include "builder/synth/scanner.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "builder/core/cylindrical_raycast.h"
#include "builder/synth/synth_random.h"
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
  if (!(min_incidence_cos >= 0 && min_incidence_cos <= 1))
    check.Reject("min_incidence_cos", min_incidence_cos, "must be in 0..1");
  if (!(min_signal >= 0)) check.Reject("min_signal", min_signal, "must be >= 0");
  if (!(camera_elevation_deg >= 0 && camera_elevation_deg < 80)) {
    check.Reject("camera_elevation_deg", camera_elevation_deg, "must be in 0..80");
  }
  if (!(camera_distance_mm > 0)) check.Reject("camera_distance_mm", camera_distance_mm, "must be > 0");
  if (!(shading >= 0 && shading <= 1)) check.Reject("shading", shading, "must be in 0..1");
}

namespace {

// What the laser reaches at each hit pixel, before the measurement model: the incidence cosine between
// ray and surface normal, the surface albedo, and (for meshes with generator coordinates) the ground truth.
struct SurfaceAtHits {
  std::vector<double> incidence;
  std::vector<Eigen::Vector3f> albedo;
};

// Generator surface coordinates (u, v) of a hit, the periodic azimuth u unwrapped across the seam.
Eigen::Vector2f SurfaceUvAt(const TriMesh& mesh, const Eigen::Vector3i& tri, float b0, float b1, float b2,
                            std::uint8_t part) {
  Eigen::Vector2f uv[3];
  for (int k = 0; k < 3; ++k) uv[k] = mesh.surface_uv[static_cast<std::size_t>(tri[k])];
  // Unwrap the periodic azimuth coordinate of skin triangles at the seam.
  for (int k = 1; k < 3; ++k) {
    if (uv[k].x() - uv[0].x() > kPi) uv[k].x() -= static_cast<float>(2 * kPi);
    if (uv[k].x() - uv[0].x() < -kPi) uv[k].x() += static_cast<float>(2 * kPi);
  }
  Eigen::Vector2f s = b0 * uv[0] + b1 * uv[1] + b2 * uv[2];
  if (s.x() < -kPi && part <= 2) s.x() += static_cast<float>(2 * kPi);
  if (s.x() >= kPi && part <= 2) s.x() -= static_cast<float>(2 * kPi);
  return s;
}

// Incidence, albedo and ground truth at every hit; counts the hits.
SurfaceAtHits SampleSurfaceAtHits(const TriMesh& mesh, const CylindricalHits& hits, ScanResult* result) {
  const std::size_t n_pix = hits.triangle.size();
  const std::size_t W = static_cast<std::size_t>(hits.grid.columns);
  const bool with_truth =
      mesh.surface_uv.size() == mesh.positions_mm.size() && mesh.triangle_part.size() == mesh.triangles.size();
  ScanGroundTruth& truth = result->truth;
  SurfaceAtHits surface;
  surface.incidence.assign(n_pix, 0.0);
  surface.albedo.assign(n_pix, Eigen::Vector3f::Zero());
  for (std::size_t idx = 0; idx < n_pix; ++idx) {
    const int f = hits.triangle[idx];
    if (f < 0) continue;
    ++result->stats.hits;
    const Eigen::Vector3i& tri = mesh.triangles[static_cast<std::size_t>(f)];
    const float b1 = hits.b1[idx], b2 = hits.b2[idx], b0 = 1.0f - b1 - b2;
    const Eigen::Vector3d p0 = mesh.positions_mm[static_cast<std::size_t>(tri[0])].cast<double>();
    const Eigen::Vector3d n = (mesh.positions_mm[static_cast<std::size_t>(tri[1])].cast<double>() - p0)
                                  .cross(mesh.positions_mm[static_cast<std::size_t>(tri[2])].cast<double>() - p0)
                                  .normalized();
    const int j = static_cast<int>(idx % W);
    surface.incidence[idx] = std::abs(n.dot(hits.RayDirection(j)));
    truth.radius_mm[idx] = static_cast<float>(hits.radius_mm[idx]);
    if (mesh.has_colors()) {
      surface.albedo[idx] = b0 * mesh.colors[static_cast<std::size_t>(tri[0])] +
                            b1 * mesh.colors[static_cast<std::size_t>(tri[1])] +
                            b2 * mesh.colors[static_cast<std::size_t>(tri[2])];
    } else {
      surface.albedo[idx] = Eigen::Vector3f::Constant(0.6f);
    }
    if (with_truth) {
      truth.part[idx] = mesh.triangle_part[static_cast<std::size_t>(f)];
      const Eigen::Vector2f uv = SurfaceUvAt(mesh, tri, b0, b1, b2, truth.part[idx]);
      truth.u[idx] = uv.x();
      truth.v[idx] = uv.y();
    }
  }
  return surface;
}

// The triangulation cameras view the laser stripe from above and from below (same azimuth): a lit point
// with no clear line of sight to either view gives no data. The test runs in the column's own (h, r)
// profile.
class TriangulationCameras {
 public:
  TriangulationCameras(const CylindricalHits& hits, const ScannerOptions& options)
      : hits_(hits), options_(options), col_max_(static_cast<std::size_t>(hits.grid.columns), 0.0f) {
    elevation_rad_ = options.camera_elevation_deg * kPi / 180.0;
    const std::size_t W = static_cast<std::size_t>(hits.grid.columns);
    for (std::size_t idx = 0; idx < hits.radius_mm.size(); ++idx) {
      if (hits.radius_mm[idx] > 0) {
        float& m = col_max_[idx % W];
        m = std::max(m, static_cast<float>(hits.radius_mm[idx]));
      }
    }
  }

  bool SeesEither(int i, int j, double r0) const { return VisibleFrom(i, j, r0, +1) || VisibleFrom(i, j, r0, -1); }

 private:
  bool VisibleFrom(int i, int j, double r0, int direction) const {
    const int H = hits_.grid.rows, W = hits_.grid.columns;
    const double dh = hits_.grid.mm_per_h_step;
    const double cam_h = (H / 2.0 - i) * dh + direction * options_.camera_distance_mm * std::sin(elevation_rad_);
    const double cam_r = options_.camera_distance_mm * std::cos(elevation_rad_);
    const double h0 = (H / 2.0 - i) * dh;
    const double slope = (cam_r - r0) / (cam_h - h0);  // radius change per mm of height along the sight line
    for (int k = i - direction;; k -= direction) {
      if (k < 0 || k >= H) return true;
      const double h = (H / 2.0 - k) * dh;
      const double r_line = r0 + (h - h0) * slope;
      if (r_line > col_max_[static_cast<std::size_t>(j)] + 0.5) return true;
      const std::size_t idx = static_cast<std::size_t>(k) * W + j;
      if (hits_.radius_mm[idx] > r_line + 0.4) return false;
    }
  }

  const CylindricalHits& hits_;
  const ScannerOptions& options_;
  std::vector<float> col_max_;
  double elevation_rad_ = 0;
};

// The measurement model at every pixel: no return below the incidence or signal thresholds or where neither
// camera sees the point; otherwise the radius with noise and the shaded colour.
void MeasurePixels(const CylindricalHits& hits, const SurfaceAtHits& surface, const ScannerOptions& options,
                   ScanResult* result) {
  const int H = hits.grid.rows, W = hits.grid.columns;
  const TriangulationCameras cameras(hits, options);
  CylindricalScan& scan = result->scan;
  Rng noise(options.noise_seed);
  const double shade = options.shading;
  for (int i = 0; i < H; ++i) {
    for (int j = 0; j < W; ++j) {
      const std::size_t idx = static_cast<std::size_t>(i) * W + j;
      // One normal deviate per pixel, hit or not, so the noise field does not depend on the content.
      const double eps = noise.Normal() * options.radius_noise_mm;
      if (hits.triangle[idx] < 0) continue;
      const double cosi = surface.incidence[idx];
      const Eigen::Vector3f& c = surface.albedo[idx];
      const double lum = 0.2126 * c.x() + 0.7152 * c.y() + 0.0722 * c.z();
      if (cosi < options.min_incidence_cos) {
        ++result->stats.grazing;
        continue;
      }
      if (lum * cosi < options.min_signal) {
        ++result->stats.dark;
        continue;
      }
      if (options.camera_elevation_deg > 0 && !cameras.SeesEither(i, j, hits.radius_mm[idx])) {
        ++result->stats.occluded;
        continue;
      }
      ++result->stats.valid;
      scan.valid[idx] = 1;
      scan.radius_mm[idx] = static_cast<float>(hits.radius_mm[idx] + eps);
      const double light = (1.0 - shade) + shade * cosi;
      scan.red[idx] = static_cast<float>(std::min(1.0, c.x() * light));
      scan.green[idx] = static_cast<float>(std::min(1.0, c.y() * light));
      scan.blue[idx] = static_cast<float>(std::min(1.0, c.z() * light));
    }
  }
}

}  // namespace

ScanResult ScanMesh(const TriMesh& mesh, const ScannerOptions& options) {
  options.Check();
  const int H = options.rows, W = options.columns;
  const double dphi = 2.0 * kPi / W;
  // The outermost hit of every pixel's radial ray (builder/core/cylindrical_raycast.h).
  const CylinderGrid grid{H, W, static_cast<double>(options.mm_per_h_step), dphi,
                          options.axis_origin_mm.cast<double>()};
  const CylindricalHits hits = RaycastCylindrical(mesh, grid);

  ScanResult result;
  result.scan.Resize(H, W);
  result.scan.mm_per_h_step = options.mm_per_h_step;
  result.scan.radians_per_phi_step = static_cast<float>(dphi);
  result.scan.axis_origin_mm = options.axis_origin_mm;
  const std::size_t n_pix = static_cast<std::size_t>(H) * W;
  ScanGroundTruth& truth = result.truth;
  truth.height = H;
  truth.width = W;
  truth.part.assign(n_pix, 0);
  truth.u.assign(n_pix, 0.0f);
  truth.v.assign(n_pix, 0.0f);
  truth.radius_mm.assign(n_pix, 0.0f);

  const SurfaceAtHits surface = SampleSurfaceAtHits(mesh, hits, &result);
  MeasurePixels(hits, surface, options, &result);
  return result;
}

}  // namespace mm
