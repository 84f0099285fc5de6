// Background continuation (seed paper section 3.3, eq. 9) against patterns with a known continuation: a
// pattern that is symmetric under reflection across the contour (stripes perpendicular to a straight
// contour, spokes around a disc) must come back unchanged inside the stripe, whatever colour the face had.
// With MM_COMPOSITE_TEST_PICTURES=DIR the tests write their images there (before, after, d, the warp).
#include "runtime/composite/background_continuation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "formats/error.h"
#include "formats/units.h"

namespace mm {
namespace {

constexpr int kWidth = 240, kHeight = 200;
const cv::Vec3b kFaceColour(40, 190, 70);

// An image whose pixel (x, y) is grey level f(x, y) in every channel (rounded, clamped to 0..255).
cv::Mat PatternImage(const std::function<double(double, double)>& f, int width = kWidth, int height = kHeight) {
  cv::Mat image(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const uchar v = cv::saturate_cast<uchar>(std::lround(f(x, y)));
      image.at<cv::Vec3b>(y, x) = cv::Vec3b(v, v, v);
    }
  }
  return image;
}

cv::Mat MaskWhere(const std::function<bool(double, double)>& inside, int width = kWidth, int height = kHeight) {
  cv::Mat mask(height, width, CV_8U);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) mask.at<uchar>(y, x) = inside(x, y) ? 255 : 0;
  }
  return mask;
}

// The pattern with the face painted over in one colour: the original photograph's strong edge.
cv::Mat WithFace(const cv::Mat& pattern, const cv::Mat& mask) {
  cv::Mat image = pattern.clone();
  image.setTo(kFaceColour, mask);
  return image;
}

// Stripes of period 12 px: 128 + 100 sin(2 pi s / 12) along direction (cos a, sin a).
std::function<double(double, double)> Stripes(double angle_rad) {
  return [=](double x, double y) {
    const double s = x * std::cos(angle_rad) + y * std::sin(angle_rad);
    return 128 + 100 * std::sin(2 * kPi * s / 12);
  };
}

// 24 spokes around (cx, cy): symmetric under reflection across any circle around that centre.
std::function<double(double, double)> Spokes(double cx, double cy) {
  return [=](double x, double y) { return 128 + 100 * std::sin(24 * std::atan2(y - cy, x - cx)); };
}

struct Error {
  double mean = 0, max = 0;
  int count = 0;
};

// |after - expected| (grey levels, channel 0) over the pixels where `where` is non-zero.
Error Compare(const cv::Mat& after, const cv::Mat& expected, const cv::Mat& where) {
  Error e;
  for (int y = 0; y < after.rows; ++y) {
    for (int x = 0; x < after.cols; ++x) {
      if (!where.at<uchar>(y, x)) continue;
      const double d = std::abs(after.at<cv::Vec3b>(y, x)[0] - double(expected.at<cv::Vec3b>(y, x)[0]));
      e.mean += d, e.max = std::max(e.max, d), ++e.count;
    }
  }
  if (e.count > 0) e.mean /= e.count;
  return e;
}

void WritePictures(const std::string& name, const cv::Mat& before, const ContinuedBackground& c) {
  const char* dir = std::getenv("MM_COMPOSITE_TEST_PICTURES");
  if (dir == nullptr) return;
  const std::string base = std::string(dir) + "/" + name;
  cv::imwrite(base + "-before.png", before);
  cv::imwrite(base + "-after.png", c.image);
  double max_d = 0;
  cv::minMaxLoc(c.distance_px, nullptr, &max_d);
  cv::Mat d8;
  c.distance_px.convertTo(d8, CV_8U, max_d > 0 ? 255 / max_d : 1);
  cv::imwrite(base + "-distance.png", d8);
  // The warp as colour: hue = direction, value = length (relative to the longest).
  cv::Mat channels[2], magnitude, angle_deg;
  cv::split(c.warp, channels);
  cv::cartToPolar(channels[0], channels[1], magnitude, angle_deg, true);
  double max_m = 0;
  cv::minMaxLoc(magnitude, nullptr, &max_m);
  cv::Mat hsv[3] = {angle_deg / 2, cv::Mat(magnitude.size(), CV_32F, cv::Scalar(255)),
                    magnitude * (max_m > 0 ? 255 / max_m : 1)};
  cv::Mat merged, hsv8, bgr;
  cv::merge(hsv, 3, merged);
  merged.convertTo(hsv8, CV_8UC3);
  cv::cvtColor(hsv8, bgr, cv::COLOR_HSV2BGR);
  cv::imwrite(base + "-warp.png", bgr);
  // All four side by side, magnified 3 times (pixels as squares), for looking at.
  cv::Mat d_bgr, sheet, magnified;
  cv::cvtColor(d8, d_bgr, cv::COLOR_GRAY2BGR);
  cv::hconcat(std::vector<cv::Mat>{before, c.image, d_bgr, bgr}, sheet);
  cv::resize(sheet, magnified, cv::Size(), 3, 3, cv::INTER_NEAREST);
  cv::imwrite(base + "-sheet.png", magnified);
}

BackgroundContinuationOptions Options(double stripe_px, DistanceMethod method = DistanceMethod::kExact) {
  BackgroundContinuationOptions o;
  o.stripe_width_px = stripe_px;
  o.method = method;
  o.inner_blend_px = 0;  // the pattern's own values up to the stripe's end
  return o;
}

cv::Mat Within(const cv::Mat& distance_px, double lo, double hi) {
  cv::Mat in_range;
  cv::inRange(distance_px, lo, hi, in_range);
  return in_range;
}

// A straight horizontal contour, stripes perpendicular to it: the mirror points fall on pixel centres and
// the continuation is the pattern itself, exactly.
TEST(BackgroundContinuationTest, StraightContourContinuesPerpendicularStripes) {
  const cv::Mat pattern = PatternImage(Stripes(0));  // vertical stripes
  const cv::Mat mask = MaskWhere([](double, double y) { return y >= 100; });
  const ContinuedBackground c = ContinueBackground(WithFace(pattern, mask), mask, Options(20));
  WritePictures("straight", WithFace(pattern, mask), c);
  EXPECT_EQ(cv::countNonZero(c.filled), 20 * kWidth);  // rows 100..119: d = 0.5 .. 19.5
  EXPECT_FLOAT_EQ(c.distance_px.at<float>(100, 7), 0.5f);
  EXPECT_FLOAT_EQ(c.distance_px.at<float>(119, 7), 19.5f);
  EXPECT_FLOAT_EQ(c.warp.at<cv::Vec2f>(105, 50)[1], -11.f);  // row 105 takes row 94's colour
  const Error e = Compare(c.image, pattern, c.filled);
  std::printf("straight contour, stripe 20 px: grey error mean %.2f max %.0f\n", e.mean, e.max);
  EXPECT_LE(e.max, 1.0);  // the 8-bit rounding
  EXPECT_EQ(c.num_shortened + c.num_nearest, 0);
}

struct DirectionError {
  double mean_deg = 0, max_deg = 0;
  double max_sideways_px = 0;  // the mirror point's distance from the true normal through the pixel
};

// The warp's direction against the true outward normal at each pixel where `where` is non-zero.
DirectionError WarpDirectionError(const cv::Mat& warp, const cv::Mat& where,
                                  const std::function<cv::Point2d(int, int)>& outward) {
  DirectionError e;
  int count = 0;
  for (int y = 0; y < warp.rows; ++y) {
    for (int x = 0; x < warp.cols; ++x) {
      if (!where.at<uchar>(y, x)) continue;
      const cv::Vec2f& w = warp.at<cv::Vec2f>(y, x);
      const cv::Point2d n = outward(x, y);
      const double cross = w[0] * n.y - w[1] * n.x, dot = w[0] * n.x + w[1] * n.y;
      const double angle_deg = std::abs(RadiansToDegrees(std::atan2(cross, dot)));
      e.mean_deg += angle_deg, e.max_deg = std::max(e.max_deg, angle_deg), ++count;
      e.max_sideways_px = std::max(e.max_sideways_px, std::abs(cross) / std::hypot(n.x, n.y));
    }
  }
  if (count > 0) e.mean_deg /= count;
  return e;
}

// An oblique straight contour (30 degrees) with stripes perpendicular to it. The mirror points fall between
// pixel centres (bilinear interpolation of this sinusoid errs by up to 100 (2 pi / 12)^2 / 8 = 3.4 grey
// levels), and the contour's normal comes from a pixel staircase: a sideways error of s px costs up to
// 52 s grey levels here (the stripes' steepest slope, 100 * 2 pi / 12 per px).
TEST(BackgroundContinuationTest, ObliqueContourContinuesPerpendicularStripes) {
  const double a = DegreesToRadians(30);
  const cv::Point2d n(-std::sin(a), std::cos(a));    // the contour's normal, into the face
  const cv::Mat pattern = PatternImage(Stripes(a));  // stripes along n
  const cv::Mat mask = MaskWhere([&](double x, double y) { return (x - 120) * n.x + (y - 100) * n.y > 0; });
  const ContinuedBackground c = ContinueBackground(WithFace(pattern, mask), mask, Options(15));
  WritePictures("oblique", WithFace(pattern, mask), c);
  // Away from the image border, where the contour's reflection leaves the image.
  cv::Mat inner = c.filled.clone();
  inner(cv::Rect(0, 0, 40, kHeight)).setTo(0);
  inner(cv::Rect(kWidth - 40, 0, 40, kHeight)).setTo(0);
  const Error e = Compare(c.image, pattern, inner);
  const DirectionError g = WarpDirectionError(c.warp, inner, [&](int, int) { return -n; });
  std::printf(
      "oblique contour, stripe 15 px: grey error mean %.2f max %.0f; direction error mean %.2f max %.2f "
      "deg, sideways <= %.2f px\n",
      e.mean, e.max, g.mean_deg, g.max_deg, g.max_sideways_px);
  ASSERT_GT(e.count, 2000);
  EXPECT_LE(g.mean_deg, 0.5);
  EXPECT_LE(g.max_sideways_px, 0.5);
  EXPECT_LE(e.mean, 5.0);  // 0.1 px sideways at the steepest slope
  EXPECT_LE(e.max, 30.0);  // 0.5 px sideways
}

// A disc over spokes around its centre: the contour is curved, the mirror is along the radius, and the
// spokes continue into the disc. The mirror points lie at radii 70 to 106 px, where the spokes' period is
// 18 to 28 px (steepest slope 35 grey levels per px). The mask is a digitised circle: near the axes and the
// diagonals it runs straight for about sqrt(2 r) = 12 px, so its own normal there is off the true circle's
// by up to a few degrees; blurred by normal_smoothing_px the mirror point stays within 1.5 px of the true
// normal at 36 px.
TEST(BackgroundContinuationTest, DiscContinuesSpokes) {
  const cv::Point2d centre(120.3, 99.6);
  const cv::Mat pattern = PatternImage(Spokes(centre.x, centre.y));
  const cv::Mat mask = MaskWhere([&](double x, double y) { return std::hypot(x - centre.x, y - centre.y) < 70; });
  for (const DistanceMethod method : {DistanceMethod::kExact, DistanceMethod::kIterative}) {
    const ContinuedBackground c = ContinueBackground(WithFace(pattern, mask), mask, Options(18, method));
    if (method == DistanceMethod::kExact) WritePictures("disc", WithFace(pattern, mask), c);
    const Error e = Compare(c.image, pattern, c.filled);
    const DirectionError g =
        WarpDirectionError(c.warp, c.filled, [&](int x, int y) { return cv::Point2d(x, y) - centre; });
    std::printf(
        "disc r = 70 px, stripe 18 px, method %d: grey error mean %.2f max %.0f; direction error mean "
        "%.2f max %.2f deg, sideways <= %.2f px\n",
        static_cast<int>(method), e.mean, e.max, g.mean_deg, g.max_deg, g.max_sideways_px);
    ASSERT_GT(e.count, 6000);
    EXPECT_LE(g.mean_deg, 1.0);
    EXPECT_LE(g.max_sideways_px, 1.5);
    EXPECT_LE(e.mean, 5.0);  // 0.15 px sideways
    EXPECT_LE(e.max, 35.0);  // 1 px sideways
    EXPECT_EQ(c.num_shortened + c.num_nearest, 0);
  }
}

// Sum of squared differences across the contour (each pixel pair straddling or next to it within a band
// of `band` px on either side, 4-neighbours), per pair.
double GradientEnergyAtContour(const cv::Mat& image, const cv::Mat& mask, int band) {
  cv::Mat inside_band, outside_band, not_mask, d_in, d_out;
  cv::distanceTransform(mask, d_in, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  cv::bitwise_not(mask, not_mask);
  cv::distanceTransform(not_mask, d_out, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  double energy = 0;
  int pairs = 0;
  for (int y = 0; y + 1 < image.rows; ++y) {
    for (int x = 0; x + 1 < image.cols; ++x) {
      const double r = std::max(d_in.at<float>(y, x), d_out.at<float>(y, x));
      if (r > band) continue;
      const cv::Vec3b& p = image.at<cv::Vec3b>(y, x);
      for (const cv::Point q : {cv::Point(x + 1, y), cv::Point(x, y + 1)}) {
        const cv::Vec3b& o = image.at<cv::Vec3b>(q);
        for (int ch = 0; ch < 3; ++ch) energy += (p[ch] - double(o[ch])) * (p[ch] - o[ch]);
        ++pairs;
      }
    }
  }
  return energy / pairs;
}

// No seam: across the contour the continued image is as smooth as the background's own texture, and far
// smoother than the original's face edge.
TEST(BackgroundContinuationTest, NoSeamAtTheContour) {
  const auto texture = [](double x, double y) {  // smooth, no symmetry about the contour
    return 128 + 50 * std::sin(x / 7.0 + 0.3 * y / 5.0) + 40 * std::cos(y / 9.0 - x / 23.0);
  };
  const cv::Mat pattern = PatternImage(texture);
  const cv::Mat mask = MaskWhere([](double x, double y) {  // an ellipse
    return std::pow((x - 120) / 80, 2) + std::pow((y - 100) / 60, 2) < 1;
  });
  const cv::Mat original = WithFace(pattern, mask);
  const ContinuedBackground c = ContinueBackground(original, mask, Options(15));
  WritePictures("seam", original, c);
  const double e_original = GradientEnergyAtContour(original, mask, 2);
  const double e_after = GradientEnergyAtContour(c.image, mask, 2);
  const double e_texture = GradientEnergyAtContour(pattern, mask, 2);
  RecordProperty("energy_original", std::to_string(e_original));
  RecordProperty("energy_after", std::to_string(e_after));
  RecordProperty("energy_texture", std::to_string(e_texture));
  std::printf(
      "gradient energy at the contour (grey^2 per neighbour pair): original %.1f, continued %.1f, "
      "texture alone %.1f\n",
      e_original, e_after, e_texture);
  EXPECT_LT(e_after, 0.05 * e_original);
  EXPECT_LT(e_after, 1.5 * e_texture);
}

// The paper's Figure 8 case: dark strands of hair that end at the face's contour, each along the contour's
// normal there. Reflected along the normal, each continues straight into the face: across a strand at 6 px
// depth the darkest point must lie within 1 px of the strand's line, and be dark.
TEST(BackgroundContinuationTest, StrandsContinueIntoTheFace) {
  const cv::Point2d centre(120, 100);
  const double a = 75, b = 60;  // the ellipse's semi-axes, px
  const cv::Mat mask = MaskWhere(
      [&](double x, double y) { return std::pow((x - centre.x) / a, 2) + std::pow((y - centre.y) / b, 2) < 1; });
  cv::Mat image(kHeight, kWidth, CV_8UC3, cv::Scalar(200, 205, 210));
  struct Strand {
    cv::Point2d foot, normal;  // on the contour; outward
  };
  std::vector<Strand> strands;
  for (int k = 0; k < 10; ++k) {
    const double t = 2 * kPi * (k + 0.3) / 10;
    const cv::Point2d n(std::cos(t) / a, std::sin(t) / b);
    strands.push_back({centre + cv::Point2d(a * std::cos(t), b * std::sin(t)), n / std::hypot(n.x, n.y)});
  }
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      for (const Strand& s : strands) {
        const cv::Point2d r = cv::Point2d(x, y) - s.foot;
        const double along = r.dot(s.normal), across = std::abs(r.x * s.normal.y - r.y * s.normal.x);
        if (along > -1 && along < 35 && across < 1.2) image.at<cv::Vec3b>(y, x) = cv::Vec3b(40, 40, 40);
      }
    }
  }
  image.setTo(cv::Scalar(120, 150, 200), mask);  // skin
  BackgroundContinuationOptions o;
  o.stripe_width_px = 16;
  const ContinuedBackground c = ContinueBackground(image, mask, o);
  WritePictures("strands", image, c);
  cv::Mat grey;
  cv::cvtColor(c.image, grey, cv::COLOR_BGR2GRAY);
  grey.convertTo(grey, CV_32F);
  for (const Strand& s : strands) {
    const cv::Point2d tangent(-s.normal.y, s.normal.x);
    double darkest = 1e9, darkest_at = 0;
    for (double offset = -4; offset <= 4; offset += 0.25) {
      const cv::Point2d q = s.foot - 6 * s.normal + offset * tangent;
      cv::Mat sample;
      cv::getRectSubPix(grey, cv::Size(1, 1), cv::Point2f(q), sample);
      if (sample.at<float>(0, 0) < darkest) darkest = sample.at<float>(0, 0), darkest_at = offset;
    }
    EXPECT_LE(std::abs(darkest_at), 1.0) << "strand at " << s.foot;
    EXPECT_LT(darkest, 100) << "strand at " << s.foot;
  }
}

// The paper's iterative propagation against the exact transform, on a shape with convex and concave parts.
TEST(BackgroundContinuationTest, IterativePropagationAgreesWithExactDistance) {
  const cv::Mat mask = MaskWhere([](double x, double y) {
    const bool body = std::pow((x - 120) / 90, 2) + std::pow((y - 105) / 75, 2) < 1;
    const bool notch = std::hypot(x - 120, y - 20) < 35;  // a concave bite at the top
    const bool ear = std::hypot(x - 215, y - 110) < 18;   // a bump on the right
    const bool slit = std::abs(x - 60.5) < 1 && y > 110;  // a thin background sliver from below
    return (body || ear) && !notch && !slit;
  });
  const cv::Mat image = WithFace(PatternImage(Stripes(0.4)), mask);
  const ContinuedBackground exact = ContinueBackground(image, mask, Options(25, DistanceMethod::kExact));
  const ContinuedBackground iterative = ContinueBackground(image, mask, Options(25, DistanceMethod::kIterative));
  cv::Mat diff;
  cv::absdiff(exact.distance_px, iterative.distance_px, diff);
  double max_diff = 0;
  cv::minMaxLoc(diff, nullptr, &max_diff);
  const double mean_diff = cv::sum(diff)[0] / cv::countNonZero(mask);
  std::printf("iterative - exact distance: mean %.4f px, max %.3f px over %d face pixels\n", mean_diff, max_diff,
              cv::countNonZero(mask));
  EXPECT_LE(max_diff, 1.0);
  EXPECT_LE(mean_diff, 0.02);
  // Never nearer than the true distance (the propagated point is a real background pixel).
  cv::Mat nearer;
  cv::compare(iterative.distance_px, exact.distance_px - 1e-4, nearer, cv::CMP_LT);
  EXPECT_EQ(cv::countNonZero(nearer), 0);
}

// The exact distance at a few pixels worked out by hand: a 3 x 3 background hole in a face.
TEST(BackgroundContinuationTest, ExactDistanceKnownValues) {
  cv::Mat mask(40, 40, CV_8U, cv::Scalar(255));
  mask(cv::Rect(10, 10, 3, 3)).setTo(0);
  const cv::Mat image = WithFace(PatternImage(Stripes(0), 40, 40), mask);
  const ContinuedBackground c = ContinueBackground(image, mask, Options(5));
  EXPECT_FLOAT_EQ(c.distance_px.at<float>(11, 13), 0.5f);                    // next to the hole
  EXPECT_FLOAT_EQ(c.distance_px.at<float>(11, 20), 7.5f);                    // 8 px right of (12, 11)
  EXPECT_FLOAT_EQ(c.distance_px.at<float>(16, 16), std::sqrt(32.f) - 0.5f);  // diagonal to (12, 12)
  EXPECT_FLOAT_EQ(c.distance_px.at<float>(0, 0), std::sqrt(200.f) - 0.5f);   // to (10, 10)
  EXPECT_FLOAT_EQ(c.distance_px.at<float>(11, 11), 0.f);                     // background
}

// Only the face pixels within the stripe change; deeper pixels and the background keep their values.
TEST(BackgroundContinuationTest, OnlyTheStripeChanges) {
  const cv::Mat mask =
      MaskWhere([](double x, double y) { return std::pow((x - 120) / 80, 2) + std::pow((y - 100) / 70, 2) < 1; });
  const cv::Mat image = WithFace(PatternImage(Stripes(1.0)), mask);
  for (const double blend : {0.0, 3.0}) {
    BackgroundContinuationOptions o = Options(12);
    o.inner_blend_px = blend;
    const ContinuedBackground c = ContinueBackground(image, mask, o);
    cv::Mat changed, pixel_changed[3];
    cv::compare(c.image, image, changed, cv::CMP_NE);
    cv::split(changed, pixel_changed);
    cv::Mat any = pixel_changed[0] | pixel_changed[1] | pixel_changed[2];
    // Changed pixels are filled pixels; filled pixels are face pixels with d < 12 (<= 12 without a blend).
    EXPECT_EQ(cv::countNonZero(any & ~c.filled), 0);
    EXPECT_EQ(cv::countNonZero(c.filled & ~mask), 0);
    cv::Mat deep = Within(c.distance_px, blend > 0 ? 12.0 : 12.0 + 1e-4, 1e9);
    EXPECT_EQ(cv::countNonZero(deep & c.filled), 0);
    cv::Mat shallow = Within(c.distance_px, 0.1, 12 - blend - 1e-4);
    EXPECT_EQ(cv::countNonZero(shallow & ~c.filled), 0);
    EXPECT_EQ(cv::countNonZero(shallow & ~any), 0);  // the face colour is nowhere in the pattern
    EXPECT_EQ(c.num_filled, cv::countNonZero(c.filled));
  }
}

// Mirror points that land in the face: a background hole smaller than the stripe (a concave contour all
// round) and a one-pixel background sliver. The face colour must never be read: every replaced pixel takes
// the background's colour.
TEST(BackgroundContinuationTest, MirrorPointsInTheFaceFallBackToBackground) {
  const cv::Vec3b background(200, 30, 120);
  const cv::Mat mask = MaskWhere([](double x, double y) {
    const bool hole = std::hypot(x - 60, y - 100) < 5;
    const bool sliver = x == 170 && y > 40 && y < 160;
    return !hole && !sliver;
  });
  cv::Mat image(kHeight, kWidth, CV_8UC3, background);
  image.setTo(kFaceColour, mask);
  const ContinuedBackground c = ContinueBackground(image, mask, Options(15));
  WritePictures("fallback", image, c);
  ASSERT_GT(c.num_filled, 1000);
  EXPECT_GT(c.num_shortened, 0);
  cv::Mat is_background;
  cv::inRange(c.image, background, background, is_background);
  EXPECT_EQ(cv::countNonZero(c.filled & ~is_background), 0);
  // A sliver next to the image border: the reflection would leave the image; it is clamped.
  const cv::Mat border_mask = MaskWhere([](double, double y) { return y >= 2; });
  cv::Mat border_image(kHeight, kWidth, CV_8UC3, background);
  border_image.setTo(kFaceColour, border_mask);
  const ContinuedBackground b = ContinueBackground(border_image, border_mask, Options(15));
  cv::inRange(b.image, background, background, is_background);
  EXPECT_EQ(cv::countNonZero(b.filled), 15 * kWidth);
  EXPECT_EQ(cv::countNonZero(b.filled & ~is_background), 0);
}

TEST(BackgroundContinuationTest, FloatImageMatchesEightBit) {
  const cv::Mat mask = MaskWhere([](double x, double y) { return std::hypot(x - 120, y - 100) < 60; });
  const cv::Mat image = WithFace(PatternImage(Spokes(120, 100)), mask);
  cv::Mat image_f;
  image.convertTo(image_f, CV_32FC3, 1 / 255.0);
  const ContinuedBackground c8 = ContinueBackground(image, mask, Options(14));
  const ContinuedBackground cf = ContinueBackground(image_f, mask, Options(14));
  ASSERT_EQ(cf.image.type(), CV_32FC3);
  cv::Mat back;
  cf.image.convertTo(back, CV_8UC3, 255);
  EXPECT_LE(Compare(back, c8.image, c8.filled).max, 1.0);
  EXPECT_EQ(cv::countNonZero(cf.filled != c8.filled), 0);
}

TEST(BackgroundContinuationTest, EmptyAndFullMasks) {
  const cv::Mat image = PatternImage(Stripes(0.3));
  const ContinuedBackground empty = ContinueBackground(image, cv::Mat::zeros(image.size(), CV_8U), Options(10));
  EXPECT_EQ(cv::norm(empty.image, image, cv::NORM_INF), 0);
  EXPECT_EQ(cv::countNonZero(empty.filled), 0);
  EXPECT_FALSE(empty.no_background);
  const ContinuedBackground full = ContinueBackground(image, cv::Mat(image.size(), CV_8U, cv::Scalar(1)), Options(10));
  EXPECT_EQ(cv::norm(full.image, image, cv::NORM_INF), 0);
  EXPECT_EQ(cv::countNonZero(full.filled), 0);
  EXPECT_TRUE(full.no_background);
  // A zero-width stripe replaces nothing.
  const cv::Mat mask = MaskWhere([](double x, double) { return x > 100; });
  const ContinuedBackground none = ContinueBackground(image, mask, Options(0));
  EXPECT_EQ(cv::norm(none.image, image, cv::NORM_INF), 0);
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

TEST(BackgroundContinuationTest, BadInput) {
  const cv::Mat image = PatternImage(Stripes(0));
  const cv::Mat mask = MaskWhere([](double x, double) { return x > 100; });
  const BackgroundContinuationOptions o = Options(10);
  ExpectOneLineError([&] { ContinueBackground(image, mask(cv::Rect(0, 0, 100, 100)), o); }, "size 100 x 100");
  ExpectOneLineError([&] { ContinueBackground(cv::Mat(), mask, o); }, "image is empty");
  cv::Mat grey(image.size(), CV_8UC1, cv::Scalar(0));
  ExpectOneLineError([&] { ContinueBackground(grey, mask, o); }, "image type CV_8UC1");
  cv::Mat mask_f;
  mask.convertTo(mask_f, CV_32F);
  ExpectOneLineError([&] { ContinueBackground(image, mask_f, o); }, "face_mask type CV_32FC1");
  BackgroundContinuationOptions bad = o;
  bad.stripe_width_px = -1;
  ExpectOneLineError([&] { ContinueBackground(image, mask, bad); },
                     "BackgroundContinuationOptions.stripe_width_px = -1");
  bad = o;
  bad.gradient_smoothing_px = 50;
  ExpectOneLineError([&] { bad.Check(); }, "gradient_smoothing_px = 50");
  bad = o;
  bad.inner_blend_px = std::nan("");
  ExpectOneLineError([&] { bad.Check(); }, "inner_blend_px");
}

// 15 mm at 600 mm depth with a focal length of 1000 px: 25 px.
TEST(BackgroundContinuationTest, StripeWidthFromTheCamera) {
  EXPECT_DOUBLE_EQ(StripeWidthPx(15, 1000, 600), 25);
  EXPECT_DOUBLE_EQ(StripeWidthPx(15, 500, 600), 12.5);
  EXPECT_DOUBLE_EQ(StripeWidthPx(0, 500, 600), 0);
  ExpectOneLineError([] { StripeWidthPx(15, 1000, 0); }, "StripeWidthPx.depth_mm = 0");
  ExpectOneLineError([] { StripeWidthPx(15, -1, 600); }, "StripeWidthPx.focal_px = -1");
  ExpectOneLineError([] { StripeWidthPx(-15, 1000, 600); }, "StripeWidthPx.width_mm = -15");
}

}  // namespace
}  // namespace mm
