#include "builder/model/ibug68.h"

#include <array>
#include <cmath>
#include <cstdio>

#include "builder/core/cylinder.h"
#include "builder/model/mouth.h"
#include "formats/error.h"

namespace mm {

namespace {

// Multi-PIE / 300-W order.
const std::array<const char*, kIbug68Points> kIbug68Names = {
    "jaw line at the right ear, eye level",
    "jaw line, right side",
    "jaw line, right side",
    "jaw line, right side",
    "jaw line, right side, near the jaw angle",
    "jaw line, right side",
    "jaw line, right side",
    "jaw line, right of the chin",
    "jaw line, menton (bottom of the chin)",
    "jaw line, left of the chin",
    "jaw line, left side",
    "jaw line, left side",
    "jaw line, left side, near the jaw angle",
    "jaw line, left side",
    "jaw line, left side",
    "jaw line, left side",
    "jaw line at the left ear, eye level",
    "right eyebrow, outer end",
    "right eyebrow, upper edge",
    "right eyebrow, upper edge, middle",
    "right eyebrow, upper edge",
    "right eyebrow, inner end",
    "left eyebrow, inner end",
    "left eyebrow, upper edge",
    "left eyebrow, upper edge, middle",
    "left eyebrow, upper edge",
    "left eyebrow, outer end",
    "nose bridge, top (between the eyes)",
    "nose bridge",
    "nose bridge",
    "nose tip",
    "nose base, right ala",
    "nose base, right nostril",
    "nose base, subnasale",
    "nose base, left nostril",
    "nose base, left ala",
    "right eye, outer corner",
    "right eye, upper lid, outer third",
    "right eye, upper lid, inner third",
    "right eye, inner corner",
    "right eye, lower lid, inner third",
    "right eye, lower lid, outer third",
    "left eye, inner corner",
    "left eye, upper lid, inner third",
    "left eye, upper lid, outer third",
    "left eye, outer corner",
    "left eye, lower lid, outer third",
    "left eye, lower lid, inner third",
    "mouth, right corner",
    "upper lip, outer contour, right",
    "upper lip, outer contour, right peak of the Cupid's bow",
    "upper lip, outer contour, midline",
    "upper lip, outer contour, left peak of the Cupid's bow",
    "upper lip, outer contour, left",
    "mouth, left corner",
    "lower lip, outer contour, left",
    "lower lip, outer contour, left of the midline",
    "lower lip, outer contour, midline",
    "lower lip, outer contour, right of the midline",
    "lower lip, outer contour, right",
    "inner lip contour, right corner",
    "upper lip, inner contour, right",
    "upper lip, inner contour, midline",
    "upper lip, inner contour, left",
    "inner lip contour, left corner",
    "lower lip, inner contour, left",
    "lower lip, inner contour, midline",
    "lower lip, inner contour, right",
};

void CheckIndex(int index) {
  if (index < 0 || index >= kIbug68Points) {
    throw std::out_of_range("iBUG-68 index " + std::to_string(index) + ": must be in [0, 68)");
  }
}

}  // namespace

std::string Ibug68LandmarkId(int index) {
  CheckIndex(index);
  char id[16];
  std::snprintf(id, sizeof(id), "ibug68.%02d", index);
  return id;
}

std::string Ibug68Description(int index) {
  CheckIndex(index);
  return "iBUG-68 point " + std::to_string(index) + ": " + kIbug68Names[static_cast<std::size_t>(index)];
}

std::vector<AnnotatedVertex> MapAnnotationToVertices(const Landmarks2D& landmarks, const std::string& source,
                                                     const CylindricalScan& scan, const Eigen::Matrix2Xf& vertex_pixel,
                                                     const std::vector<std::uint8_t>& allowed,
                                                     const std::vector<std::uint8_t>& surface_mask,
                                                     double max_distance_mm) {
  const CylinderGrid grid = CylinderGrid::Of(scan);
  // The candidates where the scan shows them.
  std::vector<int> candidates;
  std::vector<Eigen::Vector3d> candidate_mm;
  std::vector<double> candidate_radius_mm;
  for (int k = 0; k < vertex_pixel.cols(); ++k) {
    if (!allowed[static_cast<std::size_t>(k)]) continue;
    const int row = static_cast<int>(std::lround(vertex_pixel(0, k)));
    const int col = static_cast<int>(std::lround(vertex_pixel(1, k)));
    const double radius = scan.radius_mm[scan.index(row, col)];
    candidates.push_back(k);
    candidate_mm.push_back(grid.PointOf(row, col, radius));
    candidate_radius_mm.push_back(radius);
  }
  std::vector<AnnotatedVertex> out;
  for (std::size_t i = 0; i < landmarks.points.size(); ++i) {
    const Eigen::Vector2d& xy = landmarks.points[i];  // x = column, y = row
    if (!(xy.x() >= -0.5 && xy.x() < scan.width - 0.5 && xy.y() >= -0.5 && xy.y() < scan.height - 0.5)) {
      throw FormatError(source, "points[" + std::to_string(i) + "]",
                        "a point inside the " + std::to_string(scan.width) + " x " + std::to_string(scan.height) +
                            " texture of the reference scan",
                        "(" + std::to_string(xy.x()) + ", " + std::to_string(xy.y()) + ")");
    }
    AnnotatedVertex a;
    a.ibug_id = landmarks.ids[i];
    const Eigen::Vector2f pixel(static_cast<float>(xy.y()), static_cast<float>(xy.x()));  // (row, col)
    const Eigen::Vector3f on_surface = ScanPointNear(scan, pixel, surface_mask, 2);
    a.on_surface = on_surface.allFinite();
    double best = 1e300;
    for (std::size_t c = 0; c < candidates.size(); ++c) {
      double d = 0;
      if (a.on_surface) {
        d = (candidate_mm[c] - on_surface.cast<double>()).norm();
      } else {
        const int k = candidates[c];
        const double dh_mm = (vertex_pixel(0, k) - xy.y()) * grid.mm_per_h_step;
        double dcol = vertex_pixel(1, k) - xy.x();
        dcol -= scan.width * std::round(dcol / scan.width);  // columns are periodic
        d = std::hypot(dh_mm, dcol * grid.radians_per_phi_step * candidate_radius_mm[c]);
      }
      if (d < best) {
        best = d;
        a.vertex = candidates[c];
      }
    }
    a.distance_mm = best;
    if (best > max_distance_mm) a.vertex = -1;
    out.push_back(a);
  }
  return out;
}

}  // namespace mm
