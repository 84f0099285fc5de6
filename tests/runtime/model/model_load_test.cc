// Loading model files (the Basel fixture written by scalismo-faces, and our own files) into the runtime
// model, and rendering the Basel fixture against an independent ray caster.
#include <gtest/gtest.h>

#include <filesystem>

#include "formats/error.h"
#include "formats/model_file.h"
#include "runtime/model/morphable_model.h"
#include "runtime/render/camera.h"
#include "runtime/render/rasterizer.h"
#include "tests/runtime/test_models.h"

namespace mm {
namespace {

std::string FixturePath() { return testing::BaselFixturePath(); }

TEST(ModelLoad, BaselFixtureHasTheNumbersH5dumpPrints) {
  const std::string path = FixturePath();
  ASSERT_TRUE(std::filesystem::exists(path)) << path;
  const MorphableModel model = MorphableModel::Load(path);
  EXPECT_EQ(model.num_vertices(), 25);
  EXPECT_EQ(model.num_triangles(), 32);
  EXPECT_EQ(model.num_shape(), 10);
  EXPECT_EQ(model.num_color(), 10);
  EXPECT_EQ(model.num_expression(), 10);
  // h5dump: /shape/model/mean[0..2] = -0.394637, 1.29307, 0.0655179; /expression/model/mean[0..2] =
  // -1.10077, 0.960912, -1.51976 (added: the Basel layout's expression mean is an offset);
  // /color/model/mean[0] = -1.11564; cells column 0 = (0, 1, 5); pcaVariance[2] = 4.41147.
  const Instance mean = model.ComputeInstance(Coefficients{});
  EXPECT_NEAR(mean.vertices(0, 0), -0.394637f - 1.10077f, 1e-5f);
  EXPECT_NEAR(mean.vertices(1, 0), 1.29307f + 0.960912f, 1e-5f);
  EXPECT_NEAR(mean.vertices(2, 0), 0.0655179f - 1.51976f, 1e-5f);
  EXPECT_NEAR(mean.albedo(0, 0), -1.11564f, 1e-5f);
  EXPECT_EQ(model.triangles().col(0), Eigen::Vector3i(0, 1, 5));
  EXPECT_NEAR(model.shape_stddev()[2], std::sqrt(4.41147f), 1e-5f);
  // Basel files carry no segment labels: all skin.
  for (std::uint8_t s : model.vertex_segments()) EXPECT_EQ(s, static_cast<std::uint8_t>(Segment::kSkin));
}

TEST(ModelLoad, BaselFixtureRendersLikeARayCaster) {
  const MorphableModel model = MorphableModel::Load(FixturePath());
  const Coefficients c = model.RandomCoefficients(9, 0.5f);
  const Instance inst = model.ComputeInstance(c);
  RenderParameters base;
  base.rotation_rad = Eigen::Vector3d(0.2, -0.4, 0.1);
  base.focal_length_px = 200;
  // Ambient 1 only: a pixel's colour is then the albedo interpolated at the ray's hit point.
  base.ambient_rgb.setOnes();
  base.directional_rgb.setZero();
  base.specular = 0;
  const int w = 100, h = 80;
  const RenderParameters p = FrameVertices(inst.vertices, base, w, h, 0.9);
  RenderOptions opt;
  opt.width = w;
  opt.height = h;
  Renderer renderer;
  RenderedImage img;
  renderer.Render(inst.vertices, inst.albedo, model.triangles(), model.vertex_segments(), p, opt, &img);

  const Eigen::Matrix3d r = RotationFromAngles<double>(p.rotation_rad);
  const Eigen::Matrix3Xd q = (r * inst.vertices.cast<double>()).colwise() + p.translation_mm;
  int covered = 0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector3d dir((x - 0.5 * (w - 1)) / 200.0, -(y - 0.5 * (h - 1)) / 200.0, -1.0);
      double margin = 0;
      int tri = -1;
      Eigen::Vector3d bary = Eigen::Vector3d::Zero();  // set by RayCast where it hits
      const double s = testing::RayCast(q, model.triangles(), dir, &margin, &tri, &bary);
      if (std::abs(margin) < 2e-3) continue;
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      ASSERT_EQ(img.mask[i], std::isfinite(s) ? 1 : 0) << x << "," << y;
      if (!std::isfinite(s)) continue;
      ++covered;
      EXPECT_NEAR(img.depth[i], s, 1e-4 * s) << "tri " << img.triangle[i] << " vs " << tri;
      Eigen::Vector3d expected = Eigen::Vector3d::Zero();
      for (int k = 0; k < 3; ++k) expected += bary[k] * inst.albedo.col(model.triangles()(k, tri)).cast<double>();
      EXPECT_LT((img.Color(x, y).cast<double>() - expected).cwiseAbs().maxCoeff(), 1e-3) << x << "," << y;
    }
  }
  EXPECT_GT(covered, 500);
}

TEST(ModelLoad, OwnFileRoundTripKeepsInstanceSegmentsAndExpressions) {
  const testing::HeadMesh head = testing::MakeHead(10, 12);
  std::vector<std::uint8_t> segments(head.vertices.cols(), 0);
  for (std::size_t v = 0; v < segments.size(); v += 5) segments[v] = static_cast<std::uint8_t>(Segment::kLips);
  ModelFile f = testing::MakeModel(head.vertices, head.albedo, head.triangles, 3, 2, 2, segments);
  f.extension->expression_examples.push_back({"PP", Eigen::VectorXf::Constant(2, 0.25f)});
  testing::Orthonormalize(&f.shape);
  testing::Orthonormalize(&f.color);
  testing::Orthonormalize(&*f.expression);
  // The rest of a complete /reanimate group (not used by the runtime).
  ModelExtension& ext = *f.extension;
  ext.ibug68_vertices.assign(68, -1);
  ext.shape_stddev = f.shape.variance.cwiseSqrt();
  ext.color_stddev = f.color.variance.cwiseSqrt();
  ext.expression_stddev = f.expression->variance.cwiseSqrt();
  ext.reference_h_phi = Eigen::Matrix2Xf::Zero(2, head.vertices.cols());
  ext.provenance.toolkit_version = "test";
  ext.provenance.git_commit = "unknown";
  ext.provenance.build_time = "2026-01-01T00:00:00Z";
  ext.provenance.options_json = "{}";
  const std::string path = testing::TempDir("load") + "/head.h5";
  WriteModelFile(f, path);
  const MorphableModel a(f), b = MorphableModel::Load(path);
  const Coefficients c = a.RandomCoefficients(1);
  const Instance ia = a.ComputeInstance(c), ib = b.ComputeInstance(c);
  EXPECT_TRUE(ia.vertices.isApprox(ib.vertices, 1e-6f));
  EXPECT_TRUE(ia.albedo.isApprox(ib.albedo, 1e-6f));
  EXPECT_EQ(b.vertex_segments(), segments);
  EXPECT_EQ(b.ExpressionLabels(), std::vector<std::string>{"PP"});
  EXPECT_EQ(b.triangles(), a.triangles());
}

TEST(ModelLoad, MissingFileIsAOneLineError) {
  try {
    MorphableModel::Load("/nonexistent/model.h5");
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("/nonexistent/model.h5"), std::string::npos);
  }
}

}  // namespace
}  // namespace mm
