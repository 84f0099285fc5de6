// Texture extraction against known truth: a face with a known albedo pattern rendered with known light and
// colour transform; inverting them at the visible vertices must give back the albedo.
#include "runtime/texture/texture_extraction.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "formats/units.h"
#include "runtime/render/rasterizer.h"
#include "tests/runtime/ict_facekit.h"

namespace mm {
namespace {

const MorphableModel* IctModel() {
  static std::unique_ptr<MorphableModel> model;
  if (!model && ict::Available()) {
    ModelFile f = ict::MakeModel(4, {"jawOpen"});
    ict::CompleteExtension(&f);
    model = std::make_unique<MorphableModel>(f, "ict");
  }
  return model.get();
}

struct Scene {
  Coefficients coefficients;
  RenderParameters render;
  Eigen::Matrix3Xf albedo;  // the truth
  cv::Mat image;            // CV_32FC3 r, g, b (no 8-bit rounding)
};

Scene MakeScene(const MorphableModel& model, double contrast) {
  Scene s;
  s.coefficients = model.RandomCoefficients(3, 0.5f, true);
  const Instance instance = model.ComputeInstance(s.coefficients);
  s.albedo = instance.albedo;
  for (int v = 0; v < model.num_vertices(); ++v) {  // a smooth pattern of 40 mm period
    const Eigen::Vector3f p = instance.vertices.col(v);
    s.albedo.col(v) *= 0.8f + 0.3f * std::sin(p.x() / 6.4f) * std::cos(p.y() / 6.4f);
  }
  s.render.rotation_rad = Eigen::Vector3d(DegreesToRadians(-5), DegreesToRadians(20), 0);
  s.render.translation_mm = Eigen::Vector3d(0, 20, -600);
  s.render.focal_length_px = 1000;
  s.render.light_direction = Eigen::Vector3d(-0.3, 0.4, 0.87).normalized();
  s.render.ambient_rgb = Eigen::Vector3d(0.4, 0.38, 0.36);
  s.render.directional_rgb = Eigen::Vector3d(0.6, 0.6, 0.55);
  s.render.color_contrast = contrast;
  s.render.gains = Eigen::Vector3d(1.1, 1.0, 0.9);
  s.render.offsets = Eigen::Vector3d(0.02, 0.01, 0.0);
  Renderer renderer;
  RenderOptions ro;
  RenderedImage out;
  renderer.Render(instance.vertices, s.albedo, model.triangles(), model.vertex_segments(), s.render, ro, &out);
  s.image = cv::Mat(ro.height, ro.width, CV_32FC3);
  for (int y = 0; y < ro.height; ++y) {
    for (int x = 0; x < ro.width; ++x) {
      const Eigen::Vector3f c = out.Color(x, y);
      s.image.at<cv::Vec3f>(y, x) = cv::Vec3f(c[0], c[1], c[2]);
    }
  }
  return s;
}

TEST(TextureExtractionTest, InvertsTheLightAndColourTransformAtVisibleVertices) {
  const MorphableModel* model = IctModel();
  if (model == nullptr) GTEST_SKIP() << "ICT-FaceKit subset not found at " << ict::Directory();
  const Scene s = MakeScene(*model, 0.9);
  const ExtractedTexture t = ExtractTexture(*model, {{s.coefficients, s.render, s.image}});
  double sum = 0;
  int n = 0, valid = 0;
  for (int v = 0; v < model->num_vertices(); ++v) {
    valid += t.valid[v];
    if (t.weight[v] < 1 || model->vertex_segments()[v] != static_cast<std::uint8_t>(Segment::kSkin)) continue;
    sum += (t.albedo.col(v) - s.albedo.col(v)).norm();
    ++n;
  }
  std::printf("%d vertices seen head-on, mean albedo error %.4f; %d valid\n", n, sum / n, valid);
  ASSERT_GT(n, 3000);
  // Colour values 0..1: the error left is the bilinear reading of the interpolated pixels around a vertex.
  EXPECT_LT(sum / n, 0.01);
}

TEST(TextureExtractionTest, GreyImagesTakeTheBrightnessFromTheImage) {
  const MorphableModel* model = IctModel();
  if (model == nullptr) GTEST_SKIP() << "ICT-FaceKit subset not found at " << ict::Directory();
  const Scene s = MakeScene(*model, 0.0);
  const ExtractedTexture t = ExtractTexture(*model, {{s.coefficients, s.render, s.image}});
  const Instance model_colour = model->ComputeInstance(s.coefficients);
  const Eigen::RowVector3f w(0.3f, 0.59f, 0.11f);
  double sum = 0;
  int n = 0;
  for (int v = 0; v < model->num_vertices(); ++v) {
    if (t.weight[v] < 1 || model->vertex_segments()[v] != static_cast<std::uint8_t>(Segment::kSkin)) continue;
    // Only the luminance of the albedo is in a grey image: it must come back; the hue is the model's.
    sum += std::abs(w.dot(t.albedo.col(v)) - w.dot(s.albedo.col(v)));
    ++n;
    EXPECT_NEAR(t.albedo(0, v) / t.albedo(1, v), model_colour.albedo(0, v) / model_colour.albedo(1, v), 1e-3);
  }
  ASSERT_GT(n, 3000);
  EXPECT_LT(sum / n, 0.01);
}

}  // namespace
}  // namespace mm
