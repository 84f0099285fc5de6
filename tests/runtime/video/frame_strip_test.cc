// The contact sheet's geometry, its tiles' content and its captions.
#include "runtime/video/frame_strip.h"

#include <gtest/gtest.h>

#include "formats/error.h"

namespace mm {
namespace {

constexpr int kGap = 4;  // frame_strip.cc's gap between tiles

// The number of dark pixels (any channel < 128) in `region`.
int DarkPixels(const cv::Mat& region) {
  int dark = 0;
  for (int y = 0; y < region.rows; ++y) {
    for (int x = 0; x < region.cols; ++x) {
      const cv::Vec3b& p = region.at<cv::Vec3b>(y, x);
      if (p[0] < 128 || p[1] < 128 || p[2] < 128) ++dark;
    }
  }
  return dark;
}

TEST(FrameStrip, TilesAreScaledPlacedAndCaptioned) {
  // Five 160 x 120 frames of distinct colours, three per row, tiles 80 px wide (60 high).
  std::vector<cv::Mat> frames;
  frames.reserve(5);
  for (int i = 0; i < 5; ++i) frames.emplace_back(120, 160, CV_8UC3, cv::Scalar(40 * i, 200, 255 - 40 * i));
  const std::vector<std::string> captions = {"0.00 s sil", "0.40 s PP", "", "1.20 s aa", "1.60 s O"};
  const cv::Mat sheet = MakeFrameStrip(frames, 3, 80, captions);
  ASSERT_EQ(sheet.type(), CV_8UC3);
  EXPECT_EQ(sheet.cols, kGap + 3 * (80 + kGap));
  const int row_height = (sheet.rows - kGap) / 2 - kGap;  // two rows of equal height
  EXPECT_EQ(sheet.rows, kGap + 2 * (row_height + kGap));
  const int caption_px = row_height - 60;
  EXPECT_GT(caption_px, 8);
  for (int i = 0; i < 5; ++i) {
    const int x = kGap + (i % 3) * (80 + kGap);
    const int y = kGap + (i / 3) * (row_height + kGap);
    const cv::Scalar centre = cv::mean(sheet(cv::Rect(x + 20, y + 15, 40, 30)));
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(centre[c], frames[i].at<cv::Vec3b>(0, 0)[c], 1) << "tile " << i;
    const int dark = DarkPixels(sheet(cv::Rect(x, y + 60, 80, caption_px)));
    if (captions[i].empty()) {
      EXPECT_EQ(dark, 0) << "tile " << i << " has no caption";
    } else {
      EXPECT_GT(dark, 20) << "tile " << i << "'s caption";
    }
  }
  // The unused sixth cell stays white.
  EXPECT_EQ(DarkPixels(sheet(cv::Rect(kGap + 2 * (80 + kGap), kGap + row_height + kGap, 80, row_height))), 0);
}

TEST(FrameStrip, GreyAndBgraFramesAndNoCaptions) {
  const std::vector<cv::Mat> frames = {cv::Mat(50, 100, CV_8UC1, cv::Scalar(30)),
                                       cv::Mat(100, 100, CV_8UC4, cv::Scalar(10, 20, 30, 255))};
  const cv::Mat sheet = MakeFrameStrip(frames, 4, 50, {});
  EXPECT_EQ(sheet.cols, kGap + 2 * (50 + kGap));  // no more columns than frames
  EXPECT_EQ(sheet.rows, kGap + 50 + kGap);        // the tallest tile, no caption band
  EXPECT_NEAR(cv::mean(sheet(cv::Rect(kGap + 10, kGap + 5, 30, 15)))[1], 30, 1);
  EXPECT_NEAR(cv::mean(sheet(cv::Rect(kGap + 54 + 10, kGap + 10, 30, 30)))[2], 30, 1);
}

TEST(FrameStrip, BadArgumentsAreOptionsErrors) {
  const std::vector<cv::Mat> one = {cv::Mat(10, 10, CV_8UC3, cv::Scalar::all(0))};
  EXPECT_THROW(MakeFrameStrip({}, 3, 80, {}), OptionsError);
  EXPECT_THROW(MakeFrameStrip(one, 0, 80, {}), OptionsError);
  EXPECT_THROW(MakeFrameStrip(one, 3, 8, {}), OptionsError);
  EXPECT_THROW(MakeFrameStrip(one, 3, 80, {"a", "b"}), OptionsError);
  EXPECT_THROW(MakeFrameStrip({cv::Mat()}, 3, 80, {}), OptionsError);
  EXPECT_THROW(MakeFrameStrip({cv::Mat(10, 10, CV_32FC3)}, 3, 80, {}), OptionsError);
}

}  // namespace
}  // namespace mm
