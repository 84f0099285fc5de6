// Pictures of a fit for people to look at (issue: overlays, feature points, residual, stages strip).
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "runtime/fit/fitter.h"
#include "runtime/model/morphable_model.h"

namespace mm {

// The fitted face rendered over the image (8-bit BGR result), anti-aliased. `albedo` (3 by #N) replaces
// the model's colour when given (the extracted texture).
cv::Mat DrawFaceOverImage(const MorphableModel& model, const Coefficients& coefficients, const RenderParameters& render,
                          const cv::Mat& image, const Eigen::Matrix3Xf* albedo = nullptr);

// The given feature points (green crosses) and the fitted face's points (red dots, joined to the given
// ones by a line) over the image.
cv::Mat DrawFeaturePoints(const MorphableModel& model, const FitResult& fit, int view, const cv::Mat& image);

// |rendered - image| over the face pixels as a heat map (0 .. 0.25 colour distance), the image in grey
// elsewhere.
cv::Mat DrawResidual(const MorphableModel& model, const Coefficients& coefficients, const RenderParameters& render,
                     const cv::Mat& image);

// The state after each stage over the image, side by side with the stage names (the paper's Figure 5).
cv::Mat DrawStageStrip(const MorphableModel& model, const FitResult& fit, int view, const cv::Mat& image,
                       int tile_height_px = 240);

// One row around the face (the feature points' box, enlarged by half): the input, the fitted face in the
// model's colour, with the extracted texture (when given) and the feature points, each `tile_height_px` high.
cv::Mat DrawFitSummary(const MorphableModel& model, const FitResult& fit, int view, const cv::Mat& image,
                       const Eigen::Matrix3Xf* texture, int tile_height_px = 300);

// 8-bit BGR copy of any image the fitter accepts.
cv::Mat ToBgr8(const cv::Mat& image);

}  // namespace mm
