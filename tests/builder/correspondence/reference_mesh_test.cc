// The reference mesh on a scan's grid and the face vectors sampled through a flow (eqs. 2 and 3), on a
// scanned sphere whose every point is known.
#include "builder/correspondence/reference_mesh.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

namespace mm {
namespace {

constexpr float kSphereRadiusMm = 100.f;

// A scan of a sphere of radius 100 mm centred on the axis origin: r(h) = sqrt(R^2 - h^2); colour encodes
// the pixel so that sampling positions can be checked.
CylindricalScan SphereScan(int rows, int cols) {
  CylindricalScan scan;
  scan.height = rows;
  scan.width = cols;
  scan.mm_per_h_step = 1.0f;
  scan.radians_per_phi_step = 2 * 3.14159265f / static_cast<float>(cols);
  const size_t n = static_cast<size_t>(rows) * cols;
  scan.radius_mm.assign(n, 0);
  scan.red.assign(n, 0);
  scan.green.assign(n, 0);
  scan.blue.assign(n, 0.5f);
  scan.valid.assign(n, 0);
  for (int i = 0; i < rows; ++i) {
    const float h = (static_cast<float>(rows) / 2 - static_cast<float>(i)) * scan.mm_per_h_step;
    if (std::abs(h) > 90) continue;  // poles: grazing rays, missing data
    for (int j = 0; j < cols; ++j) {
      const size_t k = scan.index(i, j);
      scan.radius_mm[k] = std::sqrt(kSphereRadiusMm * kSphereRadiusMm - h * h);
      scan.red[k] = static_cast<float>(i) / rows;
      scan.green[k] = static_cast<float>(j) / cols;
      scan.valid[k] = 1;
    }
  }
  return scan;
}

TEST(ReferenceMesh, GridVerticesAndTrianglesCoverTheValidPixels) {
  const CylindricalScan scan = SphereScan(200, 128);
  ReferenceMeshOptions options;
  options.step_px = 2;
  const ReferenceMesh mesh = MakeReferenceMesh(scan, options);
  // Rows with |h| <= 90 mm: i in [10, 190], even rows only: 91 rows of 64 vertices.
  EXPECT_EQ(mesh.num_vertices(), 91 * 64);
  EXPECT_EQ(mesh.triangles.cols(), 2 * 90 * 64);  // the last column joins the first (periodic)
  for (int k = 0; k < mesh.num_vertices(); ++k) {
    EXPECT_EQ(static_cast<int>(mesh.pixel(0, k)) % 2, 0);
    ASSERT_TRUE(scan.valid[scan.index(static_cast<int>(mesh.pixel(0, k)), static_cast<int>(mesh.pixel(1, k)))]);
  }
  // Outward normals: with the sphere's vertices, every triangle's normal points away from the centre.
  const FaceVectors v = SampleFaceVectors(mesh, scan, ZeroFlow(scan.height, scan.width));
  int outward = 0;
  for (int t = 0; t < mesh.triangles.cols(); ++t) {
    const Eigen::Vector3f a = v.shape_mm.segment<3>(3 * mesh.triangles(0, t));
    const Eigen::Vector3f b = v.shape_mm.segment<3>(3 * mesh.triangles(1, t));
    const Eigen::Vector3f c = v.shape_mm.segment<3>(3 * mesh.triangles(2, t));
    outward += (b - a).cross(c - a).dot(a + b + c) > 0;
  }
  EXPECT_EQ(outward, mesh.triangles.cols());
}

TEST(ReferenceMesh, FaceVectorsLieOnTheScannedSurfaceAndFollowTheFlow) {
  const CylindricalScan scan = SphereScan(200, 128);
  const ReferenceMesh mesh = MakeReferenceMesh(scan);
  // A flow of +3.5 columns and -2.25 rows everywhere: each vertex samples the scan there.
  ScanFlow flow = ZeroFlow(scan.height, scan.width);
  for (float& d : flow.d_col) d = 3.5f;
  for (float& d : flow.d_row) d = -2.25f;
  const FaceVectors v = SampleFaceVectors(mesh, scan, flow);
  int checked = 0;
  for (int k = 0; k < mesh.num_vertices(); ++k) {
    if (!v.measured[static_cast<size_t>(k)]) continue;
    const Eigen::Vector3f p = v.shape_mm.segment<3>(3 * k);
    // On the sphere (bilinear interpolation of r between rows: chord error well below 0.05 mm).
    EXPECT_NEAR(p.norm(), kSphereRadiusMm, 0.05f);
    // Colour says where it was sampled: row = red * rows, col = green * cols.
    EXPECT_NEAR(v.color(3 * k) * 200, mesh.pixel(0, k) - 2.25f, 1e-3f);
    const float expected_col = std::fmod(mesh.pixel(1, k) + 3.5f, 128.f);
    if (expected_col < 127) {
      EXPECT_NEAR(v.color(3 * k + 1) * 128, expected_col, 1e-3f);
    }
    ++checked;
  }
  EXPECT_GT(checked, mesh.num_vertices() * 9 / 10);
}

TEST(ReferenceMesh, MissingDataIsFilledFromTheNeighbours) {
  const CylindricalScan reference = SphereScan(200, 128);
  CylindricalScan target = reference;
  // A hole of about 12 x 12 pixels in the target.
  for (int i = 94; i < 106; ++i) {
    for (int j = 58; j < 70; ++j) target.valid[target.index(i, j)] = 0;
  }
  const ReferenceMesh mesh = MakeReferenceMesh(reference);
  const ScanFlow zero = ZeroFlow(reference.height, reference.width);
  const FaceVectors base = SampleFaceVectors(mesh, reference, zero);
  const FaceVectors v = SampleFaceVectors(mesh, target, zero, &base);
  int filled = 0;
  for (int k = 0; k < mesh.num_vertices(); ++k) {
    if (v.measured[static_cast<size_t>(k)]) continue;
    ++filled;
    // The base is the same sphere: the filled vertex lands on it exactly where it belongs.
    EXPECT_LT((v.shape_mm.segment<3>(3 * k) - base.shape_mm.segment<3>(3 * k)).norm(), 1e-3f);
  }
  EXPECT_GT(filled, 30);
  EXPECT_LT(v.measured_fraction, 1.0);
}

}  // namespace
}  // namespace mm
