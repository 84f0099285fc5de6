// The input image of a fit as an image pyramid (seed paper section 3.1: "coarse-to-fine"), in float r, g,
// b (0..1), with colour gradients for the image term's derivatives, and the camera at each level.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "formats/fit_file.h"

namespace mm {

struct FitImageLevel {
  int width = 0, height = 0;
  double scale = 1;  // level width / full width
  cv::Mat rgb;       // CV_32FC3, r, g, b
  cv::Mat grad_x;    // CV_32FC3, d rgb / dx (per level pixel)
  cv::Mat grad_y;    // CV_32FC3
};

class FitImagePyramid {
 public:
  // `image`: 8-bit BGR, BGRA or grey (cv::imread's output), or CV_32FC3 r, g, b. Levels are halved until
  // the smaller side would drop below `min_side_px` or `max_levels` levels exist. Throws OptionsError for
  // an empty image or an unsupported type.
  FitImagePyramid(const cv::Mat& image, int max_levels, int min_side_px);

  int num_levels() const { return static_cast<int>(levels_.size()); }
  // The level actually used for a requested one (clamped to the coarsest).
  const FitImageLevel& level(int index) const;
  int ClampLevel(int index) const;
  int width() const { return levels_[0].width; }
  int height() const { return levels_[0].height; }
  // True when every pixel has r = g = b (old photographs, some paintings).
  bool grey() const { return grey_; }

  // Bilinear colour and gradient at (x, y) of a level (pixel centres at integers, border pixels replicated
  // to the image's edge); false outside the image.
  bool Sample(int level_index, double x, double y, Eigen::Vector3d* rgb, Eigen::Matrix<double, 3, 2>* grad) const;

 private:
  std::vector<FitImageLevel> levels_;
  bool grey_ = false;
};

// The rendering parameters of the full image at a pyramid level: the same scene, the focal length scaled
// and the principal point moved so that pixel centres map as x_level = (x + 0.5) * scale - 0.5.
RenderParameters LevelParameters(const RenderParameters& full, int full_width, int full_height,
                                 const FitImageLevel& level);

}  // namespace mm
