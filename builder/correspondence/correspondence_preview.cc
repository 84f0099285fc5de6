#include "builder/correspondence/correspondence_preview.h"

#include <cmath>
#include <opencv2/imgproc.hpp>

namespace mm {

namespace {
cv::Vec3b ToSrgb8(float r, float g, float b) {
  auto enc = [](float c) {
    c = std::clamp(c, 0.f, 1.f);
    const float s = c <= 0.0031308f ? 12.92f * c : 1.055f * std::pow(c, 1 / 2.4f) - 0.055f;
    return static_cast<uchar>(std::lround(255 * s));
  };
  return cv::Vec3b(enc(b), enc(g), enc(r));  // BGR
}
}  // namespace

cv::Mat RenderCorrespondencePreview(const CylindricalScan& scan, const ReferenceMesh& mesh, const ScanMatch& match,
                                    const std::vector<float>& error_mm, const CorrespondencePreviewOptions& options) {
  const int col0 = scan.width / 4, cols = scan.width / 2, rows = scan.height, s = std::max(1, options.scale);
  // Panel 1: the scan's colour, missing data dark violet.
  cv::Mat colour(rows, cols, CV_8UC3);
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      const size_t k = scan.index(i, col0 + j);
      colour.at<cv::Vec3b>(i, j) =
          scan.valid[k] ? ToSrgb8(scan.red[k], scan.green[k], scan.blue[k]) : cv::Vec3b(60, 20, 40);
    }
  }
  cv::Mat left;
  cv::resize(colour, left, cv::Size(cols * s, rows * s), 0, 0, cv::INTER_NEAREST);
  auto to_panel = [&](int k) {
    return cv::Point2f((match.scan_pixel(1, k) - static_cast<float>(col0) + 0.5f) * static_cast<float>(s),
                       (match.scan_pixel(0, k) + 0.5f) * static_cast<float>(s));
  };
  // Mesh lines: between grid neighbours on every line_every_px-th reference row (horizontal lines) or column.
  const int every = std::max(1, options.line_every_px);
  for (int k = 0; k < mesh.num_vertices(); ++k) {
    const int rk = static_cast<int>(mesh.pixel(0, k)), ck = static_cast<int>(mesh.pixel(1, k));
    for (int n : mesh.neighbours[static_cast<size_t>(k)]) {
      if (n < k) continue;
      const int rn = static_cast<int>(mesh.pixel(0, n)), cn = static_cast<int>(mesh.pixel(1, n));
      const bool horizontal = rk == rn && rk % every == 0;
      const bool vertical = ck == cn && ck % every == 0;
      if (!horizontal && !vertical) continue;
      const cv::Point2f a = to_panel(k), b = to_panel(n);
      if (std::abs(a.x - b.x) > 10.f * static_cast<float>(s)) continue;  // across the phi seam
      cv::line(left, a, b, cv::Scalar(255, 255, 120), 1, cv::LINE_AA);
    }
  }
  if (error_mm.empty()) return left;
  // Panel 2: the error heat map.
  cv::Mat values(rows * s, cols * s, CV_8UC1, cv::Scalar(0));
  cv::Mat has(rows * s, cols * s, CV_8UC1, cv::Scalar(0));
  for (int k = 0; k < mesh.num_vertices(); ++k) {
    const float e = error_mm[static_cast<size_t>(k)];
    if (!std::isfinite(e)) continue;
    const cv::Point2f p = to_panel(k);
    const uchar v = static_cast<uchar>(std::lround(255 * std::clamp(e / options.max_error_mm, 0.f, 1.f)));
    cv::circle(values, p, s + 1, cv::Scalar(v), cv::FILLED);
    cv::circle(has, p, s + 1, cv::Scalar(255), cv::FILLED);
  }
  cv::Mat heat;
  cv::applyColorMap(values, heat, cv::COLORMAP_JET);
  heat.setTo(cv::Scalar(30, 30, 30), has == 0);
  // Colour bar with labels.
  const int bar_w = 90;
  cv::Mat bar(rows * s, bar_w, CV_8UC3, cv::Scalar(30, 30, 30));
  const int top = 20, bottom = rows * s - 20;
  for (int y = top; y < bottom; ++y) {
    const uchar v = static_cast<uchar>(255 * (bottom - 1 - y) / std::max(1, bottom - top - 1));
    cv::Mat one(1, 1, CV_8UC1, cv::Scalar(v)), c;
    cv::applyColorMap(one, c, cv::COLORMAP_JET);
    cv::line(bar, cv::Point(5, y), cv::Point(20, y), cv::Scalar(c.at<cv::Vec3b>(0, 0)));
  }
  for (int t = 0; t <= 3; ++t) {
    const float mm = options.max_error_mm * static_cast<float>(t) / 3.f;
    const int y = bottom - 1 - (bottom - top - 1) * t / 3;
    char text[32];
    std::snprintf(text, sizeof(text), "%.1f mm", mm);
    cv::putText(bar, text, cv::Point(24, y + 4), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(230, 230, 230), 1,
                cv::LINE_AA);
  }
  cv::Mat out;
  cv::hconcat(std::vector<cv::Mat>{left, heat, bar}, out);
  return out;
}

}  // namespace mm
