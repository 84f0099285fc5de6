// Background continuation in still images (seed paper section 3.3, eq. 9). Before the animated face is
// rendered over a photograph, a stripe just inside the face's contour is replaced by the background
// reflected across the contour, so that background structures adjacent to the face (a strand of hair)
// continue into it and a mouth that moves reveals background instead of the old face. The warp of eq. 9:
// d(x, y) is the distance from the contour, g-hat the normalised gradient of d (the contour's normal at the
// nearest contour point, smoothed), and each face pixel within the stripe takes the colour at its mirror
// point (x, y) - 2 d g-hat (bilinear), which lies in the background stripe just outside the contour.
// docs/COMPOSITING.md describes the method, its fallback rules and its figures.
#pragma once

#include <opencv2/core.hpp>

namespace mm {

// How d(x, y) is computed.
enum class DistanceMethod {
  kExact,      // exact Euclidean distance transform (Felzenszwalb and Huttenlocher's lower envelopes)
  kIterative,  // the paper's iterative propagation: nearest contour points passed on between 8-neighbours
               // in raster sweeps until nothing changes (Danielsson's vector propagation; within 1 px of
               // the exact distance, docs/COMPOSITING.md)
};

struct BackgroundContinuationOptions {
  // Width of the replaced stripe inside the contour, px (>= 0; 0 replaces nothing). The paper's stripe is
  // 15 mm in the 3D scene: the caller converts it with StripeWidthPx.
  double stripe_width_px = 0;
  DistanceMethod method = DistanceMethod::kExact;
  // g-hat, the direction of the reflection, is the contour's normal at each pixel's nearest background pixel
  // (the gradient of the distance from a smooth contour): the gradient of the mask blurred by a Gaussian of
  // this standard deviation, px (0..20; 0 = the pixel staircase's own, noisy, direction). Blurring by 1 px
  // or more turns the staircase of an oblique contour into a smooth ramp.
  double normal_smoothing_px = 4;
  // Standard deviation of the Gaussian that then smooths the direction field before it is normalised, px
  // (0..20; 0 = no smoothing): where the nearest contour point jumps (the face's corners, its thin parts)
  // the warp turns smoothly instead.
  double gradient_smoothing_px = 2;
  // The last inner_blend_px of the stripe blend linearly from the reflected colour (outside) to the
  // original one (at d = stripe_width_px), so the stripe's inner end shows no seam, px (>= 0; 0 = a hard
  // end).
  double inner_blend_px = 2;
  void Check() const;
};

struct ContinuedBackground {
  cv::Mat image;               // the input's type; the face pixels within the stripe replaced
  cv::Mat distance_px;         // CV_32F: d(x, y), the distance of each face pixel's centre from the contour
                               // (which runs half way between face and background pixel centres; 0.5 at a face
                               // pixel next to the background), 0 outside the face
  cv::Mat warp;                // CV_32FC2: (dx, dy) of eq. 9 at each replaced pixel, the offset to the point that
                               // was sampled (shorter at fallback pixels), 0 elsewhere
  cv::Mat filled;              // CV_8U: 255 at replaced pixels (within the stripe), 0 elsewhere
  bool no_background = false;  // the mask covers the whole image: nothing to reflect, image unchanged
  int num_filled = 0;          // pixels replaced
  int num_shortened = 0;       // of those, mirror points in the face: the reflection was shortened
  int num_nearest = 0;         // of those, no shortened reflection in the background: nearest background
                               // pixel
};

// image: CV_8UC3 or CV_32FC3 (any channel order); face_mask: CV_8UC1 of the same size, non-zero = face (the
// fit's segmentation). An empty mask returns the image unchanged; a mask without background returns it
// unchanged with no_background set. Pixels deeper than the stripe and all background pixels keep their
// values; the image border is not a contour (a face cut by the border is not reflected there). Throws
// OptionsError (one line) for invalid options, an empty image, wrong types or mismatched sizes.
ContinuedBackground ContinueBackground(const cv::Mat& image, const cv::Mat& face_mask,
                                       const BackgroundContinuationOptions& options);

// The image width (px) of a length width_mm seen at depth depth_mm (distance along the optical axis) by a
// pinhole camera of focal length focal_px: width_mm * focal_px / depth_mm. For the paper's 15 mm stripe,
// depth_mm is the face's depth (e.g. the fit's translation, -t_z). Throws OptionsError unless width_mm >= 0
// and focal_px, depth_mm > 0 (all finite).
double StripeWidthPx(double width_mm, double focal_px, double depth_mm);

}  // namespace mm
