// Still reanimation against a render with known answers: an ICT-FaceKit face (real face shapes, test data
// only) rendered with known coefficients, pose, light and colour over a textured background, its "fit"
// the true parameters with the texture extracted from the image. The reanimated image must equal a direct
// render of the same person with the new mouth inside the face, and the pixels the new face no longer
// covers must show the continued background, not the old face.
#include "runtime/reanimate/still_reanimator.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "formats/error.h"
#include "formats/units.h"
#include "runtime/reanimate/mouth_trajectory.h"
#include "runtime/texture/texture_extraction.h"
#include "tests/runtime/fit/fit_scene.h"
#include "tests/runtime/ict_facekit.h"
#include "tests/runtime/reanimate/pixel_differences.h"

namespace mm {
namespace {

const MorphableModel* IctModel() {
  static std::unique_ptr<MorphableModel> model;
  if (!model && ict::Available()) {
    ModelFile f = ict::MakeModel(10, {"jawOpen", "mouthClose", "mouthSmile_L", "mouthSmile_R", "mouthFunnel"});
    ict::CompleteExtension(&f);
    model = std::make_unique<MorphableModel>(f, "ict");
  }
  return model.get();
}

RenderParameters SceneParameters() {
  RenderParameters p;
  p.rotation_rad = Eigen::Vector3d(DegreesToRadians(4), DegreesToRadians(-12), DegreesToRadians(2));
  p.focal_length_px = 900;
  p.translation_mm = Eigen::Vector3d(5, 10, -600);
  testing::SetSceneLight(&p);
  return p;
}

struct Scene {
  Coefficients truth;
  cv::Mat background;
  testing::FitScene rendered;
  FitFile fit;
};

// The person with the mouth open (jawOpen at 0.7), rendered and "fitted" with the true parameters.
Scene MakeScene(const MorphableModel& model) {
  Scene s;
  s.truth = model.RandomCoefficients(11, 0.8f, false);
  s.truth.expression = 0.7f * model.ExpressionCoefficients("jawOpen");
  const Instance instance = model.ComputeInstance(s.truth);
  s.background = testing::TexturedBackground(480, 480, 5);
  s.rendered = testing::RenderScene(model, instance.vertices, instance.albedo, SceneParameters(), s.background, 0, 1);
  s.fit.shape_coefficients = s.truth.shape.cast<double>();
  s.fit.color_coefficients = s.truth.color.cast<double>();
  s.fit.expression_coefficients = s.truth.expression.cast<double>();
  s.fit.render = SceneParameters();
  s.fit.image_width = 480;
  s.fit.image_height = 480;
  TextureView view{s.truth, s.fit.render, s.rendered.image};
  const ExtractedTexture texture = ExtractTexture(model, {view});
  s.fit.extracted_texture = Eigen::Map<const Eigen::VectorXf>(texture.albedo.data(), texture.albedo.size());
  s.fit.texture_valid = texture.valid;
  return s;
}

using testing::Differences;
using testing::Percentile;

TEST(StillReanimatorTest, TheNewMouthEqualsADirectRenderOfTheSameInstance) {
  const MorphableModel* model = IctModel();
  if (model == nullptr) GTEST_SKIP() << "ICT-FaceKit data absent";
  const Scene s = MakeScene(*model);
  // The direct render has no cavity shading: compare like with like.
  StillReanimationOptions options;
  options.cavity_light = 1;
  StillReanimator reanimator(*model, s.fit, s.rendered.image, options);

  // A new mouth: a smile with the jaw a little open.
  const Eigen::VectorXf gamma = 0.2f * model->ExpressionCoefficients("jawOpen") +
                                0.8f * model->ExpressionCoefficients("mouthSmile_L") +
                                0.8f * model->ExpressionCoefficients("mouthSmile_R");
  cv::Mat reanimated;
  reanimator.RenderFrame(gamma, &reanimated);

  Coefficients direct = s.truth;
  direct.expression = gamma;
  const Instance instance = model->ComputeInstance(direct);
  const testing::FitScene truth =
      testing::RenderScene(*model, instance.vertices, instance.albedo, SceneParameters(), s.background, 0, 1);

  // Inside the new face, 2 px away from its outline (the outline itself is anti-aliased differently).
  cv::Mat inside = reanimator.last_face_mask().clone();
  cv::erode(inside, inside, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)));
  const std::vector<int> d = Differences(reanimated, truth.image, inside);
  ASSERT_GT(d.size(), 20000u);
  double mean = 0;
  for (int v : d) mean += v;
  mean /= static_cast<double>(d.size());
  std::printf("inside the face (%zu px): mean %.2f, p50 %.0f, p95 %.0f, p99 %.0f grey levels\n", d.size(), mean,
              Percentile(d, 0.5), Percentile(d, 0.95), Percentile(d, 0.99));
  // "To within a few grey levels": 95 % of the face within 3, the mean within 1.5.
  EXPECT_LE(Percentile(d, 0.95), 3.0);
  EXPECT_LE(mean, 1.5);

  // The same frame with the work restricted to what moves: equal to the full frame within a grey level
  // or two (vertices that move by less than 0.05 mm are left where the fit put them).
  reanimator.SetMotionRange({gamma});
  EXPECT_LT(reanimator.num_moving_vertices(), model->num_vertices());
  cv::Mat restricted;
  reanimator.RenderFrame(gamma, &restricted);
  // Inside the face as above (on the outline the full frame blends the unchanged silhouette with the
  // continued background, the restricted one leaves it as it was).
  const std::vector<int> r = Differences(restricted, reanimated, inside);
  const std::vector<int> rd = Differences(restricted, truth.image, inside);
  double rd_mean = 0;
  for (int v : rd) rd_mean += v;
  rd_mean /= static_cast<double>(rd.size());
  std::printf(
      "restricted to %d moving vertices, %d x %d px: vs the full frame p99.9 %.0f, max %d; vs the direct "
      "render mean %.2f, p95 %.0f grey levels\n",
      reanimator.num_moving_vertices(), reanimator.region().width, reanimator.region().height, Percentile(r, 0.999),
      r.back(), rd_mean, Percentile(rd, 0.95));
  EXPECT_LE(Percentile(r, 0.999), 2.0);
  EXPECT_LE(Percentile(rd, 0.95), 3.0);
  EXPECT_LE(rd_mean, 1.5);

  if (const char* dir = std::getenv("MM_REANIMATE_TEST_PICTURES")) {
    cv::imwrite(std::string(dir) + "/still-original.png", s.rendered.image);
    cv::imwrite(std::string(dir) + "/still-reanimated.png", reanimated);
    cv::imwrite(std::string(dir) + "/still-direct.png", truth.image);
    cv::imwrite(std::string(dir) + "/still-background.png", reanimator.continued_background());
  }
}

TEST(StillReanimatorTest, RevealedPixelsShowTheContinuedBackground) {
  const MorphableModel* model = IctModel();
  if (model == nullptr) GTEST_SKIP() << "ICT-FaceKit data absent";
  const Scene s = MakeScene(*model);
  StillReanimator reanimator(*model, s.fit, s.rendered.image);
  // Closing the mouth raises the chin: pixels below it are revealed.
  cv::Mat closed;
  reanimator.RenderFrame(NeutralMouth(*model), &closed);
  const cv::Mat now = reanimator.last_face_mask();
  cv::Mat revealed = reanimator.original_face_mask() & (now == 0);
  const int count = cv::countNonZero(revealed);
  ASSERT_GT(count, 200) << "closing the jaw revealed too few pixels to measure";
  // Not the old chin: far from the original image there, near the true background (a smooth pattern
  // reflected across the contour).
  const std::vector<int> to_old = Differences(closed, s.rendered.image, revealed);
  const std::vector<int> to_background = Differences(closed, s.background, revealed);
  std::printf("revealed %d px: median difference to the old face %.0f, to the true background %.0f grey levels\n",
              count, Percentile(to_old, 0.5), Percentile(to_background, 0.5));
  EXPECT_LT(Percentile(to_background, 0.5), Percentile(to_old, 0.5));
  EXPECT_LE(Percentile(to_background, 0.5), 12.0);
  // Outside the original face and the new one nothing changes.
  cv::Mat elsewhere = (reanimator.original_face_mask() == 0) & (now == 0);
  cv::erode(elsewhere, elsewhere, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
  const std::vector<int> outside = Differences(closed, s.rendered.image, elsewhere);
  EXPECT_EQ(outside.back(), 0);
}

TEST(StillReanimatorTest, AFitOfAnotherModelOrImageSizeIsRefused) {
  const MorphableModel* model = IctModel();
  if (model == nullptr) GTEST_SKIP() << "ICT-FaceKit data absent";
  Scene s = MakeScene(*model);
  cv::Mat small;
  cv::resize(s.rendered.image, small, cv::Size(240, 240));
  EXPECT_THROW(StillReanimator(*model, s.fit, small), OptionsError);
  s.fit.shape_coefficients.conservativeResize(s.fit.shape_coefficients.size() + 1);
  s.fit.shape_coefficients[s.fit.shape_coefficients.size() - 1] = 0;
  EXPECT_THROW(StillReanimator(*model, s.fit, s.rendered.image), OptionsError);
}

}  // namespace
}  // namespace mm
