// Error measures of a fit against a TruthScene (issue 14, "Accuracy with known truth"): 3D shape after rigid
// alignment (face region, neutral face, mouth region), pose, light direction and feature-point reprojection.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "formats/fit_file.h"
#include "tests/runtime/fit/truth/truth_model.h"
#include "tests/runtime/fit/truth/truth_scene.h"

namespace mm::fit_truth {

// What a fitter found, in the model's vertex order.
struct FitEstimate {
  Eigen::Matrix3Xf vertices;          // 3 by #N, model frame (mm): the fitted face with its expression
  Eigen::Matrix3Xf neutral_vertices;  // 3 by #N: the same coefficients with gamma = 0 (section 3.2)
  RenderParameters render;            // the fitted imaging parameters
};

struct TruthMetrics {
  // Per-vertex distance (mm) after the rigid motion (no scale) that best aligns the fitted face-region
  // vertices to the true ones (absolute orientation, builder/core/procrustes.h): mean and 95th percentile.
  double shape_mean_mm = 0, shape_p95_mm = 0;
  // The fitted neutral face against the true neutral face, aligned over the face region by its own motion.
  double neutral_mean_mm = 0, neutral_p95_mm = 0;
  // The mouth region, with the face region's alignment (a mouth-only alignment would hide mouth errors).
  double mouth_mean_mm = 0, mouth_p95_mm = 0;
  // Angle (degrees) of the relative rotation R_fit R_true^T: both map the model frame to the camera frame.
  double pose_deg = 0;
  // Angle (degrees) between the fitted and the true direction towards the light, in the camera frame
  // (RenderParameters::light_direction's frame); and in the model (head) frame, R^T l with each pose's own R.
  double light_camera_deg = 0, light_head_deg = 0;
  // Feature points (pixels): for every TruthScene landmark, the distance between its true image point and
  // the fitted face's point: the landmark vertex projected with the fitted parameters, or for points on the
  // contour the fitted face's nearest visible occluding-contour vertex within the scene's contour radius of
  // the landmark vertex (eq. 7's temporary correspondence, chosen as the true point was).
  std::vector<double> landmark_error_px;  // in the order of TruthScene::landmarks
  double landmark_mean_px = 0, landmark_max_px = 0;

  std::string Summary() const;  // one line with every figure
};

TruthMetrics EvaluateFit(const TruthModel& truth, const TruthScene& scene, const FitEstimate& fit);

// The truth itself as a FitEstimate (all errors zero).
FitEstimate TrueEstimate(const TruthScene& scene);

// Mean and 95th percentile (nearest rank) of `values`; zeros when empty.
std::pair<double, double> MeanAndP95(std::vector<double> values);

}  // namespace mm::fit_truth
