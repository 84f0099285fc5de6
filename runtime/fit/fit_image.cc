#include "runtime/fit/fit_image.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "formats/error.h"

namespace mm {

namespace {

cv::Mat ToFloatRgb(const cv::Mat& image) {
  if (image.empty()) throw OptionsError("image: is empty");
  cv::Mat rgb;
  switch (image.type()) {
    case CV_8UC1:
      cv::cvtColor(image, rgb, cv::COLOR_GRAY2RGB);
      break;
    case CV_8UC3:
      cv::cvtColor(image, rgb, cv::COLOR_BGR2RGB);
      break;
    case CV_8UC4:
      cv::cvtColor(image, rgb, cv::COLOR_BGRA2RGB);
      break;
    case CV_32FC3:
      return image.clone();
    default:
      throw OptionsError("image: has OpenCV type " + std::to_string(image.type()) +
                         "; must be 8-bit grey, BGR, BGRA or float r, g, b");
  }
  cv::Mat out;
  rgb.convertTo(out, CV_32FC3, 1.0 / 255.0);
  return out;
}

bool IsGrey(const cv::Mat& rgb) {
  for (int y = 0; y < rgb.rows; ++y) {
    const cv::Vec3f* row = rgb.ptr<cv::Vec3f>(y);
    for (int x = 0; x < rgb.cols; ++x) {
      if (row[x][0] != row[x][1] || row[x][1] != row[x][2]) return false;
    }
  }
  return true;
}

FitImageLevel MakeLevel(const cv::Mat& rgb, int full_width) {
  FitImageLevel level;
  level.width = rgb.cols;
  level.height = rgb.rows;
  level.scale = static_cast<double>(rgb.cols) / full_width;
  level.rgb = rgb;
  // Sobel with the 1/8 normalisation: a per-pixel derivative, slightly smoothed across.
  cv::Sobel(rgb, level.grad_x, CV_32F, 1, 0, 3, 1.0 / 8.0, 0, cv::BORDER_REPLICATE);
  cv::Sobel(rgb, level.grad_y, CV_32F, 0, 1, 3, 1.0 / 8.0, 0, cv::BORDER_REPLICATE);
  return level;
}

}  // namespace

FitImagePyramid::FitImagePyramid(const cv::Mat& image, int max_levels, int min_side_px) {
  cv::Mat rgb = ToFloatRgb(image);
  grey_ = IsGrey(rgb);
  const int full_width = rgb.cols;
  levels_.push_back(MakeLevel(rgb, full_width));
  while (static_cast<int>(levels_.size()) < std::max(1, max_levels)) {
    const cv::Mat& prev = levels_.back().rgb;
    const int w = (prev.cols + 1) / 2, h = (prev.rows + 1) / 2;
    if (std::min(w, h) < min_side_px) break;
    cv::Mat smaller;
    cv::resize(prev, smaller, cv::Size(w, h), 0, 0, cv::INTER_AREA);
    levels_.push_back(MakeLevel(smaller, full_width));
  }
}

int FitImagePyramid::ClampLevel(int index) const { return std::clamp(index, 0, num_levels() - 1); }

const FitImageLevel& FitImagePyramid::level(int index) const { return levels_[ClampLevel(index)]; }

bool FitImagePyramid::Sample(int level_index, double x, double y, Eigen::Vector3d* rgb,
                             Eigen::Matrix<double, 3, 2>* grad) const {
  const FitImageLevel& l = level(level_index);
  // Inside the image's pixels (their centres +-0.5), read with the border pixels replicated.
  if (!(x >= -0.5 && y >= -0.5 && x <= l.width - 0.5 && y <= l.height - 0.5)) return false;
  x = std::clamp(x, 0.0, l.width - 1.0);
  y = std::clamp(y, 0.0, l.height - 1.0);
  const int x0 = std::min(static_cast<int>(x), l.width - 2 < 0 ? 0 : l.width - 2);
  const int y0 = std::min(static_cast<int>(y), l.height - 2 < 0 ? 0 : l.height - 2);
  const int x1 = std::min(x0 + 1, l.width - 1), y1 = std::min(y0 + 1, l.height - 1);
  const double fx = x - x0, fy = y - y0;
  const double w00 = (1 - fx) * (1 - fy), w10 = fx * (1 - fy), w01 = (1 - fx) * fy, w11 = fx * fy;
  auto bilinear = [&](const cv::Mat& m) {
    const cv::Vec3f& a = m.at<cv::Vec3f>(y0, x0);
    const cv::Vec3f& b = m.at<cv::Vec3f>(y0, x1);
    const cv::Vec3f& c = m.at<cv::Vec3f>(y1, x0);
    const cv::Vec3f& d = m.at<cv::Vec3f>(y1, x1);
    Eigen::Vector3d out;
    for (int i = 0; i < 3; ++i) out[i] = w00 * a[i] + w10 * b[i] + w01 * c[i] + w11 * d[i];
    return out;
  };
  *rgb = bilinear(l.rgb);
  if (grad != nullptr) {
    grad->col(0) = bilinear(l.grad_x);
    grad->col(1) = bilinear(l.grad_y);
  }
  return true;
}

RenderParameters LevelParameters(const RenderParameters& full, int full_width, int full_height,
                                 const FitImageLevel& level) {
  RenderParameters p = full;
  const double s = level.scale;
  p.focal_length_px = full.focal_length_px * s;
  p.principal_point_px.x() = full.principal_point_px.x() * s + 0.5 * (full_width * s - level.width);
  p.principal_point_px.y() = full.principal_point_px.y() * s + 0.5 * (full_height * s - level.height);
  return p;
}

}  // namespace mm
