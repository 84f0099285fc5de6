// A contact sheet of chosen frames of a movie, each with a small caption under it (e.g. "1.24 s  PP"),
// for the README and the documents.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace mm {

// Tiles `frames` (CV_8UC3 BGR, CV_8UC1 grey or CV_8UC4 BGRA; any sizes) left to right, `columns` per
// row, each scaled to tile_width_px (aspect kept; a row is as tall as its tallest tile) on a white
// sheet with 4 px gaps. `captions` is empty (none) or one per frame, written in black under its tile,
// shrunk to fit the tile's width. Returns CV_8UC3 BGR, ready for cv::imwrite. OptionsError for no
// frames, an empty frame or another type, columns < 1, tile_width_px outside 16..4096, or a caption count
// that is neither 0 nor the frame count.
cv::Mat MakeFrameStrip(const std::vector<cv::Mat>& frames, int columns, int tile_width_px,
                       const std::vector<std::string>& captions);

}  // namespace mm
