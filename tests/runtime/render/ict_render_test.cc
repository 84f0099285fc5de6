// Rendering real face geometry (the ICT-FaceKit subset, when present next to the checkout): the open
// mouth, with teeth, gums, tongue and mouth socket behind the lips, against an independent ray caster.
#include <gtest/gtest.h>

#include "runtime/model/morphable_model.h"
#include "runtime/render/camera.h"
#include "runtime/render/rasterizer.h"
#include "tests/runtime/ict_facekit.h"
#include "tests/runtime/test_models.h"

namespace mm {
namespace {

class IctRender : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (ict::Available()) model_ = new MorphableModel(ict::MakeModel(2, {"jawOpen"}));
  }
  static void TearDownTestSuite() {
    delete model_;
    model_ = nullptr;
  }
  void SetUp() override {
    if (model_ == nullptr) GTEST_SKIP() << "ICT-FaceKit subset not found at " << ict::Directory();
  }
  static MorphableModel* model_;
};
MorphableModel* IctRender::model_ = nullptr;

// Close-up of the mouth region: every pixel's depth, triangle and segment against ray casting through all
// triangles of the mesh.
void CheckAgainstRayCast(const MorphableModel& model, const Coefficients& c, const RenderParameters& p, int w, int h,
                         int* counts) {
  const Instance inst = model.ComputeInstance(c);
  RenderOptions opt;
  opt.width = w;
  opt.height = h;
  Renderer renderer;
  RenderedImage img;
  renderer.Render(inst.vertices, inst.albedo, model.triangles(), model.vertex_segments(), p, opt, &img);
  const Eigen::Matrix3d r = RotationFromAngles<double>(p.rotation_rad);
  const Eigen::Matrix3Xd q = (r * inst.vertices.cast<double>()).colwise() + p.translation_mm;
  const Eigen::Vector2d centre = ImageCenter(p, w, h);
  int mismatched = 0, checked = 0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector3d dir((x - centre.x()) / p.focal_length_px, -(y - centre.y()) / p.focal_length_px, -1.0);
      bool ambiguous = false;
      int tri = -1;
      Eigen::Vector3d bary;
      const double s =
          testing::RayCastPixel(q, model.triangles(), dir, p.focal_length_px, 0.02, &ambiguous, &tri, &bary);
      if (ambiguous) continue;
      ++checked;
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      ASSERT_EQ(img.mask[i], std::isfinite(s) ? 1 : 0) << x << "," << y;
      if (!std::isfinite(s)) continue;
      // Depth: the nearest surface. Where two surfaces touch (teeth against gums) either triangle may win
      // within float precision, so compare depths, not ids.
      if (std::abs(img.depth[i] - s) > 1e-4 * s) ++mismatched;
      int k = 0;
      bary.maxCoeff(&k);
      const std::uint8_t expected_segment = model.vertex_segments()[model.triangles()(k, tri)];
      if (img.segment[i] == expected_segment) counts[expected_segment]++;
    }
  }
  EXPECT_GT(checked, w * h * 9 / 10);
  EXPECT_LE(mismatched, checked / 1000) << "pixels whose depth is not the nearest surface's";
}

// The mouth opening of jawOpen is near (0, -40, 110) mm in the model frame: look at it from 400 mm.
RenderParameters MouthCloseUp() {
  RenderParameters p;
  p.translation_mm = Eigen::Vector3d(0, 40, -510);
  p.focal_length_px = 900;
  return p;
}

TEST_F(IctRender, ProfileAtNinetyDegreesMatchesRayCastingAndHidesTheFarSide) {
  RenderParameters p;
  p.rotation_rad = Eigen::Vector3d(0, 1.5707963267948966, 0);
  p.translation_mm = Eigen::Vector3d(0, 0, -900);
  p.focal_length_px = 150;
  int counts[kNumSegments] = {0};
  CheckAgainstRayCast(*model_, Coefficients{}, p, 64, 48, counts);
  EXPECT_GT(counts[static_cast<int>(Segment::kSkin)], 300);
  // Full resolution: no vertex of the far half (model x > 30 mm goes to camera depth 900 + x) is visible,
  // many of the near half are.
  const Instance inst = model_->ComputeInstance(Coefficients{});
  RenderOptions opt;
  opt.width = 320;
  opt.height = 240;
  p.focal_length_px = 750;
  Renderer renderer;
  RenderedImage img;
  renderer.Render(*model_, inst, p, opt, &img);
  int far_visible = 0, near_visible = 0;
  for (int v = 0; v < model_->num_vertices(); ++v) {
    if (inst.vertices(0, v) > 30) far_visible += img.vertex_visible[v];
    if (inst.vertices(0, v) < -30) near_visible += img.vertex_visible[v];
  }
  EXPECT_EQ(far_visible, 0);
  EXPECT_GT(near_visible, 1000);
}

TEST_F(IctRender, OpenAndClosedMouthCloseUpsMatchRayCasting) {
  int open[kNumSegments] = {0}, closed[kNumSegments] = {0};
  CheckAgainstRayCast(*model_, model_->WithExpression(Coefficients{}, "jawOpen"), MouthCloseUp(), 64, 48, open);
  CheckAgainstRayCast(*model_, Coefficients{}, MouthCloseUp(), 64, 48, closed);
  const int interior = static_cast<int>(Segment::kMouthInterior), teeth = static_cast<int>(Segment::kUpperTeeth);
  std::printf("segment pixels (skin, mouth interior, teeth): open %d %d %d, closed %d %d %d\n", open[0], open[interior],
              open[teeth], closed[0], closed[interior], closed[teeth]);
  EXPECT_GT(open[0], 100);
  // Open: the mouth interior shows through the lips; closed: at most the seam between the lips.
  EXPECT_GT(open[interior], 50);
  EXPECT_LT(closed[interior] + closed[teeth], open[interior] / 10);
}

}  // namespace
}  // namespace mm
