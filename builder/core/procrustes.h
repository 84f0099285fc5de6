// 3D-3D absolute orientation (seed paper section 2.4, its reference 17): the rigid motion (optionally
// with scale) that best maps one set of corresponding points onto another in the least-squares sense,
// in closed form (Umeyama 1991 / Horn 1987: SVD of the cross-covariance, with the reflection fix).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace mm {

struct SimilarityTransform {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  double scale = 1;
  // target = scale * rotation * source + translation
  Eigen::Vector3d Apply(const Eigen::Vector3d& source) const { return scale * rotation * source + translation; }
  Eigen::Matrix3Xd Apply(const Eigen::Matrix3Xd& source) const;
};

struct AbsoluteOrientationOptions {
  bool estimate_scale = false;  // heads of one person keep their size: rigid by default
};

// Minimises sum_i w_i |target_i - (s R source_i + t)|^2 over R in SO(3), t (and s). `weights` may be empty
// (all 1). Needs at least 3 non-collinear points; throws std::invalid_argument otherwise.
SimilarityTransform AbsoluteOrientation(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                                        const Eigen::VectorXd& weights = Eigen::VectorXd(),
                                        const AbsoluteOrientationOptions& options = {});

// Root mean square of |target_i - T(source_i)|.
double RmsResidual(const SimilarityTransform& transform, const Eigen::Matrix3Xd& source,
                   const Eigen::Matrix3Xd& target);

}  // namespace mm
