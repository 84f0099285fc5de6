#include "builder/core/procrustes.h"

#include <Eigen/SVD>
#include <stdexcept>
#include <string>

namespace mm {

Eigen::Matrix3Xd SimilarityTransform::Apply(const Eigen::Matrix3Xd& source) const {
  return ((scale * rotation) * source).colwise() + translation;
}

SimilarityTransform AbsoluteOrientation(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                                        const Eigen::VectorXd& weights_in, const AbsoluteOrientationOptions& options) {
  const Eigen::Index n = source.cols();
  if (target.cols() != n) {
    throw std::invalid_argument("AbsoluteOrientation: " + std::to_string(n) + " source points but " +
                                std::to_string(target.cols()) + " target points");
  }
  if (n < 3) throw std::invalid_argument("AbsoluteOrientation: needs at least 3 points, got " + std::to_string(n));
  const Eigen::VectorXd weights = weights_in.size() == 0 ? Eigen::VectorXd::Ones(n) : weights_in;
  if (weights.size() != n || (weights.array() < 0).any() || !(weights.sum() > 0)) {
    throw std::invalid_argument("AbsoluteOrientation: weights must be one non-negative value per point, not all 0");
  }
  const double total = weights.sum();
  const Eigen::Vector3d mean_source = source * weights / total;
  const Eigen::Vector3d mean_target = target * weights / total;
  const Eigen::Matrix3Xd xs = source.colwise() - mean_source;
  const Eigen::Matrix3Xd xt = target.colwise() - mean_target;
  // Cross-covariance Sigma = sum w_i xt_i xs_i^T / W.
  const Eigen::Matrix3d sigma = xt * weights.asDiagonal() * xs.transpose() / total;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(sigma, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d& singular = svd.singularValues();
  if (singular(1) <= 1e-12 * std::max(1.0, singular(0))) {
    throw std::invalid_argument("AbsoluteOrientation: the points are collinear (or coincide): rotation undefined");
  }
  Eigen::Matrix3d s = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) s(2, 2) = -1;  // no reflections
  SimilarityTransform out;
  out.rotation = svd.matrixU() * s * svd.matrixV().transpose();
  if (options.estimate_scale) {
    const double variance_source = (xs.colwise().squaredNorm() * weights)(0) / total;
    out.scale = (singular.asDiagonal() * s).trace() / variance_source;
  }
  out.translation = mean_target - out.scale * out.rotation * mean_source;
  return out;
}

double RmsResidual(const SimilarityTransform& transform, const Eigen::Matrix3Xd& source,
                   const Eigen::Matrix3Xd& target) {
  if (source.cols() == 0) return 0;
  return std::sqrt((transform.Apply(source) - target).colwise().squaredNorm().mean());
}

}  // namespace mm
