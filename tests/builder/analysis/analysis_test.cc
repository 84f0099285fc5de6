// The model analysis of seed paper section 2.5 (principal angles, residual-variance ratio, with a control
// set) and the quality curves (compactness, leave-one-out generalisation), against data with known answers:
// sample sets constructed in code to span subspaces at known principal angles, variances given, samples of
// a known low-dimensional Gaussian plus noise; and mm-analyze as a user runs it, on model files written here.
#include "builder/analysis/analysis.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/QR>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <sstream>

#include "builder/analysis/plot.h"
#include "builder/analysis/subspace.h"
#include "builder/core/pca.h"
#include "formats/error.h"
#include "formats/model_file.h"
#include "formats/options.h"
#include "tests/builder/test_random.h"
#include "tests/formats/test_util.h"

namespace mm {
namespace {

namespace fs = std::filesystem;
using test::kPi;
using test::RandomMatrix;
using test::RandomOrthonormal;
constexpr double kDeg = kPi / 180;

// Samples mean + directions * coefficients with random coefficients of scale `scale_mm` (a generic set: n
// samples span min(n - 1, #directions) dimensions about their mean). Returns the centred coefficients too.
Eigen::MatrixXd SamplesIn(const Eigen::MatrixXd& directions, int n, double scale_mm, const Eigen::VectorXd& mean,
                          std::mt19937* rng, Eigen::MatrixXd* centred_coefficients = nullptr) {
  const Eigen::MatrixXd c = RandomMatrix(directions.cols(), n, rng) * scale_mm;
  if (centred_coefficients) *centred_coefficients = c.colwise() - c.rowwise().mean();
  return (directions * c).colwise() + mean;
}

// A set of sample sets at known principal angles (the construction of the tests below). In a space of
// `dims` coordinates with orthonormal q_0, q_1, ...:
//  - the identities outside the control set span A = span(q_0 .. q_10) (12 of them, 11 dimensions);
//  - the expressions span the directions cos(t_j) q_j + sin(t_j) q_{11+j}, t = 10, 30, 60, 80 degrees;
//  - the control identities span cos(f_j) q_{4+j} + sin(f_j) q_{15+j}, f = 15, 40, 50 degrees;
// so the principal angles of E and C against A are exactly t and f.
struct KnownAngles {
  Eigen::MatrixXd expressions, identities;
  std::vector<double> expression_deg = {10, 30, 60, 80}, control_deg = {15, 40, 50};
  Eigen::MatrixXd expression_coefficients;  // centred, 4 by m
  std::vector<int> control;
};

KnownAngles MakeKnownAngles(int dims, std::uint32_t seed) {
  std::mt19937 rng(seed);
  KnownAngles k;
  const Eigen::MatrixXd q = RandomOrthonormal(dims, 20, &rng);
  const Eigen::VectorXd face = RandomMatrix(dims, 1, &rng) * 50;  // a mean face, mm
  const int p = 16, m = 5;
  k.control = ControlSetIndices(p, m, SubspaceAnalysisOptions());
  Eigen::MatrixXd e_dirs(dims, 4), c_dirs(dims, 3);
  for (int j = 0; j < 4; ++j) {
    e_dirs.col(j) =
        std::cos(k.expression_deg[j] * kDeg) * q.col(j) + std::sin(k.expression_deg[j] * kDeg) * q.col(11 + j);
  }
  for (int j = 0; j < 3; ++j) {
    c_dirs.col(j) =
        std::cos(k.control_deg[j] * kDeg) * q.col(4 + j) + std::sin(k.control_deg[j] * kDeg) * q.col(15 + j);
  }
  k.expressions = SamplesIn(e_dirs, m, 3.0, Eigen::VectorXd::Zero(dims), &rng, &k.expression_coefficients);
  const Eigen::MatrixXd rest = SamplesIn(q.leftCols(11), p - 4, 10.0, face, &rng);
  const Eigen::MatrixXd control = SamplesIn(c_dirs, 4, 10.0, face + q.col(19) * 5.0, &rng);
  k.identities.resize(dims, p);
  for (int i = 0, c = 0, r = 0; i < p; ++i) {
    if (c < 4 && k.control[c] == i) {
      k.identities.col(i) = control.col(c++);
    } else {
      k.identities.col(i) = rest.col(r++);
    }
  }
  return k;
}

// The residual ratio of section 2.5 in closed form for KnownAngles: the expression directions e_j are
// orthonormal and each leaves sin(t_j) q_{11+j} outside A, so var(R) / var(E) = sum c_ij^2 sin^2 t_j / sum c_ij^2.
double ExpectedRatio(const KnownAngles& k) {
  double num = 0, den = 0;
  for (int j = 0; j < 4; ++j) {
    const double energy = k.expression_coefficients.row(j).squaredNorm();
    num += energy * std::pow(std::sin(k.expression_deg[j] * kDeg), 2);
    den += energy;
  }
  return num / den;
}

void ExpectAngles(const AngleStatistics& a, const std::vector<double>& expected_deg, double tolerance_deg) {
  ASSERT_EQ(a.angles_deg.size(), static_cast<Eigen::Index>(expected_deg.size()));
  for (std::size_t j = 0; j < expected_deg.size(); ++j) {
    EXPECT_NEAR(a.angles_deg(static_cast<Eigen::Index>(j)), expected_deg[j], tolerance_deg) << "angle " << j;
  }
}

TEST(SubspaceAnalysis, RecoversKnownPrincipalAnglesAndResidualRatio) {
  const KnownAngles k = MakeKnownAngles(3 * 800, 11);
  const SubspaceAnalysis s = AnalyzeSubspaces(k.expressions, k.identities);
  EXPECT_EQ(s.control_indices, k.control);
  EXPECT_EQ(s.expression_vs_remaining.dim_a, 4);
  EXPECT_EQ(s.expression_vs_remaining.dim_b, 11);
  ExpectAngles(s.expression_vs_remaining, k.expression_deg, 0.01);
  ExpectAngles(s.control_vs_remaining, k.control_deg, 0.01);
  EXPECT_NEAR(s.expression_vs_remaining.smallest_deg, 10, 0.01);
  EXPECT_NEAR(s.expression_vs_remaining.largest_deg, 80, 0.01);
  EXPECT_NEAR(s.expression_vs_remaining.median_deg, 45, 0.01);  // (30 + 60) / 2
  EXPECT_NEAR(s.expression_vs_remaining.mean_deg, 45, 0.01);
  EXPECT_NEAR(s.control_vs_remaining.median_deg, 40, 0.01);
  EXPECT_NEAR(s.residual_ratio_vs_remaining, ExpectedRatio(k), 1e-9);
  // C's directions leave sin^2(f_j) outside A; C's coefficients are not known here, so bound the ratio.
  EXPECT_GT(s.control_residual_ratio, std::pow(std::sin(15 * kDeg), 2) - 1e-9);
  EXPECT_LT(s.control_residual_ratio, std::pow(std::sin(50 * kDeg), 2) + 1e-9);
  // P (all identities) contains the span of the identities outside C: every angle can only shrink.
  ASSERT_EQ(s.expression_vs_identity.angles_deg.size(), 4);
  for (int j = 0; j < 4; ++j)
    EXPECT_LE(s.expression_vs_identity.angles_deg(j), s.expression_vs_remaining.angles_deg(j) + 1e-9);
  EXPECT_LE(s.residual_ratio, s.residual_ratio_vs_remaining + 1e-12);
  const nlohmann::json j = s.ToJson();
  EXPECT_NEAR(j["control_vs_remaining"]["largest_deg"].get<double>(), 50, 0.01);
  EXPECT_EQ(j["paper"]["expression_vs_identity_deg"].get<double>(), 74);
}

// E's leading principal components, as many as the control set has dimensions: with coefficients along the
// directions e_j in orthogonal, centred rows of decreasing energy, E's PCA directions are exactly e_0, e_1, ...,
// so its leading 3 make the angles 10, 30, 60 degrees with A.
TEST(SubspaceAnalysis, LeadingExpressionComponentsMatchTheControlDimension) {
  KnownAngles k = MakeKnownAngles(3 * 800, 14);
  std::mt19937 rng(6);
  const Eigen::MatrixXd q = RandomOrthonormal(k.identities.rows(), 20, &rng);
  // The A of KnownAngles is spanned by the identities outside the control set: recover an orthonormal
  // basis of it and build e_j = cos t_j a_j + sin t_j n_j with n_j orthogonal to A.
  std::vector<int> rest;
  for (int i = 0; i < 16; ++i) {
    if (std::find(k.control.begin(), k.control.end(), i) == k.control.end()) rest.push_back(i);
  }
  Eigen::MatrixXd rest_samples(k.identities.rows(), static_cast<Eigen::Index>(rest.size()));
  for (std::size_t j = 0; j < rest.size(); ++j)
    rest_samples.col(static_cast<Eigen::Index>(j)) = k.identities.col(rest[j]);
  const Eigen::MatrixXd a = ComputePca(rest_samples).basis;  // 11 columns
  Eigen::MatrixXd outside = q - a * (a.transpose() * q);
  outside =
      Eigen::HouseholderQR<Eigen::MatrixXd>(outside).householderQ() * Eigen::MatrixXd::Identity(outside.rows(), 4);
  Eigen::MatrixXd e_dirs(k.identities.rows(), 4);
  for (int j = 0; j < 4; ++j) {
    e_dirs.col(j) =
        std::cos(k.expression_deg[j] * kDeg) * a.col(j) + std::sin(k.expression_deg[j] * kDeg) * outside.col(j);
  }
  // A 5 by 5 orthogonal matrix whose first column is constant: its other columns are centred and orthogonal.
  Eigen::MatrixXd seed = RandomMatrix(5, 5, &rng);
  seed.col(0).setOnes();
  const Eigen::MatrixXd o = Eigen::HouseholderQR<Eigen::MatrixXd>(seed).householderQ();
  Eigen::MatrixXd coefficients(4, 5);
  const double energy[] = {40, 20, 10, 5};
  for (int j = 0; j < 4; ++j) coefficients.row(j) = energy[j] * o.col(j + 1).transpose();
  const Eigen::MatrixXd expressions = e_dirs * coefficients;
  const SubspaceAnalysis s = AnalyzeSubspaces(expressions, k.identities);
  ExpectAngles(s.expression_vs_remaining, k.expression_deg, 0.01);
  ASSERT_EQ(s.control_vs_remaining.dim_a, 3);
  ExpectAngles(s.expression_leading_vs_remaining, {10, 30, 60}, 0.01);
}

TEST(SubspaceAnalysis, OrthogonalAndIdenticalSubspaces) {
  std::mt19937 rng(3);
  const Eigen::MatrixXd q = RandomOrthonormal(600, 10, &rng);
  const AngleStatistics same = AnglesBetween(q.leftCols(4), q.leftCols(4));
  for (int j = 0; j < 4; ++j) EXPECT_NEAR(same.angles_deg(j), 0, 0.01);
  const AngleStatistics orthogonal = AnglesBetween(q.leftCols(4), q.rightCols(6));
  EXPECT_EQ(orthogonal.angles_deg.size(), 4);
  for (int j = 0; j < 4; ++j) EXPECT_NEAR(orthogonal.angles_deg(j), 90, 0.01);
}

// The fast forms (orthonormalisation by b (b^T b)^(-1/2), residual by two products) against the building
// blocks of builder/analysis/subspace.h (Householder QR; term-by-term projection), on random PCA bases.
TEST(SubspaceAnalysis, AgreesWithTheSubspaceBuildingBlocks) {
  std::mt19937 rng(17);
  const Eigen::MatrixXd a = RandomMatrix(900, 7, &rng), b = RandomMatrix(900, 12, &rng);
  const KnownAngles k = MakeKnownAngles(900, 4);
  const PcaResult pca_a = ComputePca(a + k.identities.leftCols(7)), pca_b = ComputePca(b);
  const Eigen::VectorXd reference = PrincipalAngles(pca_a.basis, pca_b.basis) * (180 / kPi);
  const AngleStatistics fast = AnglesBetween(pca_a.basis.cast<float>().cast<double>(), pca_b.basis);
  ASSERT_EQ(fast.angles_deg.size(), reference.size());
  for (Eigen::Index j = 0; j < reference.size(); ++j) EXPECT_NEAR(fast.angles_deg(j), reference(j), 1e-4);
  SubspaceAnalysisOptions o;
  const SubspaceAnalysis s = AnalyzeSubspaces(k.expressions, k.identities, o);
  const PcaResult pca_p = ComputePca(k.identities);
  const Eigen::MatrixXd e_centred = k.expressions.colwise() - k.expressions.rowwise().mean();
  EXPECT_NEAR(s.residual_ratio, ResidualVarianceRatio(e_centred, pca_p.basis), 1e-9);
  EXPECT_THROW(AnglesBetween(pca_b.basis, Eigen::MatrixXd(900, 0)), OptionsError);
}

TEST(SubspaceAnalysis, ControlSetIsDeterministicAndNeedsEnoughIdentities) {
  const SubspaceAnalysisOptions o;
  EXPECT_EQ(ControlSetIndices(8, 35, o), (std::vector<int>{2, 6}));  // a quarter of 8: floor((j + 1/2) * 4)
  EXPECT_EQ(ControlSetIndices(10, 35, o), (std::vector<int>{2, 7}));
  const std::vector<int> big = ControlSetIndices(200, 35, o);  // as many as the expressions
  ASSERT_EQ(big.size(), 35u);
  EXPECT_EQ(big.front(), 2);
  EXPECT_EQ(big.back(), 197);
  EXPECT_TRUE(std::is_sorted(big.begin(), big.end()));
  EXPECT_EQ(std::adjacent_find(big.begin(), big.end()), big.end());
  EXPECT_THROW(ControlSetIndices(7, 35, o), OptionsError);
  EXPECT_THROW(ControlSetIndices(20, 1, o), OptionsError);  // one expression: a control of one
  SubspaceAnalysisOptions fixed;
  fixed.control_size = 5;
  EXPECT_EQ(ControlSetIndices(10, 35, fixed).size(), 5u);
  fixed.control_size = 9;
  EXPECT_THROW(ControlSetIndices(10, 35, fixed), OptionsError);  // leaves 1 for the identity PCA
  fixed.control_size = 1;
  std::string error = OptionsProblem(fixed);
  EXPECT_NE(error.find("SubspaceAnalysisOptions.control_size = 1"), std::string::npos) << error;
  SubspaceAnalysisOptions fraction;
  fraction.max_control_fraction = 0.7;
  error = OptionsProblem(fraction);
  EXPECT_NE(error.find("max_control_fraction"), std::string::npos) << error;
  EXPECT_EQ(OptionsProblem(SubspaceAnalysisOptions()), "");
}

// ------------------------------------------------------------------------------ model files

// A valid model file (every extension item) holding the PCA of `identities` (shape; colour made up) and of
// `expressions`, with every example's coefficients: what mm-build writes.
ModelFile MakeModelFile(const Eigen::MatrixXd& identities, const Eigen::MatrixXd* expressions) {
  const int n = static_cast<int>(identities.rows() / 3);
  Eigen::Matrix3Xi cells(3, n - 2);
  for (int t = 0; t < n - 2; ++t) cells.col(t) = Eigen::Vector3i(t, t + 1, t + 2);
  auto block = [&](const PcaResult& pca, const std::string& representer) {
    PcaBlock b = MakePcaBlock(pca, cells, representer);
    b.build_time = "2026-12-13T10:00:00Z";
    b.points.resize(3, n);
    for (int v = 0; v < n; ++v) b.points.col(v) = identities.col(0).segment<3>(3 * v).cast<float>();
    return b;
  };
  ModelFile m;
  const PcaResult shape = ComputePca(identities);
  std::mt19937 rng(99);
  const Eigen::MatrixXd colors =
      (RandomMatrix(identities.rows(), identities.cols(), &rng) * 0.02).array() + 0.5;  // 0..1
  const PcaResult color = ComputePca(colors);
  m.shape = block(shape, "gravis::MeshShapeRepresenter");
  m.color = block(color, "gravis::MeshColorRepresenter");
  ModelExtension ext;
  if (expressions) {
    const PcaResult expression = ComputePca(*expressions);
    m.expression = block(expression, "gravis::MeshExpressionRepresenter");
    for (Eigen::Index i = 0; i < expressions->cols(); ++i) {
      ExpressionExample e;
      e.label = "expr-" + std::to_string(i);
      e.coefficients = expression.scores.col(i).cast<float>();
      ext.expression_examples.push_back(e);
    }
    ext.expression_stddev = StandardDeviations(*m.expression);
  }
  for (Eigen::Index i = 0; i < identities.cols(); ++i) {
    IdentityExample e;
    e.label = "id-" + std::to_string(i);
    e.shape_coefficients = shape.scores.col(i).cast<float>();
    e.color_coefficients = color.scores.col(i).cast<float>();
    ext.identity_examples.push_back(e);
  }
  ext.vertex_segments.assign(n, 0);
  ext.ibug68_vertices.assign(68, -1);
  ext.shape_stddev = StandardDeviations(m.shape);
  ext.color_stddev = StandardDeviations(m.color);
  ext.reference_h_phi = Eigen::Matrix2Xf::Zero(2, n);
  ext.provenance.toolkit_version = "0.1.0";
  ext.provenance.git_commit = "unknown";
  ext.provenance.build_time = "2026-12-13T10:00:00Z";
  ext.provenance.options_json = "{}";
  m.extension = ext;
  return m;
}

TEST(SubspaceAnalysis, SameAnglesFromAModelFile) {
  const KnownAngles k = MakeKnownAngles(3 * 800, 12);
  const std::string path = testing::TempDir("analysis-model") + "/model.h5";
  WriteModelFile(MakeModelFile(k.identities, &k.expressions), path);
  const ModelFile model = ReadModelFile(path);
  // With all components kept, the examples come back (float storage: ~1e-5 mm).
  EXPECT_LT((IdentityShapes(model, path) - k.identities).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_LT((ExpressionExamples(model, path) - k.expressions).cwiseAbs().maxCoeff(), 1e-3);
  const SubspaceAnalysis s = AnalyzeModelSubspaces(model, path);
  ExpectAngles(s.expression_vs_remaining, k.expression_deg, 0.01);
  ExpectAngles(s.control_vs_remaining, k.control_deg, 0.01);
  EXPECT_NEAR(s.residual_ratio_vs_remaining, ExpectedRatio(k), 1e-5);
  EXPECT_EQ(s.control_labels, (std::vector<std::string>{"id-2", "id-6", "id-10", "id-14"}));

  ModelFile no_expression = model;
  no_expression.expression.reset();
  no_expression.extension->expression_examples.clear();
  no_expression.extension->expression_stddev.resize(0);
  testing::ExpectFormatError([&] { AnalyzeModelSubspaces(no_expression, path); }, path, "/expression", "none");
  ModelFile no_identities = model;
  no_identities.extension->identity_examples.clear();
  testing::ExpectFormatError([&] { AnalyzeModelSubspaces(no_identities, path); }, path, "/reanimate/identityExamples",
                             "none");
  ModelFile few = model;
  few.extension->identity_examples.resize(7);
  testing::ExpectFormatError([&] { AnalyzeModelSubspaces(few, path); }, path, "/reanimate/identityExamples",
                             "too few identities");
}

// ------------------------------------------------------------------------------ quality curves

TEST(Compactness, KnownVariances) {
  const CompactnessCurve c = Compactness("shape", Eigen::Vector4d(1, 9, 2, 4));  // any order
  ASSERT_EQ(c.explained.size(), 5);
  EXPECT_DOUBLE_EQ(c.total_variance, 16);
  const double expected[] = {0, 9.0 / 16, 13.0 / 16, 15.0 / 16, 1};
  for (int k = 0; k < 5; ++k) EXPECT_NEAR(c.explained(k), expected[k], 1e-12) << k;
  // A truncated model whose true total is known.
  const CompactnessCurve t = Compactness("shape", Eigen::Vector2d(9, 4), 20);
  EXPECT_NEAR(t.explained(2), 13.0 / 20, 1e-12);
  EXPECT_THROW(Compactness("bad", Eigen::Vector2d(1, -1)), OptionsError);
}

// Leave-one-out by brute force: PCA of the others (ComputePca), projection of the held-out example onto the
// first k components, mean per-vertex distance.
double BruteForceLooDistance(const Eigen::MatrixXd& samples, int held_out, int k) {
  Eigen::MatrixXd others(samples.rows(), samples.cols() - 1);
  for (int j = 0, c = 0; j < samples.cols(); ++j) {
    if (j != held_out) others.col(c++) = samples.col(j);
  }
  const PcaResult pca = ComputePca(others);
  const Eigen::VectorXd d = samples.col(held_out) - pca.mean;
  const int kk = std::min<int>(k, static_cast<int>(pca.basis.cols()));
  const Eigen::VectorXd r = d - pca.basis.leftCols(kk) * (pca.basis.leftCols(kk).transpose() * d);
  return Eigen::Map<const Eigen::Matrix3Xd>(r.data(), 3, r.size() / 3).colwise().norm().mean();
}

TEST(Generalisation, GramFormMatchesBruteForce) {
  std::mt19937 rng(21);
  const Eigen::MatrixXd samples = RandomMatrix(3 * 100, 9, &rng) * 4.0;
  GeneralisationOptions o;
  o.vertex_block = 7;  // several blocks, the last one partial
  o.max_curve_points = 0;
  const GeneralisationCurve g = LeaveOneOut("random", samples, o);
  ASSERT_EQ(g.components.size(), 8u);  // k = 0 .. 7
  ASSERT_EQ(g.held_out.size(), 9u);
  for (std::size_t q = 0; q < g.components.size(); ++q) {
    double sum = 0, worst = 0;
    for (int i = 0; i < 9; ++i) {
      const double d = BruteForceLooDistance(samples, i, g.components[q]);
      sum += d;
      worst = std::max(worst, d);
    }
    // The residuals are formed in float: ~1e-7 of the coordinates (4 mm here).
    EXPECT_NEAR(g.mean_distance_mm[q], sum / 9, 1e-5) << "k = " << g.components[q];
    EXPECT_NEAR(g.worst_mean_distance_mm[q], worst, 1e-5);
    if (q > 0) {
      EXPECT_LE(g.rms_distance_mm[q], g.rms_distance_mm[q - 1] + 1e-12);  // nested projections
    }
  }
  // Fewer held-out examples and component counts: a subset of the same numbers.
  o.max_held_out = 3;
  o.max_curve_points = 3;
  const GeneralisationCurve s = LeaveOneOut("random", samples, o);
  EXPECT_EQ(s.held_out, (std::vector<int>{1, 4, 7}));
  EXPECT_EQ(s.components, (std::vector<int>{0, 4, 7}));
  double sum = 0;
  for (int i : s.held_out) sum += BruteForceLooDistance(samples, i, 4);
  EXPECT_NEAR(s.mean_distance_mm[1], sum / 3, 1e-5);
  EXPECT_THROW(LeaveOneOut("two", samples.leftCols(2)), OptionsError);
  o.max_curve_points = 1;
  EXPECT_THROW(LeaveOneOut("random", samples, o), OptionsError);
}

// Samples of a known 3-dimensional Gaussian (standard deviations 200, 100, 50 mm over 2000 vertices: a few
// mm per vertex, as faces vary) plus isotropic noise of 0.2 mm per coordinate. The held-out example's noise
// is independent of the others, so no PCA of them can reconstruct it: with all n - 2 components the error
// is the noise level, 0.2 mm * E|N(0, I_3)| = 0.2 * 1.5958 mm, a little more for the others' mean's noise
// (factor sqrt(1 + 1/n')) and for the latent part the noisy components miss (reaching it through a
// combination a of the others' noise, E|a|^2 ~ d / (n' - d - 1) by the inverse Wishart mean: a factor of at
// most sqrt(1 + d / (n' - d - 1))), a little less for the n - 2 noise dimensions the PCA does take out
// (sqrt(1 - (n-2)/D)). Tolerance 3 %: the per-sample noise energy fluctuates by sqrt(2 / D) = 1.8 %.
TEST(Generalisation, HeldOutErrorFallsToTheNoiseLevel) {
  std::mt19937 rng(8);
  const int vertices = 2000, dims = 3 * vertices, n = 40, latent = 3;
  const double noise_mm = 0.2;
  const Eigen::MatrixXd directions = RandomOrthonormal(dims, latent, &rng);
  const Eigen::Vector3d sd(200, 100, 50);
  const Eigen::MatrixXd z = sd.asDiagonal() * RandomMatrix(latent, n, &rng);
  const Eigen::VectorXd face = RandomMatrix(dims, 1, &rng) * 50;
  const Eigen::MatrixXd samples = ((directions * z).colwise() + face) + RandomMatrix(dims, n, &rng) * noise_mm;
  const auto t0 = std::chrono::steady_clock::now();
  const GeneralisationCurve g = LeaveOneOut("gaussian", samples);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double n_others = n - 1;
  const double chi3_mean = 2 * std::sqrt(2 / kPi);  // E|N(0, I_3)|
  const double lower = noise_mm * chi3_mean * std::sqrt((1 + 1 / n_others) * (1 - (n - 2.0) / dims));
  const double upper = noise_mm * chi3_mean * std::sqrt((1 + 1 / n_others) * (1 + latent / (n_others - latent - 1)));
  const double all = g.mean_distance_mm.back();
  EXPECT_GT(all, 0.97 * lower);
  EXPECT_LT(all, 1.03 * upper);
  // With the true number of components the error is already at the noise level; without any, it is the
  // latent variation: sqrt(sum sd^2 / N) = 5.1 mm RMS per vertex.
  EXPECT_LT(g.mean_distance_mm[latent], 1.05 * upper);
  EXPECT_NEAR(g.rms_distance_mm[0], std::sqrt(sd.squaredNorm() / vertices * (1 + 1 / n_others)), 0.15 * 5.1);
  EXPECT_GT(g.mean_distance_mm[0], 10 * all);
  for (int k = 1; k <= latent; ++k) EXPECT_LT(g.mean_distance_mm[k], g.mean_distance_mm[k - 1]);
  std::cout << "leave-one-out of " << n << " samples of " << vertices << " vertices: " << seconds << " s; error " << all
            << " mm with all components, bounds [" << lower << ", " << upper << "] mm\n";
}

TEST(Quality, ModelCurvesAndFigures) {
  std::mt19937 rng(5);
  const int vertices = 500, dims = 3 * vertices;
  const Eigen::MatrixXd identities =
      (RandomOrthonormal(dims, 6, &rng) * (Eigen::VectorXd(6) << 90, 60, 40, 20, 10, 5).finished().asDiagonal() *
       RandomMatrix(6, 12, &rng))
          .colwise() +
      Eigen::VectorXd(RandomMatrix(dims, 1, &rng) * 50);
  const Eigen::MatrixXd expressions = RandomOrthonormal(dims, 4, &rng) * RandomMatrix(4, 8, &rng) * 30;
  const ModelFile model = MakeModelFile(identities, &expressions);
  const QualityAnalysis q = AnalyzeModelQuality(model, "model.h5");
  ASSERT_EQ(q.compactness.size(), 3u);
  ASSERT_EQ(q.generalisation.size(), 2u);
  // Compactness of the shape block: its stored variances cumulated. 12 identities drawn from 6 dimensions
  // give 6 components (the PCA keeps no numerically zero ones), all the variance.
  ASSERT_EQ(q.compactness[0].variance.size(), 6);
  EXPECT_NEAR(q.compactness[0].explained(6), 1.0, 1e-12);
  EXPECT_NEAR(q.compactness[0].explained(1), model.shape.variance(0) / model.shape.variance.cast<double>().sum(), 1e-6);
  // Identities drawn from 6 dimensions without noise: with 6 of the others' components the held-out is
  // reproduced exactly (float storage).
  EXPECT_LT(q.generalisation[0].mean_distance_mm[6], 1e-3);
  EXPECT_GT(q.generalisation[0].mean_distance_mm[0], 1.0);
  EXPECT_EQ(q.generalisation[1].num_examples, 8);

  const std::string dir = testing::TempDir("analysis-quality");
  WriteQualityFigures(q, dir);
  for (const char* name : {"compactness.png", "generalisation.png"}) {
    const cv::Mat image = cv::imread(dir + "/" + name);
    ASSERT_FALSE(image.empty()) << name;
    EXPECT_EQ(image.cols, 960);
    EXPECT_EQ(image.rows, 600);
  }
  std::ifstream in(dir + "/quality.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["generalisation"][1]["name"], "expression shape");
  EXPECT_EQ(j["compactness"][0]["explained_fraction"].size(), 7u);

  ModelFile no_identities = model;
  no_identities.extension->identity_examples.clear();
  testing::ExpectFormatError([&] { AnalyzeModelQuality(no_identities, "model.h5"); }, "model.h5",
                             "/reanimate/identityExamples", "none");
}

// ------------------------------------------------------------------------------ plots

TEST(Plot, NiceTicks) {
  EXPECT_EQ(NiceTicks(0, 34, 6, true), (std::vector<double>{0, 5, 10, 15, 20, 25, 30, 35}));
  const std::vector<double> t = NiceTicks(0.013, 0.93, 5);
  ASSERT_EQ(t.size(), 6u);
  EXPECT_DOUBLE_EQ(t.front(), 0);
  EXPECT_NEAR(t.back(), 1.0, 1e-12);
  EXPECT_NEAR(t[1], 0.2, 1e-12);
  EXPECT_EQ(NiceTicks(0, 3, 10, true), (std::vector<double>{0, 1, 2, 3}));  // never below 1
  EXPECT_THROW(NiceTicks(1, 1, 5), OptionsError);
}

TEST(Plot, SeriesLandWhereTheLayoutSays) {
  PlotSeries a, b;
  a.label = "rising";
  b.label = "flat";
  a.color_bgr = cv::Scalar(255, 0, 0);
  b.color_bgr = cv::Scalar(0, 0, 255);
  for (int i = 0; i <= 10; ++i) {
    a.x.push_back(i);
    a.y.push_back(i * 0.1);
    b.x.push_back(i);
    b.y.push_back(0.5);
  }
  PlotOptions o;
  o.title = "test";
  o.x_label = "x";
  o.y_label = "y";
  PlotLayout layout;
  const cv::Mat image = RenderLinePlot({a, b}, o, &layout);
  ASSERT_EQ(image.type(), CV_8UC3);
  EXPECT_EQ(image.cols, 960);
  EXPECT_LE(layout.x_min, 0);
  EXPECT_GE(layout.x_max, 10);
  auto pixel = [&](double x, double y) {
    const cv::Point2d p = layout.ToPixel(x, y);
    return image.at<cv::Vec3b>(static_cast<int>(std::lround(p.y)), static_cast<int>(std::lround(p.x)));
  };
  // Markers at data points (away from the legend, which sits in the emptiest corner).
  EXPECT_EQ(pixel(3, 0.3), cv::Vec3b(255, 0, 0));
  EXPECT_EQ(pixel(7, 0.5), cv::Vec3b(0, 0, 255));
  // Halfway between two points of the flat line: on the line, within a pixel of antialiasing.
  const cv::Vec3b mid = pixel(6.5, 0.5);
  EXPECT_GT(mid[2], 200);
  EXPECT_LT(mid[0], 80);
  // Inside the axes, away from the data: background (white or a light grid line).
  const cv::Vec3b empty = pixel(8.3, 0.13);
  EXPECT_GT(empty[0], 200);
  EXPECT_GT(empty[1], 200);
  // x and y of different sizes; no finite point; a bad size.
  b.y.pop_back();
  EXPECT_THROW(RenderLinePlot({b}, o), OptionsError);
  PlotSeries nan;
  nan.x = {1};
  nan.y = {std::nan("")};
  EXPECT_THROW(RenderLinePlot({nan}, o), OptionsError);
  o.width_px = 10;
  const std::string error = OptionsProblem(o);
  EXPECT_NE(error.find("PlotOptions.width_px = 10"), std::string::npos) << error;
}

// ------------------------------------------------------------------------------ mm-analyze

struct Result {
  int exit_code = -1;
  std::string out, err;
};

Result RunTool(const std::string& args) {
  const std::string base = fs::temp_directory_path() / ("mm-analyze-test-" + std::to_string(::getpid()));
  const std::string command =
      std::string(MM_BINARY_DIR) + "/bin/mm-analyze " + args + " >" + base + ".out 2>" + base + ".err";
  const int status = std::system(command.c_str());
  Result r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  auto slurp = [](const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  };
  r.out = slurp(base + ".out");
  r.err = slurp(base + ".err");
  return r;
}

void ExpectOneLineError(const Result& r, int exit_code, const std::string& text) {
  EXPECT_EQ(r.exit_code, exit_code) << r.err;
  EXPECT_NE(r.err.find(text), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

TEST(AnalyzeTool, TableJsonFiguresAndErrors) {
  const std::string dir = testing::TempDir("analysis-tool");
  const KnownAngles k = MakeKnownAngles(3 * 600, 13);
  const std::string model = dir + "/model.h5";
  WriteModelFile(MakeModelFile(k.identities, &k.expressions), model);

  const Result table = RunTool("--subspace-angle " + model + " --json " + dir + "/angles.json");
  ASSERT_EQ(table.exit_code, 0) << table.err;
  EXPECT_NE(table.out.find("E vs P (all identities)"), std::string::npos) << table.out;
  EXPECT_NE(table.out.find("control: C vs P \\ C"), std::string::npos) << table.out;
  EXPECT_NE(table.out.find("id-2, id-6, id-10, id-14"), std::string::npos) << table.out;
  std::ifstream in(dir + "/angles.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  const std::vector<double> e = j["expression_vs_remaining"]["angles_deg"].get<std::vector<double>>();
  ASSERT_EQ(e.size(), 4u);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(e[i], k.expression_deg[i], 0.01);
  EXPECT_NEAR(j["control_vs_remaining"]["largest_deg"].get<double>(), 50, 0.01);
  EXPECT_NEAR(j["residual_ratio_vs_remaining"].get<double>(), ExpectedRatio(k), 1e-5);

  const Result quality = RunTool("--quality " + model + " -o " + dir + "/figures --curve-points 5");
  ASSERT_EQ(quality.exit_code, 0) << quality.err;
  EXPECT_FALSE(cv::imread(dir + "/figures/compactness.png").empty());
  EXPECT_FALSE(cv::imread(dir + "/figures/generalisation.png").empty());
  std::ifstream qin(dir + "/figures/quality.json");
  EXPECT_EQ(nlohmann::json::parse(qin)["generalisation"][0]["components"].size(), 5u);

  // Models the analysis cannot use: one-line errors naming the file and the missing item, exit 1.
  ModelFile base = ReadModelFile(model);
  ModelFile no_expression = base;
  no_expression.expression.reset();
  no_expression.extension->expression_examples.clear();
  no_expression.extension->expression_stddev.resize(0);
  WriteModelFile(no_expression, dir + "/no-expression.h5");
  ExpectOneLineError(RunTool("--subspace-angle " + dir + "/no-expression.h5"), 1, "no-expression.h5: /expression");
  ModelFile no_identities = base;
  no_identities.extension->identity_examples.clear();
  WriteModelFile(no_identities, dir + "/no-identities.h5");
  ExpectOneLineError(RunTool("--subspace-angle " + dir + "/no-identities.h5"), 1, "/reanimate/identityExamples");
  ExpectOneLineError(RunTool("--quality " + dir + "/no-identities.h5 -o " + dir + "/x"), 1,
                     "/reanimate/identityExamples");
  // A truncated shape block: the analysis runs on the projections and says so.
  ModelFile truncated = base;
  truncated.shape.basis = Eigen::MatrixXf(base.shape.basis.leftCols(5));
  truncated.shape.variance = Eigen::VectorXf(base.shape.variance.head(5));
  truncated.extension->shape_stddev = StandardDeviations(truncated.shape);
  for (IdentityExample& example : truncated.extension->identity_examples) {
    example.shape_coefficients = Eigen::VectorXf(example.shape_coefficients.head(5));
  }
  WriteModelFile(truncated, dir + "/truncated.h5");
  const Result note = RunTool("--subspace-angle " + dir + "/truncated.h5");
  EXPECT_EQ(note.exit_code, 0) << note.err;
  EXPECT_NE(note.out.find("note: the shape block keeps 5 components for 16 examples"), std::string::npos) << note.out;
  EXPECT_EQ(table.out.find("note:"), std::string::npos) << table.out;
  ModelFile few = base;
  few.extension->identity_examples.resize(6);
  WriteModelFile(few, dir + "/few.h5");
  ExpectOneLineError(RunTool("--subspace-angle " + dir + "/few.h5"), 1, "too few identities for a control set");
  ExpectOneLineError(RunTool("--subspace-angle " + dir + "/missing.h5"), 1, "missing.h5");
  // Bad usage: exit 2.
  ExpectOneLineError(RunTool(model), 2, "--subspace-angle");
  ExpectOneLineError(RunTool("--quality " + model), 2, "-o DIR");
  ExpectOneLineError(RunTool("--subspace-angle " + model + " --control-size x"), 2, "--control-size");
  ExpectOneLineError(RunTool("--subspace-angle " + model + " --control-size 1"), 2, "control_size = 1");
  ExpectOneLineError(RunTool("--subspace-angle " + model + " --bogus"), 2, "unknown option --bogus");
  const Result help = RunTool("--help");
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.out.find("Usage: mm-analyze"), std::string::npos);
}

// Not a test: writes a model of the paper's scale (200 identities, 35 expressions, 62 000 vertices, as the
// synthetic scans' reference mesh) to $MM_ANALYZE_SCALE_MODEL, to time mm-analyze on it:
//   MM_ANALYZE_SCALE_MODEL=/tmp/scale.h5 model_building_analysis_test --gtest_also_run_disabled_tests
//     --gtest_filter='*PaperScale*'
// Identities: a 40-dimensional Gaussian (standard deviations 400 / (1 + j / 4) mm over the face vector) plus
// 0.3 mm noise per coordinate; expressions: 12 directions, half inside the identity latent space, plus noise.
TEST(AnalysisScale, DISABLED_WritePaperScaleModel) {
  const char* path = std::getenv("MM_ANALYZE_SCALE_MODEL");
  ASSERT_NE(path, nullptr) << "set MM_ANALYZE_SCALE_MODEL to the output path";
  std::mt19937 rng(2003);
  const int vertices = 62000, dims = 3 * vertices, p = 200, m = 35, latent = 40;
  const Eigen::MatrixXd q = RandomOrthonormal(dims, latent + 6, &rng);
  Eigen::VectorXd sd(latent);
  for (int j = 0; j < latent; ++j) sd(j) = 400.0 / (1 + j / 4.0);
  const Eigen::VectorXd face = RandomMatrix(dims, 1, &rng) * 50;
  const Eigen::MatrixXd identities =
      ((q.leftCols(latent) * (sd.asDiagonal() * RandomMatrix(latent, p, &rng))).colwise() + face) +
      RandomMatrix(dims, p, &rng) * 0.3;
  Eigen::MatrixXd e_dirs(dims, 12);
  for (int j = 0; j < 6; ++j) e_dirs.col(j) = q.col(j * 5);
  for (int j = 0; j < 6; ++j) e_dirs.col(6 + j) = q.col(latent + j);
  const Eigen::MatrixXd expressions = e_dirs * RandomMatrix(12, m, &rng) * 60 + RandomMatrix(dims, m, &rng) * 0.3;
  WriteModelFile(MakeModelFile(identities, &expressions), path);
}

}  // namespace
}  // namespace mm
