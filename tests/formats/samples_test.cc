// Frozen sample files of format version 1.0 (data-samples/models, data-samples/fits): every later reader
// must still read them. The values are recomputed here from the formulas that made them, so the files are
// checked, not just opened. DISABLED_RegenerateSamples rewrites them (run it explicitly with
// --gtest_also_run_disabled_tests --gtest_filter='*Regenerate*' only when a sample must change).
#include <gtest/gtest.h>

#include <cmath>

#include "formats/fit_file.h"
#include "formats/model_file.h"
#include "tests/formats/test_util.h"

namespace mm {
namespace {

const std::string kModelSample = "models/tiny-reanimate-1.0.h5";
const std::string kFitSample = "fits/tiny-fit-1.0.h5";

// The extension written into the tiny model: segments by vertex id, teeth, iBUG ids, three examples.
ModelExtension TinyExtension(const ModelFile& base) {
  const int n = base.shape.num_vertices();
  ModelExtension e;
  e.vertex_segments.assign(static_cast<size_t>(n), static_cast<std::uint8_t>(Segment::kSkin));
  for (int v = 10; v < 14; ++v) e.vertex_segments[static_cast<size_t>(v)] = static_cast<std::uint8_t>(Segment::kLips);
  e.vertex_segments[14] = static_cast<std::uint8_t>(Segment::kMouthInterior);
  e.vertex_segments[20] = e.vertex_segments[21] = static_cast<std::uint8_t>(Segment::kUpperTeeth);
  e.vertex_segments[22] = e.vertex_segments[23] = static_cast<std::uint8_t>(Segment::kLowerTeeth);
  e.vertex_segments[5] = static_cast<std::uint8_t>(Segment::kEyes);
  e.teeth.upper_teeth_vertices = {20, 21};
  e.teeth.lower_teeth_vertices = {22, 23};
  e.teeth.chin_vertex = 24;
  e.teeth.lower_teeth_offset_from_chin_mm = Eigen::Vector3f(0, 12.5f, -8);
  e.ibug68_vertices.assign(68, -1);
  for (int i = 0; i < 68; ++i) {
    if (i % 3 == 0) e.ibug68_vertices[static_cast<size_t>(i)] = i % n;
  }
  const int k = base.expression->num_components();
  for (int x = 0; x < 3; ++x) {
    ExpressionExample example;
    example.label = x == 0 ? "aa" : x == 1 ? "PP" : "open-1";
    example.coefficients = Eigen::VectorXf::LinSpaced(k, static_cast<float>(x), static_cast<float>(-x) * 0.5f);
    e.expression_examples.push_back(example);
  }
  e.shape_stddev = StandardDeviations(base.shape);
  e.color_stddev = StandardDeviations(base.color);
  e.expression_stddev = StandardDeviations(*base.expression);
  e.reference_h_phi.resize(2, n);
  for (int v = 0; v < n; ++v) e.reference_h_phi.col(v) = Eigen::Vector2f(0.615f * v, -1.0f + 0.08f * v);
  e.provenance.toolkit_version = "0.1.0";
  e.provenance.git_commit = "sample";
  e.provenance.build_time = "2026-12-13T00:00:00Z";
  e.provenance.options_json = "{\"sample\": true}";
  e.provenance.inputs = {{"data-samples/random-momo.h5", "recorded-at-build"}};
  return e;
}

FitFile TinyFit() {
  FitFile fit;
  fit.model_path = "../models/tiny-reanimate-1.0.h5";
  fit.model_sha256 = std::string(64, 'a');
  fit.shape_coefficients = Eigen::VectorXd::LinSpaced(10, 0.5, -0.5);
  fit.color_coefficients = Eigen::VectorXd::LinSpaced(10, -0.25, 0.25);
  fit.expression_coefficients = Eigen::VectorXd::LinSpaced(10, 0.1, 1.0);
  fit.render.rotation_rad = Eigen::Vector3d(0.05, -0.3, 0.01);
  fit.render.translation_mm = Eigen::Vector3d(3, -2, -900);
  fit.render.focal_length_px = 1200;
  fit.image_width = 500;
  fit.image_height = 756;
  for (int i = 0; i < 3; ++i) {
    FitLandmark l;
    l.landmark_id = 30 + i;
    l.vertex_id = i;
    l.image_px = Eigen::Vector2d(250 + 10 * i, 300 - 5 * i);
    fit.landmarks.push_back(l);
  }
  fit.status = "ok";
  fit.message = "sample fit";
  fit.image_cost = 0.0125;
  return fit;
}

TEST(Samples, DISABLED_RegenerateSamples) {
  ModelFile model = ReadModelFile(testing::SamplePath("random-momo.h5"));
  model.extension = TinyExtension(model);
  // The provenance's input hash is the real one at build time.
  model.extension->provenance = MakeProvenance({testing::SamplePath("random-momo.h5")}, "{\"sample\": true}", "sample");
  model.extension->provenance.inputs[0].path = "data-samples/random-momo.h5";
  model.extension->provenance.build_time = "2026-12-13T00:00:00Z";
  WriteModelFile(model, testing::SamplePath(kModelSample));
  WriteFitFile(TinyFit(), testing::SamplePath(kFitSample));
}

TEST(Samples, FrozenModelSampleReadsWithItsExtension) {
  const ModelFile base = ReadModelFile(testing::SamplePath("random-momo.h5"));
  const ModelFile model = ReadModelFile(testing::SamplePath(kModelSample));
  ASSERT_TRUE(model.extension.has_value());
  const ModelExtension expected = TinyExtension(base);
  const ModelExtension& e = *model.extension;
  EXPECT_EQ(e.version_major, 1);
  EXPECT_EQ(e.vertex_segments, expected.vertex_segments);
  EXPECT_EQ(e.teeth.upper_teeth_vertices, expected.teeth.upper_teeth_vertices);
  EXPECT_EQ(e.teeth.lower_teeth_vertices, expected.teeth.lower_teeth_vertices);
  EXPECT_EQ(e.teeth.chin_vertex, 24);
  EXPECT_TRUE(e.teeth.lower_teeth_offset_from_chin_mm.isApprox(expected.teeth.lower_teeth_offset_from_chin_mm));
  EXPECT_EQ(e.ibug68_vertices, expected.ibug68_vertices);
  ASSERT_EQ(e.expression_examples.size(), 3u);
  for (size_t x = 0; x < 3; ++x) {
    EXPECT_EQ(e.expression_examples[x].label, expected.expression_examples[x].label);
    EXPECT_TRUE(e.expression_examples[x].coefficients.isApprox(expected.expression_examples[x].coefficients));
  }
  EXPECT_TRUE(e.reference_h_phi.isApprox(expected.reference_h_phi));
  EXPECT_EQ(e.provenance.inputs.size(), 1u);
  EXPECT_EQ(e.provenance.inputs[0].sha256.size(), 64u);
  // The statismo part is the Basel sample's, unchanged.
  EXPECT_TRUE(model.shape.mean.isApprox(base.shape.mean));
  EXPECT_TRUE(model.shape.basis.isApprox(base.shape.basis));
  EXPECT_TRUE(model.expression->variance.isApprox(base.expression->variance));
}

TEST(Samples, FrozenFitSampleReads) {
  const FitFile fit = ReadFitFile(testing::SamplePath(kFitSample));
  const FitFile expected = TinyFit();
  EXPECT_EQ(fit.model_path, expected.model_path);
  EXPECT_TRUE(fit.shape_coefficients.isApprox(expected.shape_coefficients));
  EXPECT_TRUE(fit.color_coefficients.isApprox(expected.color_coefficients));
  EXPECT_TRUE(fit.expression_coefficients.isApprox(expected.expression_coefficients));
  EXPECT_TRUE(fit.render.rotation_rad.isApprox(expected.render.rotation_rad));
  EXPECT_TRUE(fit.render.translation_mm.isApprox(expected.render.translation_mm));
  EXPECT_DOUBLE_EQ(fit.render.focal_length_px, 1200);
  EXPECT_EQ(fit.image_width, 500);
  EXPECT_EQ(fit.image_height, 756);
  ASSERT_EQ(fit.landmarks.size(), 3u);
  EXPECT_EQ(fit.landmarks[2].landmark_id, 32);
  EXPECT_TRUE(fit.landmarks[2].image_px.isApprox(Eigen::Vector2d(270, 290)));
  EXPECT_EQ(fit.status, "ok");
  EXPECT_DOUBLE_EQ(fit.image_cost, 0.0125);
}

}  // namespace
}  // namespace mm
