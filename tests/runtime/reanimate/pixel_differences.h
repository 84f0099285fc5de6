// Measures of how two 8-bit BGR images differ, for the reanimation tests.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <opencv2/core.hpp>
#include <vector>

namespace mm::testing {

// The per-pixel absolute differences (grey levels, the maximum over b, g, r) inside `mask`, sorted.
inline std::vector<int> Differences(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  std::vector<int> d;
  for (int y = 0; y < a.rows; ++y) {
    for (int x = 0; x < a.cols; ++x) {
      if (mask.at<std::uint8_t>(y, x) == 0) continue;
      const cv::Vec3b& p = a.at<cv::Vec3b>(y, x);
      const cv::Vec3b& q = b.at<cv::Vec3b>(y, x);
      int m = 0;
      for (int c = 0; c < 3; ++c) m = std::max(m, std::abs(int(p[c]) - int(q[c])));
      d.push_back(m);
    }
  }
  std::sort(d.begin(), d.end());
  return d;
}

// The q-quantile (0..1, nearest rank from below) of sorted values; 0 when empty.
inline double Percentile(const std::vector<int>& sorted, double q) {
  return sorted.empty() ? 0.0 : sorted[std::min(sorted.size() - 1, static_cast<std::size_t>(q * sorted.size()))];
}

}  // namespace mm::testing
