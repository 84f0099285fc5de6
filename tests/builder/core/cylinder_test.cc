// The cylindrical projection (builder/core/cylinder.h) and the cylindrical renderer of meshes
// (builder/core/cylindrical_raycast.h) against shapes whose scan is known exactly: open cylinders around
// the scanner's axis.
#include "builder/core/cylinder.h"

#include <gtest/gtest.h>

#include <cmath>

#include "builder/core/cylindrical_raycast.h"
#include "formats/units.h"

namespace mm {
namespace {

// An open cylinder of `radius_mm` around the vertical axis through `axis_mm`, from y0 to y1, with
// `segments` facets, outward facing, one colour.
TriMesh Cylinder(double radius_mm, double y0_mm, double y1_mm, int segments, const Eigen::Vector3d& axis_mm,
                 const Eigen::Vector3f& color) {
  TriMesh mesh;
  for (int s = 0; s < segments; ++s) {
    const double phi = 2 * kPi * s / segments;
    for (double y : {y0_mm, y1_mm}) {
      mesh.positions_mm.push_back(
          (axis_mm + Eigen::Vector3d(radius_mm * std::sin(phi), y, radius_mm * std::cos(phi))).cast<float>());
      mesh.colors.push_back(color);
    }
  }
  for (int s = 0; s < segments; ++s) {
    const int a = 2 * s, b = 2 * ((s + 1) % segments);
    mesh.triangles.emplace_back(a, b, a + 1);
    mesh.triangles.emplace_back(b, b + 1, a + 1);
  }
  return mesh;
}

CylindricalScan Like(int rows, int cols, const Eigen::Vector3f& axis_mm) {
  CylindricalScan scan;
  scan.Resize(rows, cols);
  scan.mm_per_h_step = 0.615f;
  scan.radians_per_phi_step = static_cast<float>(2 * kPi / cols);
  scan.axis_origin_mm = axis_mm;
  return scan;
}

TEST(CylinderGrid, PixelAndPointAreInverse) {
  const CylinderGrid grid{512, 512, 0.615, 2 * kPi / 512, Eigen::Vector3d(3, -20, 7)};
  for (double row : {0.0, 100.25, 255.5, 511.0}) {
    for (double col : {1.0, 128.5, 256.0, 400.75}) {
      const Eigen::Vector3d p = grid.PointOf(row, col, 87.5);
      const Eigen::Vector2d pixel = grid.PixelOf(p);
      EXPECT_NEAR(pixel.x(), row, 1e-9);
      EXPECT_NEAR(grid.WrapColumn(pixel.y()), col, 1e-9);
      EXPECT_NEAR(AxisDistance(p - grid.axis_origin_mm), 87.5, 1e-9);  // mm
    }
  }
  // The centre column looks at +z (the front), a quarter turn later +x.
  EXPECT_NEAR(grid.PixelOf(grid.axis_origin_mm + Eigen::Vector3d(0, 0, 50)).y(), 256.0, 1e-9);
  EXPECT_NEAR(grid.PixelOf(grid.axis_origin_mm + Eigen::Vector3d(50, 0, 0)).y(), 384.0, 1e-9);
  EXPECT_NEAR(grid.WrapColumn(-3.0), 509.0, 1e-12);
  EXPECT_NEAR(grid.WrapColumn(515.0), 3.0, 1e-12);
}

TEST(CylindricalRaycast, ScansACylinderAtItsRadiusAndKeepsTheOutermostSurface) {
  const Eigen::Vector3f axis(2, 10, -4);
  const CylindricalScan like = Like(128, 256, axis);
  // 720 facets: the chord lies at most 80 (1 - cos(0.25 deg)) = 0.0008 mm inside the circle.
  TriMesh mesh = Cylinder(80, -20, 20, 720, axis.cast<double>(), Eigen::Vector3f(0.8f, 0.3f, 0.2f));
  // An inner cylinder behind it, other colour: the laser reaches the outer one first.
  const TriMesh inner = Cylinder(60, -30, 30, 720, axis.cast<double>(), Eigen::Vector3f(0.1f, 0.9f, 0.1f));
  const int offset = static_cast<int>(mesh.positions_mm.size());
  mesh.positions_mm.insert(mesh.positions_mm.end(), inner.positions_mm.begin(), inner.positions_mm.end());
  mesh.colors.insert(mesh.colors.end(), inner.colors.begin(), inner.colors.end());
  for (const Eigen::Vector3i& t : inner.triangles) mesh.triangles.push_back(t + Eigen::Vector3i::Constant(offset));

  const CylindricalScan scan = RenderCylindricalScan(mesh, like);
  const CylinderGrid grid = CylinderGrid::Of(scan);
  int outer = 0, inner_only = 0;
  for (int i = 0; i < scan.height; ++i) {
    const double h = grid.HeightOfRow(i);  // mm above the axis origin
    for (int j = 0; j < scan.width; ++j) {
      const std::size_t idx = scan.index(i, j);
      if (std::abs(h) < 19.5) {
        ASSERT_TRUE(scan.valid[idx]) << i << "," << j;
        EXPECT_NEAR(scan.radius_mm[idx], 80.0, 0.01) << i << "," << j;
        EXPECT_NEAR(scan.red[idx], 0.8f, 1e-5f);
        ++outer;
      } else if (std::abs(h) > 20.5 && std::abs(h) < 29.5) {
        ASSERT_TRUE(scan.valid[idx]) << i << "," << j;
        EXPECT_NEAR(scan.radius_mm[idx], 60.0, 0.01) << i << "," << j;
        EXPECT_NEAR(scan.green[idx], 0.9f, 1e-5f);
        ++inner_only;
      } else if (std::abs(h) > 30.5) {
        EXPECT_FALSE(scan.valid[idx]) << i << "," << j;
      }
    }
  }
  EXPECT_GT(outer, 0);
  EXPECT_GT(inner_only, 0);
}

}  // namespace
}  // namespace mm
