// The cylindrical projection of the scans (seed paper section 2.1; convention of formats/scan.h), written
// once: a point p in the scanner frame (mm, y up, face towards +z) relative to the axis origin,
// q = p - axis_origin, lies at height h = q.y and azimuth phi = atan2(q.x, q.z), radius sqrt(q.x^2 + q.z^2);
// pixel row i = rows/2 - h / mm_per_h_step, column j = columns/2 + phi / radians_per_phi_step. Columns are
// periodic (phi wraps at the back of the head).
#pragma once

#include <Eigen/Core>
#include <cmath>

#include "formats/scan.h"

namespace mm {

struct CylinderGrid {
  int rows = 0;
  int columns = 0;
  double mm_per_h_step = 0;                                  // mm of height per row
  double radians_per_phi_step = 0;                           // radians of azimuth per column
  Eigen::Vector3d axis_origin_mm = Eigen::Vector3d::Zero();  // scanner frame position of h = 0 on the axis

  // The grid of a scan (its float steps widened to double).
  static CylinderGrid Of(const CylindricalScan& scan) {
    return {scan.height, scan.width, scan.mm_per_h_step, scan.radians_per_phi_step, scan.axis_origin_mm.cast<double>()};
  }

  double RowOfHeight(double h_mm) const { return rows / 2.0 - h_mm / mm_per_h_step; }
  double HeightOfRow(double row) const { return (rows / 2.0 - row) * mm_per_h_step; }
  double ColumnOfAzimuth(double phi_rad) const { return columns / 2.0 + phi_rad / radians_per_phi_step; }
  double AzimuthOfColumn(double col) const { return (col - columns / 2.0) * radians_per_phi_step; }

  // (row, col) of a point given relative to the axis origin; col is not wrapped (see WrapColumn).
  Eigen::Vector2d PixelOfAxisRelative(const Eigen::Vector3d& q_mm) const {
    return {RowOfHeight(q_mm.y()), ColumnOfAzimuth(std::atan2(q_mm.x(), q_mm.z()))};
  }
  // (row, col) of a scanner-frame point; col is not wrapped.
  Eigen::Vector2d PixelOf(const Eigen::Vector3d& p_mm) const { return PixelOfAxisRelative(p_mm - axis_origin_mm); }
  // The scanner-frame point at (row, col) and the given distance from the axis.
  Eigen::Vector3d PointOf(double row, double col, double radius_mm) const {
    const double h = HeightOfRow(row), phi = AzimuthOfColumn(col);
    return axis_origin_mm + Eigen::Vector3d(radius_mm * std::sin(phi), h, radius_mm * std::cos(phi));
  }
  // Column into [0, columns).
  double WrapColumn(double col) const { return col - columns * std::floor(col / columns); }
};

// Distance of an axis-relative point from the vertical axis (mm).
inline double AxisDistance(const Eigen::Vector3d& q_mm) { return std::hypot(q_mm.x(), q_mm.z()); }

// The 3D point (scanner frame) of pixel (row, col) at the given radius.
inline Eigen::Vector3d ScanPoint(const CylindricalScan& scan, double row, double col, double radius_mm) {
  return CylinderGrid::Of(scan).PointOf(row, col, radius_mm);
}

// (row, col) of a scanner-frame point in single precision (the correspondence's per-vertex sampling), col
// wrapped into [0, width).
inline Eigen::Vector2f ScanPixelOf(const CylindricalScan& scan, const Eigen::Vector3f& p_mm) {
  const Eigen::Vector3f q = p_mm - scan.axis_origin_mm;
  const float row = static_cast<float>(scan.height) / 2 - q.y() / scan.mm_per_h_step;
  float col = static_cast<float>(scan.width) / 2 + std::atan2(q.x(), q.z()) / scan.radians_per_phi_step;
  col = std::fmod(col + static_cast<float>(scan.width), static_cast<float>(scan.width));
  return Eigen::Vector2f(row, col);
}

}  // namespace mm
