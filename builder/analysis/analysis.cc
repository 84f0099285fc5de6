#include "builder/analysis/analysis.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <filesystem>

#include "builder/analysis/plot.h"
#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/options.h"

namespace mm {

namespace {

constexpr double kRadToDeg = 57.29577951308232;

std::string Num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

// `count` indices spread evenly over [0, n): floor((j + 1/2) n / count), ascending and distinct for count <= n.
std::vector<int> Spread(int n, int count) {
  std::vector<int> out;
  out.reserve(static_cast<std::size_t>(std::max(count, 0)));
  for (int j = 0; j < count; ++j) {
    out.push_back(static_cast<int>(std::floor((j + 0.5) * static_cast<double>(n) / count)));
  }
  return out;
}

std::vector<double> ToVector(const Eigen::VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); }

// An orthonormal basis of span(b) for columns that are nearly orthonormal already (a PCA basis, or float
// storage of one): b (b^T b)^(-1/2). Bjorck and Golub orthonormalise by QR; this gives a basis of the same
// span with blocked matrix products instead of Householder reflections, 186 000 x 199 in a fraction of a
// second rather than about half a minute.
Eigen::MatrixXd Orthonormalised(const Eigen::MatrixXd& b) {
  const Eigen::MatrixXd gram = b.transpose() * b;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(gram);
  if (eig.info() != Eigen::Success || eig.eigenvalues().minCoeff() <= 1e-6 * eig.eigenvalues().maxCoeff()) {
    throw OptionsError("AnglesBetween: the basis columns are not linearly independent");
  }
  return b * eig.operatorInverseSqrt();
}

}  // namespace

// ------------------------------------------------------------------------------ samples from a model

Eigen::MatrixXd BlockExamples(const PcaBlock& block, const std::vector<Eigen::VectorXf>& coefficients) {
  const Eigen::MatrixXd basis = block.basis.cast<double>();
  const Eigen::VectorXd mean = block.mean.cast<double>();
  Eigen::MatrixXd coeff(basis.cols(), static_cast<Eigen::Index>(coefficients.size()));
  for (std::size_t i = 0; i < coefficients.size(); ++i) {
    if (coefficients[i].size() != basis.cols()) {
      throw OptionsError("BlockExamples: example " + std::to_string(i) + " has " +
                         std::to_string(coefficients[i].size()) + " coefficients, the block " +
                         std::to_string(basis.cols()) + " components");
    }
    coeff.col(static_cast<Eigen::Index>(i)) = coefficients[i].cast<double>();
  }
  Eigen::MatrixXd out = basis * coeff;
  out.colwise() += mean;
  return out;
}

Eigen::MatrixXd IdentityShapes(const ModelFile& model, const std::string& display_path) {
  if (!model.extension || model.extension->identity_examples.empty()) {
    throw FormatError(display_path, "/reanimate/identityExamples",
                      "the identity examples' coefficients (written by mm-build, model extension >= 1.1)", "none");
  }
  std::vector<Eigen::VectorXf> coefficients;
  for (const IdentityExample& e : model.extension->identity_examples) coefficients.push_back(e.shape_coefficients);
  return BlockExamples(model.shape, coefficients);
}

std::vector<std::string> IdentityLabels(const ModelFile& model) {
  std::vector<std::string> labels;
  if (model.extension) {
    for (const IdentityExample& e : model.extension->identity_examples) labels.push_back(e.label);
  }
  return labels;
}

Eigen::MatrixXd ExpressionExamples(const ModelFile& model, const std::string& display_path) {
  if (!model.expression) {
    throw FormatError(display_path, "/expression", "an expression model (seed paper section 2.5)", "none");
  }
  if (!model.extension || model.extension->expression_examples.empty()) {
    throw FormatError(display_path, "/reanimate/expressionExamples", "the expression examples' coefficients", "none");
  }
  std::vector<Eigen::VectorXf> coefficients;
  for (const ExpressionExample& e : model.extension->expression_examples) coefficients.push_back(e.coefficients);
  return BlockExamples(*model.expression, coefficients);
}

// ------------------------------------------------------------------------------ subspace analysis

void SubspaceAnalysisOptions::Check() const {
  const OptionChecker check("SubspaceAnalysisOptions");
  check.Require(control_size == 0 || control_size >= 2, "control_size", control_size, "must be 0 (automatic) or >= 2");
  check.Require(max_control_fraction > 0 && max_control_fraction <= 0.5, "max_control_fraction",
                Num(max_control_fraction), "must be in (0, 0.5]");
}

std::vector<int> ControlSetIndices(int num_identities, int num_expressions, const SubspaceAnalysisOptions& options) {
  options.Check();
  int size = options.control_size;
  if (size == 0) {
    const int cap = static_cast<int>(std::floor(options.max_control_fraction * num_identities + 1e-9));
    size = std::min(num_expressions, cap);
    if (size < 2) {
      // The smallest p for which the automatic size reaches 2.
      const int needed = static_cast<int>(std::ceil(2 / options.max_control_fraction - 1e-9));
      throw OptionsError("too few identities for a control set: " + std::to_string(num_identities) +
                         " identities and " + std::to_string(num_expressions) + " expressions give " +
                         std::to_string(size) + " control identities (at most " + Num(options.max_control_fraction) +
                         " of the identities, as many as the expressions), need >= 2, i.e. >= " +
                         std::to_string(needed) + " identities and >= 2 expressions");
    }
  }
  if (size > num_identities - 2) {
    throw OptionsError("too few identities for a control set: control_size = " + std::to_string(size) + " of " +
                       std::to_string(num_identities) + " identities leaves fewer than 2 for the identity PCA");
  }
  return Spread(num_identities, size);
}

nlohmann::json AngleStatistics::ToJson() const {
  return {{"dimensions", {dim_a, dim_b}}, {"smallest_deg", smallest_deg}, {"median_deg", median_deg},
          {"mean_deg", mean_deg},         {"largest_deg", largest_deg},   {"angles_deg", ToVector(angles_deg)}};
}

namespace {

// Everything the subspace analysis needs follows from inner products of the examples: a subset S of
// examples X_S (#D by #s), centred on its own mean, X_S H (H = I - 1 1^T / s), has the centred Gram matrix
// H G_SS H with eigenpairs (lambda_j, v_j), and b_j = X_S H v_j / sqrt(lambda_j) is an orthonormal basis of its
// span (its PCA basis). So a basis is a #s by #k matrix W = H V Lambda^(-1/2) of weights on the examples,
// inner products of two bases are W_A^T G_AB W_B, and no #D-long vector is formed after the Gram matrices
// (2 x 10^9 multiply-adds at 200 identities of 62 000 vertices, instead of ~10^11 for PCA bases and QR).
struct SpanWeights {
  Eigen::MatrixXd weights;   // #s by #k
  Eigen::MatrixXd centring;  // H, #s by #s
};

Eigen::MatrixXd CentringMatrix(Eigen::Index s) {
  return Eigen::MatrixXd::Identity(s, s) - Eigen::MatrixXd::Constant(s, s, 1.0 / static_cast<double>(s));
}

Eigen::MatrixXd SubGram(const Eigen::MatrixXd& gram, const std::vector<int>& rows, const std::vector<int>& cols) {
  Eigen::MatrixXd out(rows.size(), cols.size());
  for (std::size_t a = 0; a < rows.size(); ++a) {
    for (std::size_t b = 0; b < cols.size(); ++b) out(a, b) = gram(rows[a], cols[b]);
  }
  return out;
}

// `gram`: the s by s Gram matrix of the subset (any common origin). Components with variance below 1e-10 of
// the largest are numerically zero (duplicate examples, or float rounding of a stored model); keeping them
// would let rounding noise decide angles (the basis' orthonormality error grows as the inverse of lambda).
SpanWeights Span(const Eigen::MatrixXd& gram) {
  SpanWeights w;
  w.centring = CentringMatrix(gram.rows());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(w.centring * gram * w.centring);
  const Eigen::VectorXd lambda = eig.eigenvalues().reverse();
  const Eigen::MatrixXd v = eig.eigenvectors().rowwise().reverse();
  Eigen::Index k = 0;
  while (k < lambda.size() && lambda(k) > 1e-10 * std::max(lambda(0), 1e-300)) ++k;
  if (k == 0) throw OptionsError("subspace analysis: a set whose examples are all equal spans no subspace");
  w.weights = w.centring * v.leftCols(k) * lambda.head(k).cwiseSqrt().cwiseInverse().asDiagonal();
  return w;
}

AngleStatistics Statistics(const Eigen::VectorXd& cosines, int dim_a, int dim_b) {
  AngleStatistics s;
  s.dim_a = dim_a;
  s.dim_b = dim_b;
  s.angles_deg.resize(cosines.size());
  for (Eigen::Index i = 0; i < cosines.size(); ++i) {
    s.angles_deg(i) = std::acos(std::clamp(cosines(i), -1.0, 1.0)) * kRadToDeg;  // ascending (cosines descend)
  }
  const Eigen::Index n = s.angles_deg.size();
  s.smallest_deg = s.angles_deg(0);
  s.largest_deg = s.angles_deg(n - 1);
  s.mean_deg = s.angles_deg.mean();
  s.median_deg = n % 2 == 1 ? s.angles_deg(n / 2) : 0.5 * (s.angles_deg(n / 2 - 1) + s.angles_deg(n / 2));
  return s;
}

// Bjorck and Golub: the cosines of the principal angles are the singular values of Qa^T Qb, here
// W_a^T G_ab W_b. `cross_gram`: #s_a by #s_b inner products of the two subsets' examples.
AngleStatistics Angles(const SpanWeights& a, const SpanWeights& b, const Eigen::MatrixXd& cross_gram) {
  const Eigen::MatrixXd cross = a.weights.transpose() * cross_gram * b.weights;
  return Statistics(Eigen::BDCSVD<Eigen::MatrixXd>(cross).singularValues(), static_cast<int>(a.weights.cols()),
                    static_cast<int>(b.weights.cols()));
}

// var(R) / var(A) of section 2.5: A's examples centred on their mean, R their residuals after the
// orthogonal projection onto span(B) (the paper's sum over B's eigenvectors s_j of (e . s_j) / |s_j|^2 s_j).
// var(R) = |A_c|^2 - |Q_B^T A_c|^2 with Q_B^T A_c = W_B^T G_BA H_A. `gram_a`: A's Gram matrix,
// `cross_gram_ba`: #s_b by #s_a.
double ResidualRatio(const Eigen::MatrixXd& gram_a, const SpanWeights& b, const Eigen::MatrixXd& cross_gram_ba) {
  const Eigen::MatrixXd h = CentringMatrix(gram_a.rows());
  const double total = (h * gram_a * h).trace();
  if (total <= 0) return 0;
  const double explained = (b.weights.transpose() * cross_gram_ba * h).squaredNorm();
  return std::clamp(1 - explained / total, 0.0, 1.0);
}

std::vector<int> Iota(int n) {
  std::vector<int> v(n);
  for (int i = 0; i < n; ++i) v[i] = i;
  return v;
}

}  // namespace

AngleStatistics AnglesBetween(const Eigen::MatrixXd& basis_a, const Eigen::MatrixXd& basis_b) {
  if (basis_a.rows() != basis_b.rows()) {
    throw OptionsError("AnglesBetween: bases of " + std::to_string(basis_a.rows()) + " and " +
                       std::to_string(basis_b.rows()) + " coordinates");
  }
  if (basis_a.cols() == 0 || basis_b.cols() == 0) {
    throw OptionsError("AnglesBetween: a subspace of dimension 0 (all its examples are equal)");
  }
  // Bjorck and Golub: with orthonormal bases Qa, Qb, the cosines of the principal angles are the singular
  // values of Qa^T Qb (a k_a by k_b matrix, small).
  const Eigen::MatrixXd cross = Orthonormalised(basis_a).transpose() * Orthonormalised(basis_b);
  return Statistics(Eigen::BDCSVD<Eigen::MatrixXd>(cross).singularValues(), static_cast<int>(basis_a.cols()),
                    static_cast<int>(basis_b.cols()));
}

SubspaceAnalysis AnalyzeSubspaces(const Eigen::MatrixXd& expressions, const Eigen::MatrixXd& identities,
                                  const SubspaceAnalysisOptions& options) {
  if (expressions.rows() != identities.rows()) {
    throw OptionsError("AnalyzeSubspaces: expressions have " + std::to_string(expressions.rows()) +
                       " coordinates, identities " + std::to_string(identities.rows()));
  }
  if (expressions.cols() < 2) {
    throw OptionsError("AnalyzeSubspaces: needs >= 2 expression examples, got " + std::to_string(expressions.cols()));
  }
  if (!expressions.allFinite() || !identities.allFinite()) {
    throw OptionsError("AnalyzeSubspaces: the examples contain NaN or Inf");
  }
  SubspaceAnalysis out;
  out.num_coordinates = static_cast<int>(expressions.rows());
  out.num_expressions = static_cast<int>(expressions.cols());
  out.num_identities = static_cast<int>(identities.cols());
  out.control_indices = ControlSetIndices(out.num_identities, out.num_expressions, options);

  // Gram matrices of E and P, each centred on its mean first (a face vector is far from the origin:
  // centring before the products keeps the digits that the variation needs).
  const Eigen::MatrixXd e_centred = expressions.colwise() - expressions.rowwise().mean();
  Eigen::MatrixXd gram_pp;
  Eigen::MatrixXd gram_ep;
  {
    const Eigen::MatrixXd p_centred = identities.colwise() - identities.rowwise().mean();
    gram_pp = Eigen::MatrixXd::Zero(out.num_identities, out.num_identities);
    gram_pp.selfadjointView<Eigen::Lower>().rankUpdate(p_centred.transpose());
    gram_pp = Eigen::MatrixXd(gram_pp.selfadjointView<Eigen::Lower>());
    gram_ep = e_centred.transpose() * p_centred;
  }
  const Eigen::MatrixXd gram_ee = e_centred.transpose() * e_centred;
  const std::vector<int> all_identities = Iota(out.num_identities);

  // E = {S_i^E - u-bar} against P = {S_i^P - s-bar}, all identities: the comparison as the paper states it.
  const SpanWeights e = Span(gram_ee);
  const SpanWeights p = Span(gram_pp);
  out.expression_vs_identity = Angles(e, p, gram_ep);
  out.residual_ratio = ResidualRatio(gram_ee, p, gram_ep.transpose());

  // The control: the held-out identities C play the role of E. Both are centred on their own mean (E on
  // u-bar, C on its own average), and both are compared with the same identity subspace, that of the
  // identities outside C, so that the difference between the two figures is due to what the sets are,
  // not to which subspace they are measured against.
  std::vector<int> remaining;
  for (int i = 0, c = 0; i < out.num_identities; ++i) {
    if (c < static_cast<int>(out.control_indices.size()) && out.control_indices[c] == i) {
      ++c;
    } else {
      remaining.push_back(i);
    }
  }
  const std::vector<int>& control = out.control_indices;
  const SpanWeights rest = Span(SubGram(gram_pp, remaining, remaining));
  const SpanWeights c = Span(SubGram(gram_pp, control, control));
  const std::vector<int> all_expressions = Iota(out.num_expressions);
  const Eigen::MatrixXd gram_e_rest = SubGram(gram_ep, all_expressions, remaining);
  out.expression_vs_remaining = Angles(e, rest, gram_e_rest);
  out.control_vs_remaining = Angles(c, rest, SubGram(gram_pp, control, remaining));
  SpanWeights e_leading = e;  // Span orders the components by decreasing variance
  e_leading.weights = e.weights.leftCols(std::min(e.weights.cols(), c.weights.cols()));
  out.expression_leading_vs_remaining = Angles(e_leading, rest, gram_e_rest);
  out.residual_ratio_vs_remaining = ResidualRatio(gram_ee, rest, gram_e_rest.transpose());
  out.control_residual_ratio =
      ResidualRatio(SubGram(gram_pp, control, control), rest, SubGram(gram_pp, remaining, control));
  return out;
}

SubspaceAnalysis AnalyzeModelSubspaces(const ModelFile& model, const std::string& display_path,
                                       const SubspaceAnalysisOptions& options) {
  options.Check();
  const Eigen::MatrixXd expressions = ExpressionExamples(model, display_path);
  const Eigen::MatrixXd identities = IdentityShapes(model, display_path);
  const std::vector<std::string> labels = IdentityLabels(model);
  try {
    ControlSetIndices(static_cast<int>(identities.cols()), static_cast<int>(expressions.cols()), options);
  } catch (const OptionsError& e) {
    throw FormatError(display_path, "/reanimate/identityExamples", "enough identities for a control set", e.what());
  }
  if (expressions.cols() < 2) {
    throw FormatError(display_path, "/reanimate/expressionExamples", ">= 2 expression examples",
                      std::to_string(expressions.cols()));
  }
  SubspaceAnalysis out = AnalyzeSubspaces(expressions, identities, options);
  for (int i : out.control_indices) out.control_labels.push_back(labels[i]);
  return out;
}

nlohmann::json SubspaceAnalysis::ToJson() const {
  return {
      {"coordinates", num_coordinates},
      {"expressions", num_expressions},
      {"identities", num_identities},
      {"control_identities", control_indices},
      {"control_labels", control_labels},
      {"expression_vs_identity", expression_vs_identity.ToJson()},
      {"residual_ratio", residual_ratio},
      {"expression_vs_remaining", expression_vs_remaining.ToJson()},
      {"control_vs_remaining", control_vs_remaining.ToJson()},
      {"expression_leading_vs_remaining", expression_leading_vs_remaining.ToJson()},
      {"residual_ratio_vs_remaining", residual_ratio_vs_remaining},
      {"control_residual_ratio", control_residual_ratio},
      {"paper",
       {{"expression_vs_identity_deg", kPaperExpressionAngleDeg},
        {"control_deg", kPaperControlAngleDeg},
        {"residual_ratio", kPaperResidualRatio},
        {"control_residual_ratio", kPaperControlResidualRatio},
        {"note",
         "section 2.5 gives one angle per pair without saying which; assumed: largest_deg, the angle "
         "between subspaces as MATLAB's subspace() defines it"}}},
  };
}

// ------------------------------------------------------------------------------ quality curves

CompactnessCurve Compactness(const std::string& name, const Eigen::VectorXd& variance, double total_variance) {
  if (!variance.allFinite() || (variance.size() > 0 && variance.minCoeff() < 0)) {
    throw OptionsError("Compactness of " + name + ": variances must be finite and >= 0");
  }
  CompactnessCurve c;
  c.name = name;
  c.variance = variance;
  std::sort(c.variance.data(), c.variance.data() + c.variance.size(), std::greater<double>());
  c.total_variance = total_variance > 0 ? total_variance : c.variance.sum();
  c.explained = Eigen::VectorXd::Zero(c.variance.size() + 1);
  for (Eigen::Index k = 0; k < c.variance.size(); ++k) {
    c.explained(k + 1) = c.explained(k) + (c.total_variance > 0 ? c.variance(k) / c.total_variance : 0);
  }
  return c;
}

nlohmann::json CompactnessCurve::ToJson() const {
  return {{"name", name},
          {"total_variance", total_variance},
          {"variance", ToVector(variance)},
          {"explained_fraction", ToVector(explained)}};
}

void GeneralisationOptions::Check() const {
  const OptionChecker check("GeneralisationOptions");
  check.Require(max_held_out >= 0, "max_held_out", max_held_out, "must be >= 0 (0 = every example)");
  check.Require(max_curve_points == 0 || max_curve_points >= 2, "max_curve_points", max_curve_points,
                "must be 0 (every count) or >= 2");
  check.Require(vertex_block >= 1, "vertex_block", vertex_block, "must be >= 1");
}

namespace {

// The examples LeaveOneOut can use: >= 3 columns of 3 coordinates per vertex, all finite.
void CheckLeaveOneOutSamples(const std::string& name, const Eigen::MatrixXd& samples) {
  const Eigen::Index n = samples.cols();
  if (n < 3) throw OptionsError("LeaveOneOut of " + name + ": needs >= 3 examples, got " + std::to_string(n));
  if (samples.rows() == 0 || samples.rows() % 3 != 0) {
    throw OptionsError("LeaveOneOut of " + name + ": " + std::to_string(samples.rows()) +
                       " rows, expected 3 per vertex");
  }
  if (!samples.allFinite()) throw OptionsError("LeaveOneOut of " + name + ": the samples contain NaN or Inf");
}

}  // namespace

GeneralisationCurve LeaveOneOut(const std::string& name, const Eigen::MatrixXd& samples,
                                const GeneralisationOptions& options) {
  options.Check();
  CheckLeaveOneOutSamples(name, samples);
  const int n = static_cast<int>(samples.cols());
  GeneralisationCurve out;
  out.name = name;
  out.num_examples = n;
  const int num_vertices = static_cast<int>(samples.rows() / 3);
  out.num_vertices = num_vertices;
  out.held_out =
      options.max_held_out == 0 || options.max_held_out >= n ? Spread(n, n) : Spread(n, options.max_held_out);
  const int k_max = n - 2;  // n - 1 others span at most n - 2 dimensions about their mean
  if (options.max_curve_points == 0 || options.max_curve_points > k_max) {
    for (int k = 0; k <= k_max; ++k) out.components.push_back(k);
  } else {
    for (int j = 0; j < options.max_curve_points; ++j) {
      const int k = static_cast<int>(std::lround(static_cast<double>(j) * k_max / (options.max_curve_points - 1)));
      if (out.components.empty() || out.components.back() != k) out.components.push_back(k);
    }
  }
  const int num_k = static_cast<int>(out.components.size());

  // Everything about the residuals follows from the Gram matrix of the (globally centred) samples: for the
  // others O of held-out i (n' = n - 1), the centred Gram matrix H G_OO H (H = I - 1 1^T / n') has the
  // eigenpairs (mu_j, v_j) of their PCA (basis b_j = Y v_j / sqrt(mu_j), Y the others minus their mean m),
  // and the residual after k components, x_i - m - sum_{j<k} b_j (b_j . (x_i - m)), is a combination X c_k
  // of the samples with c_k[i] = 1, c_k[O] = -(1/n' + sum_{j<k} v_j y_j / sqrt(mu_j)), y_j = b_j . (x_i - m).
  // The Gram matrix in double; the full-space residuals (only summed into per-vertex distances) in float,
  // which halves the cost of their products: rounding of ~1e-7 of the centred coordinates (a few mm), so
  // ~1e-6 mm in the distances.
  Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(n, n);
  Eigen::MatrixXf centred;
  {
    const Eigen::MatrixXd centred_d = samples.colwise() - samples.rowwise().mean();
    gram.selfadjointView<Eigen::Lower>().rankUpdate(centred_d.transpose());
    centred = centred_d.cast<float>();
  }
  gram = Eigen::MatrixXd(gram.selfadjointView<Eigen::Lower>());

  std::vector<double> sum_mean(num_k, 0), sum_rms(num_k, 0), worst(num_k, 0);
  const int n_others = n - 1;
  for (int i : out.held_out) {
    std::vector<int> others;
    for (int j = 0; j < n; ++j) {
      if (j != i) others.push_back(j);
    }
    Eigen::MatrixXd g_oo(n_others, n_others);
    Eigen::VectorXd g_oi(n_others);
    for (int a = 0; a < n_others; ++a) {
      g_oi(a) = gram(others[a], i);
      for (int b = 0; b < n_others; ++b) g_oo(a, b) = gram(others[a], others[b]);
    }
    // H M H without forming H: subtract row and column means, add back the grand mean.
    const Eigen::VectorXd row_mean = g_oo.rowwise().mean();
    const double grand = row_mean.mean();
    Eigen::MatrixXd g_centred = g_oo;
    g_centred.colwise() -= row_mean;
    g_centred.rowwise() -= row_mean.transpose();
    g_centred.array() += grand;
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(g_centred);
    const Eigen::VectorXd mu = eig.eigenvalues().reverse();  // descending
    const Eigen::MatrixXd v = eig.eigenvectors().rowwise().reverse();
    // Numerically zero directions (duplicate or degenerate examples) are not components.
    int rank = 0;
    while (rank < std::min(k_max, static_cast<int>(mu.size())) && mu(rank) > 1e-10 * std::max(mu(0), 1e-300)) ++rank;
    // Y^T (x_i - m) = H (G_Oi - G_OO 1 / n').
    Eigen::VectorXd t = g_oi - row_mean;
    t.array() -= t.mean();
    Eigen::MatrixXd c = Eigen::MatrixXd::Zero(n, num_k);
    Eigen::VectorXd w = Eigen::VectorXd::Zero(n_others);
    int added = 0;
    for (int q = 0; q < num_k; ++q) {
      const int k = std::min(out.components[q], rank);
      for (; added < k; ++added) {
        const double y = v.col(added).dot(t) / std::sqrt(mu(added));
        w += v.col(added) * (y / std::sqrt(mu(added)));
      }
      c(i, q) = 1;
      for (int a = 0; a < n_others; ++a) c(others[a], q) = -(1.0 / n_others + w(a));
    }
    // |r_k|^2 = c_k^T G c_k: the RMS distance needs no full-space residual.
    const Eigen::VectorXd squared = (c.transpose() * gram * c).diagonal();
    // The mean per-vertex distance does: residuals of a block of vertices at a time.
    Eigen::VectorXd distance_sum = Eigen::VectorXd::Zero(num_k);
    const Eigen::MatrixXf c_float = c.cast<float>();
    for (int v0 = 0; v0 < num_vertices; v0 += options.vertex_block) {
      const int nb = std::min(options.vertex_block, num_vertices - v0);
      const Eigen::MatrixXf r = centred.middleRows(3 * static_cast<Eigen::Index>(v0), 3 * nb) * c_float;
      for (int q = 0; q < num_k; ++q) {
        distance_sum(q) +=
            Eigen::Map<const Eigen::Matrix3Xf>(r.col(q).data(), 3, nb).colwise().norm().cast<double>().sum();
      }
    }
    for (int q = 0; q < num_k; ++q) {
      const double mean_distance = distance_sum(q) / num_vertices;
      sum_mean[q] += mean_distance;
      sum_rms[q] += std::sqrt(std::max(0.0, squared(q)) / num_vertices);
      worst[q] = std::max(worst[q], mean_distance);
    }
    out.final_distance_mm.push_back(distance_sum(num_k - 1) / num_vertices);
  }
  const double h = static_cast<double>(out.held_out.size());
  for (int q = 0; q < num_k; ++q) {
    out.mean_distance_mm.push_back(sum_mean[q] / h);
    out.rms_distance_mm.push_back(sum_rms[q] / h);
  }
  out.worst_mean_distance_mm = worst;
  return out;
}

nlohmann::json GeneralisationCurve::ToJson() const {
  return {{"name", name},
          {"examples", num_examples},
          {"vertices", num_vertices},
          {"held_out", held_out},
          {"components", components},
          {"mean_distance_mm", mean_distance_mm},
          {"rms_distance_mm", rms_distance_mm},
          {"worst_mean_distance_mm", worst_mean_distance_mm},
          {"final_distance_mm", final_distance_mm},
          {"labels", labels}};
}

QualityAnalysis AnalyzeModelQuality(const ModelFile& model, const std::string& display_path,
                                    const QualityOptions& options) {
  options.Check();
  QualityAnalysis out;
  out.compactness.push_back(Compactness("identity shape", model.shape.variance.cast<double>()));
  out.compactness.push_back(Compactness("identity colour", model.color.variance.cast<double>()));
  if (model.expression)
    out.compactness.push_back(Compactness("expression shape", model.expression->variance.cast<double>()));
  const Eigen::MatrixXd identities = IdentityShapes(model, display_path);
  if (identities.cols() < 3) {
    throw FormatError(display_path, "/reanimate/identityExamples", ">= 3 identity examples for leave-one-out",
                      std::to_string(identities.cols()));
  }
  out.generalisation.push_back(LeaveOneOut("identity shape", identities, options.generalisation));
  const std::vector<std::string> identity_labels = IdentityLabels(model);
  for (int i : out.generalisation.back().held_out) out.generalisation.back().labels.push_back(identity_labels[i]);
  if (model.expression) {
    const Eigen::MatrixXd expressions = ExpressionExamples(model, display_path);
    if (expressions.cols() < 3) {
      throw FormatError(display_path, "/reanimate/expressionExamples", ">= 3 expression examples for leave-one-out",
                        std::to_string(expressions.cols()));
    }
    out.generalisation.push_back(LeaveOneOut("expression shape", expressions, options.generalisation));
    for (int i : out.generalisation.back().held_out) {
      out.generalisation.back().labels.push_back(model.extension->expression_examples[i].label);
    }
  }
  return out;
}

nlohmann::json QualityAnalysis::ToJson() const {
  nlohmann::json c = nlohmann::json::array(), g = nlohmann::json::array();
  for (const CompactnessCurve& curve : compactness) c.push_back(curve.ToJson());
  for (const GeneralisationCurve& curve : generalisation) g.push_back(curve.ToJson());
  return {{"compactness", c}, {"generalisation", g}};
}

void WriteQualityFigures(const QualityAnalysis& quality, const std::string& dir) {
  const std::filesystem::path base(dir);
  {
    std::vector<PlotSeries> series;
    for (const CompactnessCurve& c : quality.compactness) {
      PlotSeries s;
      s.label = c.name + " (" + std::to_string(c.variance.size()) + " components)";
      for (Eigen::Index k = 0; k < c.explained.size(); ++k) {
        s.x.push_back(static_cast<double>(k));
        s.y.push_back(100 * c.explained(k));
      }
      s.markers = c.explained.size() <= 60;
      series.push_back(s);
    }
    PlotOptions o;
    o.title = "Compactness: variance explained by the first k components";
    o.x_label = "number of components k";
    o.y_label = "variance explained (% of the model's total)";
    o.y_min = 0;
    o.y_max = 100;
    o.x_min = 0;
    o.integer_x_ticks = true;
    WriteLinePlot((base / "compactness.png").string(), series, o);
  }
  {
    std::vector<PlotSeries> series;
    const cv::Scalar colors[] = {{180, 119, 31}, {14, 127, 255}, {44, 160, 44}};
    const cv::Scalar light[] = {{230, 200, 160}, {150, 200, 255}, {160, 220, 160}};
    for (std::size_t j = 0; j < quality.generalisation.size(); ++j) {
      const GeneralisationCurve& g = quality.generalisation[j];
      PlotSeries mean, worst;
      mean.label = g.name + ": mean over " + std::to_string(g.held_out.size()) + " held out";
      worst.label = g.name + ": worst held-out example";
      mean.color_bgr = colors[j % 3];
      worst.color_bgr = light[j % 3];
      worst.markers = false;
      mean.markers = g.components.size() <= 60;
      for (std::size_t q = 0; q < g.components.size(); ++q) {
        mean.x.push_back(g.components[q]);
        worst.x.push_back(g.components[q]);
        mean.y.push_back(g.mean_distance_mm[q]);
        worst.y.push_back(g.worst_mean_distance_mm[q]);
      }
      series.push_back(worst);
      series.push_back(mean);
    }
    PlotOptions o;
    o.title = "Generalisation: leave-one-out reconstruction error";
    o.x_label = "number of components k (PCA of the other examples)";
    o.y_label = "mean per-vertex distance (mm)";
    o.y_min = 0;
    o.x_min = 0;
    o.integer_x_ticks = true;
    WriteLinePlot((base / "generalisation.png").string(), series, o);
  }
  WriteFileAtomically((base / "quality.json").string(), quality.ToJson().dump(2) + "\n");
}

}  // namespace mm
