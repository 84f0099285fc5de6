#include "runtime/composite/composite.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>

#include "formats/error.h"
#include "formats/options.h"

namespace mm {

void CoverageOptions::Check() const {
  const OptionChecker check("CoverageOptions");
  check.Require(ramp_width_px > 0 && ramp_width_px <= 8, "ramp_width_px", ramp_width_px, "must be in (0, 8]");
}

namespace {

std::string SizeText(const cv::Mat& m) { return std::to_string(m.cols) + " x " + std::to_string(m.rows); }

template <typename T>
cv::Rect Bounds(const cv::Mat& m) {
  int x_min = m.cols, x_max = -1, y_min = m.rows, y_max = -1;
  for (int y = 0; y < m.rows; ++y) {
    const T* row = m.ptr<T>(y);
    int first = 0;
    while (first < m.cols && row[first] == T(0)) ++first;
    if (first == m.cols) continue;
    int last = m.cols - 1;
    while (row[last] == T(0)) --last;
    x_min = std::min(x_min, first), x_max = std::max(x_max, last);
    y_min = std::min(y_min, y), y_max = y;
  }
  if (x_max < 0) return {};
  return {x_min, y_min, x_max - x_min + 1, y_max - y_min + 1};
}

template <typename FacePixel, bool kFloatRgb>
void Blend(const cv::Mat& face, const cv::Mat& alpha, const cv::Rect& box, cv::Mat* image) {
  for (int y = box.y; y < box.y + box.height; ++y) {
    const float* a_row = alpha.ptr<float>(y);
    const FacePixel* f_row = face.ptr<FacePixel>(y);
    cv::Vec3b* out = image->ptr<cv::Vec3b>(y);
    for (int x = box.x; x < box.x + box.width; ++x) {
      const float a = std::min(a_row[x], 1.f);
      if (!(a > 0)) continue;  // also skips NaN
      for (int c = 0; c < 3; ++c) {
        // The renderer's float colour is r, g, b in 0..1; the 8-bit image is b, g, r.
        const float f = kFloatRgb ? 255.f * static_cast<float>(f_row[x][2 - c]) : static_cast<float>(f_row[x][c]);
        out[x][c] = cv::saturate_cast<uchar>(a * f + (1 - a) * out[x][c]);
      }
    }
  }
}

}  // namespace

cv::Rect NonZeroBounds(const cv::Mat& m) {
  if (m.type() == CV_8UC1) return Bounds<uchar>(m);
  if (m.type() == CV_32FC1) return Bounds<float>(m);
  throw OptionsError("NonZeroBounds: type " + cv::typeToString(m.type()) + ": expected CV_8UC1 or CV_32FC1");
}

cv::Mat CoverageFromMask(const cv::Mat& mask, const CoverageOptions& options) {
  options.Check();
  if (mask.empty()) throw OptionsError("CoverageFromMask: mask is empty");
  if (mask.type() != CV_8UC1) {
    throw OptionsError("CoverageFromMask: mask type " + cv::typeToString(mask.type()) + ": expected CV_8UC1");
  }
  cv::Mat alpha = cv::Mat::zeros(mask.size(), CV_32F);
  const cv::Rect box = NonZeroBounds(mask);
  if (box.empty()) return alpha;
  // A ring of one pixel outside the box holds the nearest outside pixels (the box's own zeros, or the ring);
  // where the box touches the image border there is none, and the border is not an edge.
  const cv::Rect region =
      cv::Rect(box.x - 1, box.y - 1, box.width + 2, box.height + 2) & cv::Rect(cv::Point(0, 0), mask.size());
  cv::Mat r_px;
  cv::distanceTransform(mask(region), r_px, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  cv::Mat a = alpha(region);
  r_px.convertTo(a, CV_32F, 1.0 / options.ramp_width_px);
  cv::min(a, 1.0, a);
  return alpha;
}

void CompositeOver(const cv::Mat& face_rgb, const cv::Mat& alpha, cv::Mat* image) {
  if (image == nullptr || image->empty() || image->type() != CV_8UC3) {
    throw OptionsError(
        "CompositeOver: image " +
        (image == nullptr || image->empty() ? std::string("is empty") : "type " + cv::typeToString(image->type())) +
        ": expected CV_8UC3");
  }
  if (face_rgb.type() != CV_32FC3 && face_rgb.type() != CV_8UC3) {
    throw OptionsError("CompositeOver: face_rgb type " + cv::typeToString(face_rgb.type()) +
                       ": expected CV_32FC3 or CV_8UC3");
  }
  if (alpha.type() != CV_32FC1) {
    throw OptionsError("CompositeOver: alpha type " + cv::typeToString(alpha.type()) + ": expected CV_32FC1");
  }
  if (face_rgb.size() != image->size() || alpha.size() != image->size()) {
    throw OptionsError("CompositeOver: face_rgb " + SizeText(face_rgb) + ", alpha " + SizeText(alpha) +
                       ": expected the image's " + SizeText(*image));
  }
  const cv::Rect box = NonZeroBounds(alpha);
  if (box.empty()) return;
  if (face_rgb.type() == CV_32FC3) {
    Blend<cv::Vec3f, true>(face_rgb, alpha, box, image);
  } else {
    Blend<cv::Vec3b, false>(face_rgb, alpha, box, image);
  }
}

}  // namespace mm
