// Anti-aliased compositing of a rendered face over a background (the continued background of section 3.3
// for stills, the video frame for video; section 4 step 5). Runs once per video frame: the work is
// restricted to the bounding box of the face.
#pragma once

#include <opencv2/core.hpp>

namespace mm {

struct CoverageOptions {
  // Width of the alpha ramp inside the mask's edge, px (> 0, <= 8). A mask pixel whose centre is r px from
  // the nearest pixel centre outside the mask gets alpha = min(1, r / ramp_width_px): with the default
  // 1.5, 0.67 at the edge pixels (r = 1), 0.94 at the pixel inside an inner corner (r = sqrt 2), 1 further
  // in.
  double ramp_width_px = 1.5;
  void Check() const;
};

// A soft alpha 0..1 (CV_32FC1) from a binary render mask (CV_8UC1, non-zero = face): 0 outside the mask, a
// ramp about 1 px wide just inside its edge, 1 further in. The ramp lies inside the mask because the
// renderer has no face colour outside it (compositing there would blend in its black background); the
// image border is not an edge. Throws OptionsError for invalid options or a mask that is empty or not
// CV_8UC1.
cv::Mat CoverageFromMask(const cv::Mat& mask, const CoverageOptions& options = CoverageOptions());

// image = alpha * face + (1 - alpha) * image, in place, within the bounding box of alpha > 0 (alpha is
// clamped to 0..1). face_rgb: CV_32FC3 r, g, b in 0..1 (the renderer's RenderedImage colour) or CV_8UC3 in
// the image's channel order; alpha: CV_32FC1; image: CV_8UC3 b, g, r (cv::imread), all the same size.
// Throws OptionsError for wrong types or sizes.
void CompositeOver(const cv::Mat& face_rgb, const cv::Mat& alpha, cv::Mat* image);

// The bounding box of the non-zero pixels of a single-channel CV_8U or CV_32F image (empty when none).
cv::Rect NonZeroBounds(const cv::Mat& m);

}  // namespace mm
