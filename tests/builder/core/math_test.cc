// Absolute orientation, PCA and subspace analysis against data with known answers.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/QR>
#include <cmath>
#include <random>

#include "builder/analysis/subspace.h"
#include "builder/core/pca.h"
#include "builder/core/procrustes.h"
#include "formats/error.h"
#include "formats/options.h"
#include "tests/builder/test_random.h"

namespace mm {
namespace {

using test::kPi;
using test::RandomMatrix;
using test::RandomOrthonormal;

double RotationAngleDeg(const Eigen::Matrix3d& r) { return Eigen::AngleAxisd(r).angle() * 180 / kPi; }

TEST(AbsoluteOrientation, RecoversAKnownRigidMotionFromNoisyPoints) {
  std::mt19937 rng(5);
  // 200 points of a head-sized cloud (mm).
  const Eigen::Matrix3Xd source = RandomMatrix(3, 200, &rng) * 60.0;
  const Eigen::Matrix3d rotation =
      (Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(-0.2, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  const Eigen::Vector3d translation(12, -4, 30);
  Eigen::Matrix3Xd target = (rotation * source).colwise() + translation;
  target += RandomMatrix(3, 200, &rng) * 0.1;  // 0.1 mm noise, as a scanner's
  const SimilarityTransform t = AbsoluteOrientation(source, target);
  // Expected statistical error ~ noise / (spread * sqrt(n)) = 0.1 / (60 * 14) rad = 0.007 degrees.
  EXPECT_LT(RotationAngleDeg(t.rotation.transpose() * rotation), 0.05);
  EXPECT_LT((t.translation - translation).norm(), 0.05);  // mm
  EXPECT_DOUBLE_EQ(t.scale, 1.0);
  EXPECT_NEAR(RmsResidual(t, source, target), 0.1 * std::sqrt(3.0), 0.03);
}

TEST(AbsoluteOrientation, EstimatesScaleAndNeverReflects) {
  std::mt19937 rng(9);
  const Eigen::Matrix3Xd source = RandomMatrix(3, 50, &rng);
  const Eigen::Matrix3d rotation = Eigen::AngleAxisd(2.0, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::Matrix3Xd target = ((1.7 * rotation) * source).colwise() + Eigen::Vector3d(1, 2, 3);
  AbsoluteOrientationOptions options;
  options.estimate_scale = true;
  const SimilarityTransform t = AbsoluteOrientation(source, target, Eigen::VectorXd(), options);
  EXPECT_NEAR(t.scale, 1.7, 1e-9);
  EXPECT_LT(RotationAngleDeg(t.rotation.transpose() * rotation), 1e-6);
  // A mirrored target: the best proper rotation, determinant +1.
  Eigen::Matrix3Xd mirrored = source;
  mirrored.row(0) *= -1;
  EXPECT_NEAR(AbsoluteOrientation(source, mirrored).rotation.determinant(), 1.0, 1e-12);
}

TEST(AbsoluteOrientation, WeightsIgnoreOutliersWithZeroWeight) {
  std::mt19937 rng(2);
  const Eigen::Matrix3Xd source = RandomMatrix(3, 40, &rng) * 50;
  const Eigen::Matrix3d rotation = Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  Eigen::Matrix3Xd target = rotation * source;
  Eigen::VectorXd weights = Eigen::VectorXd::Ones(40);
  for (int i = 0; i < 10; ++i) {  // a moving jaw: points that must not count
    target.col(i) += Eigen::Vector3d(0, -20, 5);
    weights(i) = 0;
  }
  const SimilarityTransform t = AbsoluteOrientation(source, target, weights);
  EXPECT_LT(RotationAngleDeg(t.rotation.transpose() * rotation), 1e-6);
  EXPECT_LT(t.translation.norm(), 1e-6);
}

TEST(AbsoluteOrientation, RejectsDegenerateInput) {
  Eigen::Matrix3Xd line(3, 5);
  for (int i = 0; i < 5; ++i) line.col(i) = Eigen::Vector3d(i, 2 * i, 3 * i);
  EXPECT_THROW(AbsoluteOrientation(line, line), std::invalid_argument);
  EXPECT_THROW(AbsoluteOrientation(Eigen::Matrix3Xd(3, 2), Eigen::Matrix3Xd(3, 2)), std::invalid_argument);
  EXPECT_THROW(AbsoluteOrientation(Eigen::Matrix3Xd::Random(3, 4), Eigen::Matrix3Xd::Random(3, 5)),
               std::invalid_argument);
}

// Samples drawn from a known model: mean + basis * diag(sigma) * z.
struct KnownModel {
  Eigen::VectorXd mean;
  Eigen::MatrixXd basis;
  Eigen::VectorXd sigma;
  Eigen::MatrixXd samples;
};

KnownModel MakeKnownModel(Eigen::Index dims, Eigen::Index k, Eigen::Index n, unsigned seed) {
  std::mt19937 rng(seed);
  KnownModel m;
  m.mean = RandomMatrix(dims, 1, &rng);
  m.basis = RandomOrthonormal(dims, k, &rng);
  m.sigma.resize(k);
  for (Eigen::Index i = 0; i < k; ++i) m.sigma(i) = 10.0 / (1 + i);
  Eigen::MatrixXd z = RandomMatrix(k, n, &rng);
  m.samples = (m.basis * m.sigma.asDiagonal() * z).colwise() + m.mean;
  return m;
}

TEST(Pca, GramFormMatchesTheCovarianceEigenproblem) {
  const KnownModel m = MakeKnownModel(60, 5, 30, 1);
  const PcaResult pca = ComputePca(m.samples);
  // Direct covariance eigenvalues, computed independently.
  const Eigen::MatrixXd centred = m.samples.colwise() - m.samples.rowwise().mean();
  const Eigen::MatrixXd covariance = centred * centred.transpose() / 29.0;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> direct(covariance);
  const Eigen::VectorXd expected = direct.eigenvalues().reverse().head(5);
  ASSERT_EQ(pca.variance.size(), 5);  // rank 5 data: the other components are zero and dropped
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(pca.variance(i), expected(i), 1e-9 * expected(0));
  EXPECT_LT((pca.basis.transpose() * pca.basis - Eigen::MatrixXd::Identity(5, 5)).norm(), 1e-10);
  // The basis spans the true subspace.
  EXPECT_LT(PrincipalAngles(pca.basis, m.basis).maxCoeff(), 1e-6);
  // Reconstruction of each sample from its scores is exact (rank 5).
  EXPECT_LT(((pca.basis * pca.scores).colwise() + pca.mean - m.samples).norm(), 1e-8);
  EXPECT_NEAR(pca.total_variance, covariance.trace(), 1e-9 * covariance.trace());
}

TEST(Pca, GivesSamplesMinusOneComponentsAndSpectraAgreesForTheLeadingOnes) {
  std::mt19937 rng(4);
  const Eigen::MatrixXd samples = RandomMatrix(300, 80, &rng) * Eigen::VectorXd::LinSpaced(80, 1, 3).asDiagonal();
  const PcaResult full = ComputePca(samples);
  EXPECT_EQ(full.basis.cols(), 79);  // p samples -> p - 1 components (section 2.5)
  EXPECT_FALSE(full.used_spectra);
  PcaOptions options;
  options.max_components = 10;
  const PcaResult top = ComputePca(samples, options);
  EXPECT_TRUE(top.used_spectra);
  ASSERT_EQ(top.basis.cols(), 10);
  for (int i = 0; i < 10; ++i) {
    EXPECT_NEAR(top.variance(i), full.variance(i), 1e-8 * full.variance(0));
    EXPECT_NEAR(std::abs(top.basis.col(i).dot(full.basis.col(i))), 1.0, 1e-6);
  }
}

TEST(Pca, RecoversTheGeneratingStandardDeviations) {
  const KnownModel m = MakeKnownModel(40, 3, 20000, 8);
  const PcaResult pca = ComputePca(m.samples);
  ASSERT_EQ(pca.variance.size(), 3);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(pca.StdDev()(i), m.sigma(i), 0.02 * m.sigma(i));
}

TEST(Pca, RejectsBadInput) {
  EXPECT_THROW(ComputePca(Eigen::MatrixXd::Ones(5, 1)), OptionsError);
  Eigen::MatrixXd nan = Eigen::MatrixXd::Ones(5, 3);
  nan(2, 1) = std::nan("");
  EXPECT_THROW(ComputePca(nan), OptionsError);
  PcaOptions bad;
  bad.max_components = -2;
  EXPECT_THROW(ComputePca(Eigen::MatrixXd::Random(5, 3), bad), OptionsError);
  EXPECT_EQ(OptionsProblem(bad), "PcaOptions.max_components = -2: must be >= 0");
  EXPECT_EQ(OptionsProblem(PcaOptions{}), "");
}

TEST(Subspace, PrincipalAnglesOfConstructedSubspaces) {
  std::mt19937 rng(3);
  // span(a) and span(b) share one direction and make 30 and 75 degrees in two others.
  const Eigen::MatrixXd q = RandomOrthonormal(50, 6, &rng);
  const double t1 = 30 * kPi / 180, t2 = 75 * kPi / 180;
  Eigen::MatrixXd a(50, 3), b(50, 3);
  a << q.col(0), q.col(1), q.col(2);
  b << q.col(0), std::cos(t1) * q.col(1) + std::sin(t1) * q.col(3), std::cos(t2) * q.col(2) + std::sin(t2) * q.col(4);
  // Any basis of the same spans: mix the columns.
  const Eigen::MatrixXd mix = RandomMatrix(3, 3, &rng) + 3 * Eigen::MatrixXd::Identity(3, 3);
  const Eigen::VectorXd angles = PrincipalAngles(a * mix, b * mix.transpose());
  ASSERT_EQ(angles.size(), 3);
  EXPECT_NEAR(angles(0), 0.0, 1e-6);
  EXPECT_NEAR(angles(1), t1, 1e-9);
  EXPECT_NEAR(angles(2), t2, 1e-9);
}

TEST(Subspace, ResidualVarianceRatioOfKnownProjections) {
  std::mt19937 rng(6);
  const Eigen::MatrixXd q = RandomOrthonormal(30, 4, &rng);
  // Samples with 3 parts along q0 (inside the basis) to 1 part along q3 (outside): ratio = 1 / (9 + 1).
  Eigen::MatrixXd e(30, 2);
  e.col(0) = 3 * q.col(0) + q.col(3);
  e.col(1) = -3 * q.col(0) - q.col(3);
  Eigen::MatrixXd basis(30, 2);
  basis << 2.5 * q.col(0), 0.5 * q.col(1);  // orthogonal, not unit length
  EXPECT_NEAR(ResidualVarianceRatio(e, basis), 0.1, 1e-12);
  EXPECT_NEAR(ResidualVarianceRatio(e, q.leftCols(1)), 0.1, 1e-12);
  EXPECT_NEAR(ResidualVarianceRatio(e, q.col(2)), 1.0, 1e-12);
}

}  // namespace
}  // namespace mm
