// Mesh ingest (builder/ingest/ingest.h) on real face geometry (ICT-FaceKit, ../shared/data/ict-facekit) and on the
// synthetic head, whose own scanner gives an independent reference.
#include "builder/ingest/ingest.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Simple_cartesian.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgproc.hpp>

#include "builder/core/cylinder.h"
#include "builder/core/mesh_io.h"
#include "builder/synth/head_model.h"
#include "builder/synth/scanner.h"
#include "formats/error.h"
#include "formats/units.h"
#include "tests/builder/ict_meshes.h"

namespace mm {
namespace {

using test::kIctDir;
using test::kNarrowFaceEnd;
using test::LoadIct;

// 68-point landmarks (iBUG order) used below.
constexpr int kNoseTip = 4942;                                                                  // landmark 30
const int kInnerLip[] = {5702, 5711, 5533, 6216, 6207, 6470, 5517, 5966};                       // landmarks 60..67
const int kOuterLip[] = {5708, 5695, 2081, 0, 4275, 6200, 6213, 6346, 6461, 5518, 5957, 5841};  // 48..59
const int kBrows[2][5] = {{268, 493, 1914, 2044, 1401}, {3615, 4240, 4114, 2734, 2509}};        // 17..26

// Paints a texture in UV space: skin, red lipstick inside the outer lip contour, dark brows, marker spots.
void PaintTexture(TriMesh* mesh) {
  std::vector<Eigen::Vector2f> vertex_uv(mesh->positions_mm.size(), Eigen::Vector2f(-1, -1));
  for (std::size_t f = 0; f < mesh->triangles.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      vertex_uv[static_cast<std::size_t>(mesh->triangles[f][k])] =
          mesh->texcoords[static_cast<std::size_t>(mesh->triangle_texcoords[f][k])];
    }
  }
  const int size = 2048;
  cv::Mat image(size, size, CV_8UC3, cv::Scalar(150, 175, 215));  // BGR skin
  auto pixel = [&](int v) {
    const Eigen::Vector2f uv = vertex_uv[static_cast<std::size_t>(v)];
    return cv::Point(static_cast<int>(uv.x() * size), static_cast<int>((1.0f - uv.y()) * size));
  };
  std::vector<cv::Point> lips;
  for (int v : kOuterLip) lips.push_back(pixel(v));
  cv::fillPoly(image, std::vector<std::vector<cv::Point>>{lips}, cv::Scalar(40, 20, 190));
  for (const auto& brow : kBrows) {
    for (int k = 0; k + 1 < 5; ++k) cv::line(image, pixel(brow[k]), pixel(brow[k + 1]), cv::Scalar(30, 35, 45), 14);
  }
  for (int v : {367, 3924}) cv::circle(image, pixel(v), 8, cv::Scalar(245, 245, 245), cv::FILLED);
  for (int v : {1719, 3272}) cv::circle(image, pixel(v), 8, cv::Scalar(25, 25, 25), cv::FILLED);
  mesh->texture = image;
}

struct PixelPos {
  double row, col, radius;
};
PixelPos Project(const CylindricalScan& s, const Eigen::Vector3d& p_mm) {
  const Eigen::Vector3d q = p_mm - s.axis_origin_mm.cast<double>();
  const Eigen::Vector2d pixel = CylinderGrid::Of(s).PixelOfAxisRelative(q);
  return {pixel.x(), pixel.y(), AxisDistance(q)};
}

class IctIngest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!std::filesystem::exists(kIctDir + "/generic_neutral_mesh.obj.gz")) {
      GTEST_SKIP() << "ICT-FaceKit data not found at " << kIctDir << " (test data, not shipped)";
    }
  }
};

TEST_F(IctIngest, CoversTheFaceAndReproducesTheMesh) {
  TriMesh mesh = LoadIct("generic_neutral_mesh");
  ASSERT_TRUE(!mesh.texcoords.empty() && mesh.triangle_texcoords.size() == mesh.triangles.size());
  PaintTexture(&mesh);
  IngestReport report;
  const CylindricalScan scan = IngestMesh(mesh, IngestOptions(), &report);
  EXPECT_EQ(report.units, "cm");
  const double scale = report.scale_to_mm;

  // Face region: the scan pixels covered by the narrow face area's triangles.
  std::vector<std::uint8_t> face(static_cast<std::size_t>(scan.height) * scan.width, 0);
  for (const Eigen::Vector3i& t : mesh.triangles) {
    if (t.maxCoeff() >= kNarrowFaceEnd) continue;
    PixelPos p[3];
    for (int k = 0; k < 3; ++k)
      p[k] = Project(scan, mesh.positions_mm[static_cast<std::size_t>(t[k])].cast<double>() * scale);
    const int i0 = static_cast<int>(std::ceil(std::min({p[0].row, p[1].row, p[2].row})));
    const int i1 = static_cast<int>(std::floor(std::max({p[0].row, p[1].row, p[2].row})));
    const int j0 = static_cast<int>(std::ceil(std::min({p[0].col, p[1].col, p[2].col})));
    const int j1 = static_cast<int>(std::floor(std::max({p[0].col, p[1].col, p[2].col})));
    const double area = (p[1].col - p[0].col) * (p[2].row - p[0].row) - (p[2].col - p[0].col) * (p[1].row - p[0].row);
    if (std::abs(area) < 1e-12) continue;
    for (int i = i0; i <= i1; ++i) {
      for (int j = j0; j <= j1; ++j) {
        const double w1 = ((j - p[0].col) * (p[2].row - p[0].row) - (p[2].col - p[0].col) * (i - p[0].row)) / area;
        const double w2 = ((p[1].col - p[0].col) * (i - p[0].row) - (j - p[0].col) * (p[1].row - p[0].row)) / area;
        if (w1 >= 0 && w2 >= 0 && w1 + w2 <= 1 && i >= 0 && i < scan.height)
          face[scan.index(i, (j + scan.width) % scan.width)] = 1;
      }
    }
  }
  int face_pixels = 0, face_missing = 0;
  for (std::size_t k = 0; k < face.size(); ++k) {
    if (!face[k]) continue;
    ++face_pixels;
    face_missing += !scan.valid[k];
  }
  ASSERT_GT(face_pixels, 15000) << "the face region is implausibly small";
  const double missing = static_cast<double>(face_missing) / face_pixels;
  std::printf("face region: %d pixels, %.3f %% missing\n", face_pixels, 100.0 * missing);
  EXPECT_LT(missing, 0.02);

  // Scan -> mesh: every measured face point lies on the mesh.
  using K = CGAL::Simple_cartesian<double>;
  std::vector<K::Triangle_3> tris;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    K::Point_3 v[3];
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d p = mesh.positions_mm[static_cast<std::size_t>(t[k])].cast<double>() * scale;
      v[k] = K::Point_3(p.x(), p.y(), p.z());
    }
    if (!K::Triangle_3(v[0], v[1], v[2]).is_degenerate()) tris.emplace_back(v[0], v[1], v[2]);
  }
  using Prim = CGAL::AABB_triangle_primitive<K, std::vector<K::Triangle_3>::const_iterator>;
  CGAL::AABB_tree<CGAL::AABB_traits<K, Prim>> tree(tris.cbegin(), tris.cend());
  tree.accelerate_distance_queries();
  double sum2 = 0;
  int n = 0;
  for (int i = 0; i < scan.height; ++i) {
    for (int j = 0; j < scan.width; ++j) {
      const std::size_t k = scan.index(i, j);
      if (!face[k] || !scan.valid[k]) continue;
      const double h = (scan.height / 2.0 - i) * scan.mm_per_h_step,
                   phi = (j - scan.width / 2.0) * scan.radians_per_phi_step;
      const Eigen::Vector3d p =
          scan.axis_origin_mm.cast<double>() +
          Eigen::Vector3d(scan.radius_mm[k] * std::sin(phi), h, scan.radius_mm[k] * std::cos(phi));
      sum2 += tree.squared_distance(K::Point_3(p.x(), p.y(), p.z()));
      ++n;
    }
  }
  const double rms_scan_to_mesh = std::sqrt(sum2 / n);
  // Mesh -> scan: each face vertex against the scan's own surface (the grid of measured points, cells
  // triangulated where they do not bridge a depth jump), for the vertices the scanner sees.
  std::vector<K::Triangle_3> grid;
  auto grid_point = [&](int i, int j) {
    const std::size_t k = scan.index(i, (j + scan.width) % scan.width);
    const double h = (scan.height / 2.0 - i) * scan.mm_per_h_step,
                 phi = (j - scan.width / 2.0) * scan.radians_per_phi_step;
    const Eigen::Vector3d p = scan.axis_origin_mm.cast<double>() +
                              Eigen::Vector3d(scan.radius_mm[k] * std::sin(phi), h, scan.radius_mm[k] * std::cos(phi));
    return K::Point_3(p.x(), p.y(), p.z());
  };
  for (int i = 0; i + 1 < scan.height; ++i) {
    for (int j = 0; j < scan.width; ++j) {
      const std::size_t c[4] = {scan.index(i, j), scan.index(i, (j + 1) % scan.width), scan.index(i + 1, j),
                                scan.index(i + 1, (j + 1) % scan.width)};
      if (!face[c[0]] && !face[c[1]] && !face[c[2]] && !face[c[3]]) continue;
      if (!scan.valid[c[0]] || !scan.valid[c[1]] || !scan.valid[c[2]] || !scan.valid[c[3]]) continue;
      float lo = scan.radius_mm[c[0]], hi = lo;
      for (std::size_t q : c) lo = std::min(lo, scan.radius_mm[q]), hi = std::max(hi, scan.radius_mm[q]);
      if (hi - lo > 3.0f) continue;
      grid.emplace_back(grid_point(i, j), grid_point(i, j + 1), grid_point(i + 1, j));
      grid.emplace_back(grid_point(i, j + 1), grid_point(i + 1, j + 1), grid_point(i + 1, j));
    }
  }
  CGAL::AABB_tree<CGAL::AABB_traits<K, Prim>> grid_tree(grid.cbegin(), grid.cend());
  grid_tree.accelerate_distance_queries();
  std::vector<Eigen::Vector3d> normals(mesh.positions_mm.size(), Eigen::Vector3d::Zero());
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.positions_mm[static_cast<std::size_t>(t[0])].cast<double>();
    const Eigen::Vector3d normal = (mesh.positions_mm[static_cast<std::size_t>(t[1])].cast<double>() - a)
                                       .cross(mesh.positions_mm[static_cast<std::size_t>(t[2])].cast<double>() - a);
    for (int k = 0; k < 3; ++k) normals[static_cast<std::size_t>(t[k])] += normal;
  }
  for (Eigen::Vector3d& normal : normals) normal.normalize();
  double vsum2 = 0;
  int vn = 0;
  for (int v = 0; v < kNarrowFaceEnd; ++v) {
    const Eigen::Vector3d q = mesh.positions_mm[static_cast<std::size_t>(v)].cast<double>() * scale;
    const PixelPos p = Project(scan, q);
    const std::size_t k =
        scan.index(static_cast<int>(std::lround(p.row)), static_cast<int>(std::lround(p.col)) % scan.width);
    if (!scan.valid[k] || std::abs(scan.radius_mm[k] - p.radius) > 2.0) continue;  // not what the scanner sees
    // Surfaces facing away from the radial rays (under the chin, the sides of the nostrils) are sampled only
    // sparsely by any cylindrical scan: only vertices facing the scanner count.
    const Eigen::Vector3d radial =
        Eigen::Vector3d(q.x() - scan.axis_origin_mm.x(), 0, q.z() - scan.axis_origin_mm.z()).normalized();
    if (std::abs(normals[static_cast<std::size_t>(v)].dot(radial)) < 0.5) continue;
    const double d2 = grid_tree.squared_distance(K::Point_3(q.x(), q.y(), q.z()));
    vsum2 += d2;
    ++vn;
  }
  const double rms_mesh_to_scan = std::sqrt(vsum2 / vn);
  std::printf("RMS scan->mesh %.5f mm over %d pixels; mesh->scan surface %.4f mm over %d vertices\n", rms_scan_to_mesh,
              n, rms_mesh_to_scan, vn);
  EXPECT_LT(rms_scan_to_mesh, 0.2);
  EXPECT_GT(vn, 4000);  // of the 6706 narrow-face vertices
  EXPECT_LT(rms_mesh_to_scan, 0.2);

  // The painted texture arrives: red inside the lips, skin at the nose tip.
  int red = 0;
  for (int v : kInnerLip) {
    const PixelPos p = Project(scan, mesh.positions_mm[static_cast<std::size_t>(v)].cast<double>() * scale);
    const std::size_t k =
        scan.index(static_cast<int>(std::lround(p.row)), static_cast<int>(std::lround(p.col)) % scan.width);
    red += scan.valid[k] && scan.red[k] > 3 * scan.green[k];
  }
  EXPECT_GE(red, 5);  // some inner-lip vertices lie in the lip crease, hidden
  const PixelPos tip = Project(scan, mesh.positions_mm[kNoseTip].cast<double>() * scale);
  const std::size_t k = scan.index(static_cast<int>(std::lround(tip.row)), static_cast<int>(std::lround(tip.col)));
  EXPECT_TRUE(scan.valid[k]);
  EXPECT_LT(scan.red[k], 2 * scan.green[k]);
}

TEST_F(IctIngest, MeshesAreInCorrespondence) {
  // The second, real-geometry ground truth: identity and expression meshes share the vertex order.
  const TriMesh neutral = LoadIct("generic_neutral_mesh");
  const TriMesh jaw = LoadIct("jawOpen");
  ASSERT_EQ(neutral.positions_mm.size(), jaw.positions_mm.size());
  ASSERT_EQ(neutral.triangles, jaw.triangles);
  // The chin (landmark 8, vertex 1447) moves down when the jaw opens; the nasion (27, vertex 978) stays.
  EXPECT_LT(jaw.positions_mm[1447].y() - neutral.positions_mm[1447].y(), -0.5f);  // cm
  EXPECT_LT((jaw.positions_mm[978] - neutral.positions_mm[978]).norm(), 0.05f);
}

TEST(SynthIngest, AgreesWithTheSyntheticScanner) {
  // Two independent ray casters on the same head: the synthetic scanner's rasteriser and CGAL's AABB tree.
  const HeadModel head(SampleIdentity(7), HeadExpression());
  HeadMeshOptions mesh_options;
  mesh_options.include_teeth = false;
  const TriMesh mesh = head.BuildMesh(mesh_options);
  ScannerOptions scanner;
  scanner.radius_noise_mm = 0;
  scanner.min_incidence_cos = 0.05;
  scanner.min_signal = 0;
  scanner.camera_elevation_deg = 0;
  const ScanResult direct = ScanMesh(mesh, scanner);
  // Through a PLY file, with the axis given (the same as the scanner's).
  const std::string path = std::string(MM_BINARY_DIR) + "/test-scratch-ingest-head.ply";
  WritePly(mesh, path);
  const TriMesh read = ReadMesh(path);
  std::filesystem::remove(path);
  ASSERT_EQ(read.positions_mm.size(), mesh.positions_mm.size());
  ASSERT_TRUE(read.has_colors());
  IngestOptions options;
  options.units = "mm";
  options.axis_x_mm = 0;
  options.axis_z_mm = 0;
  options.origin_y_mm = 0;
  const CylindricalScan ingested = IngestMesh(read, options);
  int both = 0, disagree = 0, only_one = 0;
  std::vector<double> color_err;
  for (std::size_t k = 0; k < ingested.valid.size(); ++k) {
    if (ingested.valid[k] && direct.scan.valid[k]) {
      ++both;
      disagree += std::abs(ingested.radius_mm[k] - direct.scan.radius_mm[k]) > 0.01f;
      color_err.push_back(std::abs(ingested.green[k] - direct.scan.green[k]));
    } else if (ingested.valid[k] != direct.scan.valid[k]) {
      ++only_one;
    }
  }
  EXPECT_GT(both, 200000);
  EXPECT_LT(disagree, both / 1000);
  EXPECT_LT(only_one, both / 200);
  std::sort(color_err.begin(), color_err.end());
  // Colours went through 8-bit sRGB in the PLY; at sharp colour borders the two casters may pick neighbouring
  // triangles.
  EXPECT_LT(color_err[color_err.size() / 2], 0.003);
  EXPECT_LT(color_err[color_err.size() * 99 / 100], 0.05);
  // Automatic axis: within a few mm of the true head centre.
  IngestReport report;
  IngestOptions automatic;
  IngestMesh(read, automatic, &report);
  EXPECT_LT(std::abs(report.axis_origin_mm.x()), 3.0);
  EXPECT_LT(std::abs(report.axis_origin_mm.z()), 10.0);
}

TEST(MeshIo, ReadsObjAndPlyVariants) {
  const std::string dir = std::string(MM_BINARY_DIR) + "/test-scratch-mesh-io";
  std::filesystem::create_directories(dir);
  {
    std::ofstream obj(dir + "/quad.obj");
    obj << "# quad\nv 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 1 1 0 0 0 1\nv 0 1 0 1 1 1\nf 1 2 3 4\n";
  }
  const TriMesh quad = ReadMesh(dir + "/quad.obj");
  EXPECT_EQ(quad.triangles.size(), 2u);
  EXPECT_TRUE(quad.has_colors());
  {
    std::ofstream ply(dir + "/tri.ply");
    ply << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
           "property uchar red\nproperty uchar green\nproperty uchar blue\nelement face 1\n"
           "property list uchar int vertex_indices\nend_header\n0 0 0 255 0 0\n1 0 0 255 0 0\n0 1 0 255 0 0\n3 0 1 2\n";
  }
  const TriMesh tri = ReadMesh(dir + "/tri.ply");
  ASSERT_EQ(tri.triangles.size(), 1u);
  EXPECT_NEAR(tri.colors[0].x(), 1.0f, 1e-6);
  {
    std::ofstream bad(dir + "/bad.obj");
    bad << "v 0 0 0\nf 1 2 3\n";
  }
  EXPECT_THROW(ReadMesh(dir + "/bad.obj"), std::runtime_error);
  EXPECT_THROW(ReadMesh(dir + "/missing.ply"), std::runtime_error);
  std::filesystem::remove_all(dir);
}

// A hostile OBJ (tests/data/bad-inputs) repeats one face line 20,000 times; its repeated face also names a
// vertex that does not exist, which is rejected before any work. With a valid repeated face, ingest's ray
// casting ran 24 times slower (4.15 s against 0.17 s of CPU). Repeats (in any vertex order) and faces using
// one vertex twice are dropped and counted.
TEST(MeshIo, DropsRepeatedAndDegenerateFaces) {
  const std::string hostile = std::string(MM_SOURCE_ROOT) + "/tests/data/bad-inputs/obj-20000-repeated-faces.obj";
  EXPECT_THROW(ReadMesh(hostile), FormatError);

  const std::string dir = std::string(MM_BINARY_DIR) + "/test-scratch-mesh-repeats";
  std::filesystem::create_directories(dir);
  {
    std::ofstream obj(dir + "/many.obj");
    obj << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\n";
    for (int i = 0; i < 20000; ++i) obj << "f 1 3 4\n";
  }
  MeshReadReport report;
  const TriMesh many = ReadMesh(dir + "/many.obj", &report);
  EXPECT_EQ(report.duplicate_faces, 19999u);
  EXPECT_EQ(report.degenerate_faces, 0u);
  EXPECT_EQ(many.triangles.size(), 2u);

  {
    std::ofstream obj(dir + "/repeats.obj");
    obj << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
           "f 1/1 2/2 3/3\nf 3/3 1/1 2/2\nf 2/2 1/1 3/3\nf 1/1 3/3 4/4\nf 1/1 1/1 4/4\n";
  }
  const TriMesh repeats = ReadMesh(dir + "/repeats.obj", &report);
  EXPECT_EQ(report.duplicate_faces, 2u);
  EXPECT_EQ(report.degenerate_faces, 1u);
  ASSERT_EQ(repeats.triangles.size(), 2u);
  EXPECT_EQ(repeats.triangles[1], Eigen::Vector3i(0, 2, 3));
  ASSERT_EQ(repeats.triangle_texcoords.size(), 2u);
  EXPECT_EQ(repeats.triangle_texcoords[1], Eigen::Vector3i(0, 2, 3));
  {
    std::ofstream obj(dir + "/only-degenerate.obj");
    obj << "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 1 2\n";
  }
  EXPECT_THROW(ReadMesh(dir + "/only-degenerate.obj"), FormatError);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace mm
