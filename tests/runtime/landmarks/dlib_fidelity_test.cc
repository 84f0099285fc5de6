// Our detector and predictor against dlib's own classes on the real portraits: the same boxes (converted
// to edges, l - 0.5 .. r + 0.5) and the same points (ours unrounded, dlib's rounded to whole pixels). The
// only test that includes dlib itself.
#include <dlib/image_processing/frontal_face_detector.h>
#include <dlib/image_processing/shape_predictor.h>
#include <dlib/opencv/cv_image.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "runtime/landmarks/landmark_detector.h"
#include "tests/runtime/landmarks/real_inputs.h"

namespace mm {
namespace {

using Clock = std::chrono::steady_clock;

TEST(DlibFidelity, SameBoxesAndPointsAsDlibOnTheRealPortraits) {
  const auto start = Clock::now();
  dlib::shape_predictor reference;
  dlib::deserialize(kDefaultShapePredictorPath) >> reference;
  const double dlib_load_s = std::chrono::duration<double>(Clock::now() - start).count();
  const auto ours_start = Clock::now();
  const ShapePredictor68 ours;
  const double ours_load_s = std::chrono::duration<double>(Clock::now() - ours_start).count();
  std::printf("[ measured ] loading the predictor: dlib's deserialize %.2f s, ours %.2f s\n", dlib_load_s, ours_load_s);
  dlib::frontal_face_detector dlib_detector = dlib::get_frontal_face_detector();
  FaceDetector our_detector;

  int images = 0;
  for (const char* name : {"mona.png", "astronaut.png", "grace_hopper.jpg", "Marie_Curie.jpg"}) {
    const std::string path = testing::RealInputPath(name);
    if (path.empty()) continue;
    ++images;
    const cv::Mat image = cv::imread(path, cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(image.empty()) << path;
    std::vector<dlib::rect_detection> expected;
    if (image.channels() == 1) {
      dlib_detector(dlib::cv_image<unsigned char>(image), expected);
    } else {
      dlib_detector(dlib::cv_image<dlib::bgr_pixel>(image), expected);
    }
    const std::vector<FaceBox> faces = our_detector.Detect(image, path);
    ASSERT_EQ(faces.size(), expected.size()) << path;
    ASSERT_EQ(faces.size(), 1u) << path;
    const dlib::rectangle& r = expected[0].rect;
    EXPECT_EQ(faces[0].box_px, cv::Rect2d(r.left() - 0.5, r.top() - 0.5, r.width(), r.height())) << path;
    EXPECT_EQ(faces[0].score, expected[0].detection_confidence);

    const Landmarks2D points = ours.Predict(image, faces[0], path);
    const dlib::full_object_detection shape = image.channels() == 1
                                                  ? reference(dlib::cv_image<unsigned char>(image), r)
                                                  : reference(dlib::cv_image<dlib::bgr_pixel>(image), r);
    ASSERT_EQ(shape.num_parts(), 68u);
    double mean_rounding_px = 0;
    for (int i = 0; i < 68; ++i) {
      const Eigen::Vector2d& p = points.points[i];
      // dlib rounds with floor(x + 0.5) (dlib/geometry/vector.h): the same value, rounded, is the same pixel.
      EXPECT_EQ(static_cast<long>(std::floor(p.x() + 0.5)), shape.part(i).x()) << path << " point " << i;
      EXPECT_EQ(static_cast<long>(std::floor(p.y() + 0.5)), shape.part(i).y()) << path << " point " << i;
      mean_rounding_px += std::hypot(p.x() - shape.part(i).x(), p.y() - shape.part(i).y()) / 68;
    }
    std::printf("[ measured ] %s: dlib's rounding moves the points by %.2f px on average\n", name, mean_rounding_px);
  }
  if (images == 0) GTEST_SKIP() << testing::RealInputMissing("mona.png");
}

}  // namespace
}  // namespace mm
