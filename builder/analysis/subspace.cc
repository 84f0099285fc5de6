#include "builder/analysis/subspace.h"

#include <Eigen/QR>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

namespace mm {

namespace {
Eigen::MatrixXd OrthonormalColumns(const Eigen::MatrixXd& m) {
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(m);
  const Eigen::Index rank = qr.rank();
  Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(m.rows(), rank);
  return q;
}
}  // namespace

Eigen::VectorXd PrincipalAngles(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  const Eigen::MatrixXd qa = OrthonormalColumns(a);
  const Eigen::MatrixXd qb = OrthonormalColumns(b);
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(qa.transpose() * qb);
  const Eigen::VectorXd& cosines = svd.singularValues();  // descending
  Eigen::VectorXd angles(cosines.size());
  for (Eigen::Index i = 0; i < cosines.size(); ++i) angles(i) = std::acos(std::clamp(cosines(i), -1.0, 1.0));
  return angles;  // ascending, since the cosines descend
}

double ResidualVarianceRatio(const Eigen::MatrixXd& centred, const Eigen::MatrixXd& basis) {
  Eigen::MatrixXd residual = centred;
  for (Eigen::Index j = 0; j < basis.cols(); ++j) {
    const double norm2 = basis.col(j).squaredNorm();
    if (norm2 <= 0) continue;
    residual -= basis.col(j) * ((basis.col(j).transpose() * centred) / norm2);
  }
  const double total = centred.squaredNorm();
  return total > 0 ? residual.squaredNorm() / total : 0;
}

}  // namespace mm
