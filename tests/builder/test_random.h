// Random test data for the model-building tests: Gaussian matrices and random orthonormal bases, from a
// seeded generator so every run sees the same numbers.
#pragma once

#include <Eigen/Core>
#include <Eigen/QR>
#include <random>

#include "formats/units.h"

namespace mm::test {

using mm::kPi;

// rows by cols, entries N(0, 1).
inline Eigen::MatrixXd RandomMatrix(Eigen::Index rows, Eigen::Index cols, std::mt19937* rng) {
  std::normal_distribution<double> n(0, 1);
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = n(*rng);
  return m;
}

// rows by cols with orthonormal columns (Q of the QR of a Gaussian matrix).
inline Eigen::MatrixXd RandomOrthonormal(Eigen::Index rows, Eigen::Index cols, std::mt19937* rng) {
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(RandomMatrix(rows, cols, rng));
  return qr.householderQ() * Eigen::MatrixXd::Identity(rows, cols);
}

}  // namespace mm::test
