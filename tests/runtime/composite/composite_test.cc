// Compositing a rendered face over a background: the coverage ramp from a binary mask and the blend.
#include "runtime/composite/composite.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>

#include "formats/error.h"

namespace mm {
namespace {

constexpr int kWidth = 160, kHeight = 120;

cv::Mat MaskWhere(const std::function<bool(int, int)>& inside) {
  cv::Mat mask(kHeight, kWidth, CV_8U);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) mask.at<uchar>(y, x) = inside(x, y) ? 255 : 0;
  }
  return mask;
}

TEST(CompositeTest, CoverageIsOneInsideZeroOutsideAndBetweenAtTheEdge) {
  const cv::Mat mask = MaskWhere([](int x, int y) { return x >= 40 && x < 120 && y >= 30 && y < 90; });
  const cv::Mat alpha = CoverageFromMask(mask);
  ASSERT_EQ(alpha.type(), CV_32FC1);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      const float a = alpha.at<float>(y, x);
      const bool inside = mask.at<uchar>(y, x) != 0;
      const bool edge = inside && (x == 40 || x == 119 || y == 30 || y == 89);
      if (!inside) {
        ASSERT_EQ(a, 0.f) << x << ", " << y;
      } else if (edge) {
        ASSERT_GT(a, 0.f) << x << ", " << y;
        ASSERT_LT(a, 1.f) << x << ", " << y;
      } else if (x > 41 && x < 118 && y > 31 && y < 88) {
        ASSERT_EQ(a, 1.f) << x << ", " << y;  // 2 px or more from the edge
      }
    }
  }
  // The documented ramp: r / 1.5 with r = 1 at an edge pixel (corners too), 2 one pixel further in.
  EXPECT_FLOAT_EQ(alpha.at<float>(60, 40), 1 / 1.5f);
  EXPECT_FLOAT_EQ(alpha.at<float>(30, 40), 1 / 1.5f);
  EXPECT_FLOAT_EQ(alpha.at<float>(60, 41), 1.f);
  // At an inner corner the nearest outside pixel is diagonal: r = sqrt(2).
  cv::Mat notched = mask.clone();
  notched(cv::Rect(100, 30, 20, 20)).setTo(0);  // the box's top right corner cut away
  EXPECT_NEAR(CoverageFromMask(notched).at<float>(50, 99), std::sqrt(2.f) / 1.5f, 1e-5);
  CoverageOptions wide;
  wide.ramp_width_px = 3;
  EXPECT_FLOAT_EQ(CoverageFromMask(mask, wide).at<float>(60, 41), 2 / 3.f);
}

TEST(CompositeTest, ImageBorderIsNotAnEdge) {
  const cv::Mat mask = MaskWhere([](int x, int) { return x < 50; });
  const cv::Mat alpha = CoverageFromMask(mask);
  EXPECT_EQ(alpha.at<float>(0, 0), 1.f);
  EXPECT_EQ(alpha.at<float>(kHeight - 1, 10), 1.f);
  EXPECT_LT(alpha.at<float>(60, 49), 1.f);
}

// A straight oblique edge: along every row the composite goes from the face colour to the background
// colour monotonically, through at least one value strictly between them.
TEST(CompositeTest, StraightEdgeHasAnAntialiasedRamp) {
  const cv::Mat mask = MaskWhere([](int x, int y) { return x < 60 + 0.35 * y; });
  const cv::Mat face(kHeight, kWidth, CV_32FC3, cv::Scalar(0.8, 0.6, 0.2));  // r, g, b
  cv::Mat image(kHeight, kWidth, CV_8UC3, cv::Scalar(10, 20, 30));           // b, g, r
  CompositeOver(face, CoverageFromMask(mask), &image);
  const cv::Vec3b face_bgr(51, 153, 204);
  EXPECT_EQ(image.at<cv::Vec3b>(50, 5), face_bgr);
  EXPECT_EQ(image.at<cv::Vec3b>(50, kWidth - 5), cv::Vec3b(10, 20, 30));
  for (int y = 0; y < kHeight; ++y) {
    int between = 0;
    for (int x = 1; x < kWidth; ++x) {
      const int r = image.at<cv::Vec3b>(y, x)[2], r_left = image.at<cv::Vec3b>(y, x - 1)[2];
      ASSERT_LE(r, r_left) << "row " << y << " column " << x;
      between += r > 30 && r < 204;
    }
    EXPECT_GE(between, 1) << "row " << y;
    EXPECT_LE(between, 2) << "row " << y;  // about 1 px wide
  }
}

TEST(CompositeTest, EightBitFaceAndClampedAlpha) {
  const cv::Mat face(kHeight, kWidth, CV_8UC3, cv::Scalar(200, 100, 0));
  cv::Mat image(kHeight, kWidth, CV_8UC3, cv::Scalar(0, 100, 200));
  cv::Mat alpha = cv::Mat::zeros(kHeight, kWidth, CV_32F);
  alpha.at<float>(10, 10) = 0.5f;
  alpha.at<float>(20, 30) = 7.f;   // clamped to 1
  alpha.at<float>(30, 30) = -1.f;  // nothing
  CompositeOver(face, alpha, &image);
  EXPECT_EQ(image.at<cv::Vec3b>(10, 10), cv::Vec3b(100, 100, 100));
  EXPECT_EQ(image.at<cv::Vec3b>(20, 30), cv::Vec3b(200, 100, 0));
  EXPECT_EQ(image.at<cv::Vec3b>(30, 30), cv::Vec3b(0, 100, 200));
  EXPECT_EQ(image.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 100, 200));
}

TEST(CompositeTest, NonZeroBounds) {
  cv::Mat m = cv::Mat::zeros(kHeight, kWidth, CV_32F);
  EXPECT_TRUE(NonZeroBounds(m).empty());
  m.at<float>(7, 90) = 0.1f;
  m.at<float>(40, 12) = 1.f;
  EXPECT_EQ(NonZeroBounds(m), cv::Rect(12, 7, 79, 34));
  cv::Mat m8 = cv::Mat::zeros(kHeight, kWidth, CV_8U);
  m8.at<uchar>(kHeight - 1, kWidth - 1) = 1;
  EXPECT_EQ(NonZeroBounds(m8), cv::Rect(kWidth - 1, kHeight - 1, 1, 1));
}

void ExpectOneLineError(const std::function<void()>& f, const std::string& fragment) {
  try {
    f();
    ADD_FAILURE() << "no OptionsError; expected one naming " << fragment;
  } catch (const OptionsError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(fragment), std::string::npos) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
  }
}

TEST(CompositeTest, BadInput) {
  const cv::Mat face(kHeight, kWidth, CV_32FC3, cv::Scalar(0.5, 0.5, 0.5));
  const cv::Mat alpha(kHeight, kWidth, CV_32F, cv::Scalar(1));
  cv::Mat image(kHeight, kWidth, CV_8UC3, cv::Scalar(0, 0, 0));
  ExpectOneLineError([&] { CompositeOver(face, alpha, nullptr); }, "image is empty");
  cv::Mat grey(kHeight, kWidth, CV_8UC1);
  ExpectOneLineError([&] { CompositeOver(face, alpha, &grey); }, "image type CV_8UC1");
  ExpectOneLineError([&] { CompositeOver(cv::Mat(kHeight, kWidth, CV_64FC3), alpha, &image); },
                     "face_rgb type CV_64FC3");
  ExpectOneLineError([&] { CompositeOver(face, cv::Mat(kHeight, kWidth, CV_8U), &image); }, "alpha type CV_8UC1");
  ExpectOneLineError([&] { CompositeOver(face, alpha(cv::Rect(0, 0, 10, 10)).clone(), &image); }, "alpha 10 x 10");
  ExpectOneLineError([&] { CoverageFromMask(cv::Mat()); }, "mask is empty");
  ExpectOneLineError([&] { CoverageFromMask(alpha); }, "mask type CV_32FC1");
  CoverageOptions bad;
  bad.ramp_width_px = 0;
  ExpectOneLineError([&] { CoverageFromMask(cv::Mat(4, 4, CV_8U), bad); }, "CoverageOptions.ramp_width_px = 0");
}

}  // namespace
}  // namespace mm
