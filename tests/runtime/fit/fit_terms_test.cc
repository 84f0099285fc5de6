// The derivatives of the fitting cost's terms against finite differences, on a real face shape.
#include "runtime/fit/fit_terms.h"

#include <gtest/gtest.h>

#include <memory>

#include "formats/units.h"
#include "tests/runtime/fit/fit_scene.h"
#include "tests/runtime/ict_facekit.h"

namespace mm {
namespace {

const MorphableModel* IctModel() {
  static std::unique_ptr<MorphableModel> model;
  if (!model && ict::Available()) {
    ModelFile f = ict::MakeModel(6, {"jawOpen", "mouthSmile_L"});
    ict::CompleteExtension(&f);
    model = std::make_unique<MorphableModel>(f, "ict");
  }
  return model.get();
}

TEST(FitTermsTest, GradientMatchesFiniteDifferences) {
  const MorphableModel* model = IctModel();
  if (model == nullptr) GTEST_SKIP() << "ICT-FaceKit subset not found at " << ict::Directory();
  RenderParameters p;
  p.rotation_rad = Eigen::Vector3d(DegreesToRadians(-5), DegreesToRadians(20), 0.05);
  p.translation_mm = Eigen::Vector3d(5, 20, -650);
  p.focal_length_px = 900;
  p.light_direction = Eigen::Vector3d(-0.3, 0.4, 0.86).normalized();
  const Instance truth = model->ComputeInstance(model->RandomCoefficients(3, 1.0f, true));
  const testing::FitScene scene =
      testing::RenderScene(*model, truth.vertices, truth.albedo, p, testing::TexturedBackground(640, 480, 2), 0.0, 1);
  // The state: the mean face, slightly off.
  FitState state;
  state.shape = Eigen::VectorXd::Zero(model->num_shape());
  state.color = Eigen::VectorXd::Zero(model->num_color());
  FitViewState view;
  view.expression = Eigen::VectorXd::Zero(model->num_expression());
  RenderParameters start = p;
  start.rotation_rad.y() += 0.03;
  start.translation_mm.x() += 3;
  start.ambient_rgb *= 0.9;
  view.base = start;
  view.render = ToFreeRender(start);
  state.views.push_back(view);

  // Smooth, so that the Sobel gradient the term uses is the derivative of the bilinear image it samples.
  cv::Mat rgb, smooth;
  cv::cvtColor(scene.image, rgb, cv::COLOR_BGR2RGB);
  rgb.convertTo(rgb, CV_32FC3, 1.0 / 255);
  cv::GaussianBlur(rgb, smooth, cv::Size(0, 0), 3.0);
  FitImagePyramid pyramid(smooth, 1, 16);
  ViewFrame frame;
  frame.pyramid = &pyramid;
  frame.level = 0;
  const Instance instance = model->ComputeInstance(state.CoefficientsOf(0));
  ComputeVertexNormals(instance.vertices, model->triangles(), &frame.normals);
  Renderer renderer;
  RenderOptions ro;
  renderer.Render(*model, instance, start, ro, &frame.render);
  std::mt19937_64 rng(4);
  DrawSamples(frame.render, model->triangles(), {}, 400, &rng, &frame.samples);
  for (const FitFeaturePoint& fp : scene.points) {
    if (!IsIbugContourPoint(fp.ibug_id)) frame.features.push_back({model->ibug68_vertices()[fp.ibug_id], fp.image_px});
  }
  FitStage stage;
  stage.num_shape = 3;
  stage.num_color = 1;
  stage.num_expression = 2;
  stage.fit_light = stage.fit_color = true;
  stage.weight_image = 1;
  const ColumnMap columns = ColumnMap::ForStage(*model, stage, 1, {false});
  TermWeights weights;
  weights.image = 1;
  weights.huber = 1e9;  // plain least squares: the gradient is exact
  weights.feature = 0.01;

  auto cost = [&](const FitState& s) {
    NormalEquations eq(columns.num_columns, false);
    AddViewRows(*model, s, 0, frame, columns, weights, &eq);
    eq.Finish();
    return eq.cost;
  };
  NormalEquations eq(columns.num_columns, true);
  AddViewRows(*model, state, 0, frame, columns, weights, &eq);
  eq.Finish();
  EXPECT_NEAR(eq.cost, cost(state), 1e-9 * eq.cost);
  for (int c = 0; c < columns.num_columns; ++c) {
    const double h = 1e-5;
    FitState plus = state, minus = state;
    Eigen::VectorXd d = Eigen::VectorXd::Zero(columns.num_columns);
    d[c] = h;
    ApplyStep(columns, d, &plus);
    ApplyStep(columns, -d, &minus);
    const double numeric = (cost(plus) - cost(minus)) / (2 * h);
    const double analytic = 2 * eq.gradient[c];
    // Shape and expression columns leave out the normals' change, all columns the specular highlight's
    // move with the position (fit_terms.h): 10 % there, 1 % elsewhere, plus 0.1 % of the gradient's norm.
    const bool approximate =
        c < columns.num_shape || (c >= columns.views[0].expression_start &&
                                  c < columns.views[0].expression_start + columns.views[0].num_expression);
    EXPECT_NEAR(analytic, numeric, (approximate ? 0.1 : 0.01) * std::abs(numeric) + 2e-3 * eq.gradient.norm())
        << "column " << c;
  }
}

}  // namespace
}  // namespace mm

namespace mm {
namespace {
TEST(FitImageTest, GradientIsTheDerivativeOfTheSampledImageOnSmoothImages) {
  cv::Mat image;
  testing::TexturedBackground(200, 150, 9).convertTo(image, CV_32FC3, 1.0 / 255);
  cv::GaussianBlur(image, image, cv::Size(0, 0), 3.0);
  FitImagePyramid pyramid(image, 1, 16);
  for (double y = 20.3; y < 130; y += 17.1) {
    for (double x = 20.7; x < 180; x += 23.3) {
      Eigen::Vector3d c, cx0, cx1, cy0, cy1;
      Eigen::Matrix<double, 3, 2> g;
      ASSERT_TRUE(pyramid.Sample(0, x, y, &c, &g));
      const double h = 0.25;
      pyramid.Sample(0, x - h, y, &cx0, nullptr);
      pyramid.Sample(0, x + h, y, &cx1, nullptr);
      pyramid.Sample(0, x, y - h, &cy0, nullptr);
      pyramid.Sample(0, x, y + h, &cy1, nullptr);
      EXPECT_LT((g.col(0) - (cx1 - cx0) / (2 * h)).norm(), 2e-3 + 0.05 * g.col(0).norm()) << x << " " << y;
      EXPECT_LT((g.col(1) - (cy1 - cy0) / (2 * h)).norm(), 2e-3 + 0.05 * g.col(1).norm()) << x << " " << y;
    }
  }
}
}  // namespace
}  // namespace mm
