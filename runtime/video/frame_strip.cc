#include "runtime/video/frame_strip.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "formats/error.h"
#include "formats/options.h"

namespace mm {

namespace {

constexpr int kGapPx = 4;
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

cv::Mat ToBgr(const cv::Mat& frame, std::size_t index) {
  cv::Mat bgr;
  if (frame.type() == CV_8UC3) {
    bgr = frame;
  } else if (frame.type() == CV_8UC1) {
    cv::cvtColor(frame, bgr, cv::COLOR_GRAY2BGR);
  } else if (frame.type() == CV_8UC4) {
    cv::cvtColor(frame, bgr, cv::COLOR_BGRA2BGR);
  } else {
    throw OptionsError("MakeFrameStrip: frame " + std::to_string(index) + " is " + cv::typeToString(frame.type()) +
                       ": must be CV_8UC3, CV_8UC1 or CV_8UC4");
  }
  return bgr;
}

}  // namespace

cv::Mat MakeFrameStrip(const std::vector<cv::Mat>& frames, int columns, int tile_width_px,
                       const std::vector<std::string>& captions) {
  const OptionChecker check("MakeFrameStrip");
  check.Require(!frames.empty(), "frames", "{}", "must hold at least one frame");
  check.Require(columns >= 1, "columns", columns, "must be >= 1");
  check.Require(tile_width_px >= 16 && tile_width_px <= 4096, "tile_width_px", tile_width_px, "must be in 16..4096");
  check.Require(captions.empty() || captions.size() == frames.size(), "captions", captions.size(),
                "must be 0 or one per frame (" + std::to_string(frames.size()) + ")");
  std::vector<cv::Mat> tiles;
  tiles.reserve(frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (frames[i].empty()) throw OptionsError("MakeFrameStrip: frame " + std::to_string(i) + " is empty");
    const cv::Mat bgr = ToBgr(frames[i], i);
    const int height =
        std::max(1, static_cast<int>(std::lround(static_cast<double>(bgr.rows) * tile_width_px / bgr.cols)));
    cv::Mat tile;
    cv::resize(bgr, tile, cv::Size(tile_width_px, height), 0, 0,
               tile_width_px < bgr.cols ? cv::INTER_AREA : cv::INTER_LINEAR);
    tiles.push_back(tile);
  }
  // Captions: one font size for the whole sheet, about 1/25 of a tile's width high, at least legible.
  const double font_scale = std::clamp(tile_width_px / 500.0, 0.35, 1.2);
  const int thickness = font_scale >= 0.8 ? 2 : 1;
  int baseline = 0;
  const int text_height_px = cv::getTextSize("Ag", kFont, font_scale, thickness, &baseline).height;
  const int caption_px = captions.empty() ? 0 : text_height_px + baseline + 2 * kGapPx;

  const int count = static_cast<int>(tiles.size());
  const int cols = std::min(columns, count);
  const int rows = (count + cols - 1) / cols;
  std::vector<int> row_height(rows, 0);
  for (int i = 0; i < count; ++i) row_height[i / cols] = std::max(row_height[i / cols], tiles[i].rows + caption_px);
  int sheet_height = kGapPx;
  for (int h : row_height) sheet_height += h + kGapPx;
  cv::Mat sheet(sheet_height, kGapPx + cols * (tile_width_px + kGapPx), CV_8UC3, cv::Scalar(255, 255, 255));
  int y = kGapPx;
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols && r * cols + c < count; ++c) {
      const int i = r * cols + c;
      const int x = kGapPx + c * (tile_width_px + kGapPx);
      tiles[i].copyTo(sheet(cv::Rect(x, y, tiles[i].cols, tiles[i].rows)));
      if (captions.empty() || captions[i].empty()) continue;
      double scale = font_scale;
      cv::Size size = cv::getTextSize(captions[i], kFont, scale, thickness, &baseline);
      if (size.width > tile_width_px) {  // shrink a long caption to the tile's width
        scale *= static_cast<double>(tile_width_px - 2 * kGapPx) / size.width;
      }
      const int stroke_px = scale >= 0.8 ? thickness : 1;
      size = cv::getTextSize(captions[i], kFont, scale, stroke_px, &baseline);
      const cv::Point origin(x + (tile_width_px - size.width) / 2, y + tiles[i].rows + kGapPx + text_height_px);
      cv::putText(sheet, captions[i], origin, kFont, scale, cv::Scalar(0, 0, 0), stroke_px, cv::LINE_AA);
    }
    y += row_height[r] + kGapPx;
  }
  return sheet;
}

}  // namespace mm
