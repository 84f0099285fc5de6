// What a built model is worth (seed paper section 2.5, and the compactness / generalisation figures 3DMM
// papers report):
//  - the subspace analysis of section 2.5: principal angles (Bjorck and Golub 1973, the paper's reference
//    4) between the span of the expression set E = {S_i^E - u-bar} and of the identity set
//    P = {S_i^P - s-bar}, the same for a control set of identities held out of P, and the residual
//    variance ratio var(R) / var(E) of the expressions' residuals R after projection onto the identity
//    subspace, with its control;
//  - quality curves: compactness (fraction of the variance the first k components explain) and
//    generalisation (leave-one-out: the error of reconstructing a held-out example with the first k
//    components of the PCA of the others, as mean per-vertex distance in mm).
// The sample sets are recovered from the model file: with all components kept, every example is exactly
// mean + basis * coefficients (eq. 5), and the file stores every example's coefficients (/reanimate).
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "formats/model_file.h"

namespace mm {

// ------------------------------------------------------------------------------ samples from a model

// The examples of a block: column i = mean + basis * coefficients[i] (#3N by #examples, in the block's
// units: mm for shape and expression, 0..1 for colour). Expression columns are displacements (offsets from
// the subject's neutral face), identity columns whole faces.
Eigen::MatrixXd BlockExamples(const PcaBlock& block, const std::vector<Eigen::VectorXf>& coefficients);

// The identity shapes S_i^P (#3N by #p, mm) / labels of `model`'s identity examples. Throws FormatError
// naming `display_path` and /reanimate/identityExamples when the file has none.
Eigen::MatrixXd IdentityShapes(const ModelFile& model, const std::string& display_path);
std::vector<std::string> IdentityLabels(const ModelFile& model);

// The expression examples S_i^E (#3N by #m, mm displacements). Throws FormatError naming `display_path` when
// the file has no /expression block or no expression examples.
Eigen::MatrixXd ExpressionExamples(const ModelFile& model, const std::string& display_path);

// ------------------------------------------------------------------------------ subspace analysis

struct SubspaceAnalysisOptions {
  // Identities held out of P as the control set (section 2.5's "control set of identity vectors").
  // 0 = automatic: as many as there are expressions, but at most max_control_fraction of the identities.
  // Range 0, or [2, identities - 2] (a set of c vectors spans c - 1 dimensions about its mean).
  int control_size = 0;
  // Automatic control size: largest fraction of the identities held out. Range (0, 0.5].
  double max_control_fraction = 0.25;
  void Check() const;  // throws OptionsError (formats/options.h)
};

// The control identities: `control_size` of them (resolved as above), spread evenly over the list (index
// floor((j + 1/2) p / c)), so the choice is deterministic and does not favour the start of the list.
// Ascending. Throws OptionsError when there are too few identities for a control set.
std::vector<int> ControlSetIndices(int num_identities, int num_expressions, const SubspaceAnalysisOptions& options);

// Principal angles between two subspaces, in degrees, with the figures a table shows.
struct AngleStatistics {
  int dim_a = 0, dim_b = 0;    // dimensions of the two subspaces
  Eigen::VectorXd angles_deg;  // min(dim_a, dim_b) angles, ascending, in [0, 90]
  double smallest_deg = 0, median_deg = 0, mean_deg = 0, largest_deg = 0;
  nlohmann::json ToJson() const;
};

// Angles between span(a) and span(b), both #D by #k with linearly independent, nearly orthonormal columns
// (PcaResult::basis; a float-stored basis). Agrees with PrincipalAngles of builder/analysis/subspace.h.
AngleStatistics AnglesBetween(const Eigen::MatrixXd& basis_a, const Eigen::MatrixXd& basis_b);

struct SubspaceAnalysis {
  int num_coordinates = 0;                  // 3N
  int num_expressions = 0;                  // m
  int num_identities = 0;                   // p
  std::vector<int> control_indices;         // into the identity list (ControlSetIndices)
  std::vector<std::string> control_labels;  // filled by AnalyzeModelSubspaces
  // Section 2.5 as the paper states it: E against P (all identities). The paper's 74 degrees; its 0.46.
  AngleStatistics expression_vs_identity;
  double residual_ratio = 0;  // var(R) / var(E), R = E minus its projection onto span(P)
  // The control: E and the control set C (centred on its own mean, as E is) each against the PCA of the
  // identities outside C, so both are measured against the same identity subspace. The paper's 45; 0.15.
  AngleStatistics expression_vs_remaining;
  AngleStatistics control_vs_remaining;
  // With fewer control dimensions than expression ones (few identities), the largest angle of E has more
  // angles to be the largest of: E's leading dim(C) principal components against P \ C compare like with
  // like. Equal to expression_vs_remaining when dim(C) >= dim(E).
  AngleStatistics expression_leading_vs_remaining;
  double residual_ratio_vs_remaining = 0;  // var(R) / var(E) against span(P \ C)
  double control_residual_ratio = 0;       // var(R_C) / var(C) against span(P \ C)
  nlohmann::json ToJson() const;           // also carries the paper's figures for comparison
};

// `expressions`: #D by #m expression examples S_i^E; `identities`: #D by #p identity examples S_i^P (the
// same #D coordinates). Needs m >= 2 and enough identities for the control set. Throws OptionsError.
SubspaceAnalysis AnalyzeSubspaces(const Eigen::MatrixXd& expressions, const Eigen::MatrixXd& identities,
                                  const SubspaceAnalysisOptions& options = {});

// The same on a model file's examples. Throws FormatError (missing expression block or examples, too few
// identities for a control set: item /reanimate/identityExamples) or OptionsError (bad options).
SubspaceAnalysis AnalyzeModelSubspaces(const ModelFile& model, const std::string& display_path,
                                       const SubspaceAnalysisOptions& options = {});

// The seed paper's figures (section 2.5), for tables and JSON.
inline constexpr double kPaperExpressionAngleDeg = 74;
inline constexpr double kPaperControlAngleDeg = 45;
inline constexpr double kPaperResidualRatio = 0.46;
inline constexpr double kPaperControlResidualRatio = 0.15;

// ------------------------------------------------------------------------------ quality curves

// Compactness: explained[k] = (sum of the k largest variances) / total, k = 0 .. #K.
struct CompactnessCurve {
  std::string name;           // e.g. "identity shape"
  Eigen::VectorXd variance;   // #K per-component variances, descending (block units squared)
  Eigen::VectorXd explained;  // #K + 1 fractions in [0, 1]; explained[0] = 0
  double total_variance = 0;  // the denominator
  nlohmann::json ToJson() const;
};
// `variance`: a block's pcaVariance (any order; sorted descending here). `total_variance` <= 0: the sum of
// `variance` (what a file keeps; a truncated model cannot know the variance it dropped).
CompactnessCurve Compactness(const std::string& name, const Eigen::VectorXd& variance, double total_variance = 0);

struct GeneralisationOptions {
  // Examples held out in turn, spread evenly over the list; 0 = every example (true leave-one-out).
  // Range >= 0. Fewer make the curve faster on large sets (the cost is linear in this number).
  int max_held_out = 0;
  // Component counts k at which the error is measured, evenly spread over 0 .. n-2 (always including both
  // ends); 0 = every count. Range 0 or >= 2. The cost is linear in it: 200 identities of 62 000 vertices
  // with 40 counts take ~50 s on one core (every count: ~5x longer). Sets of up to 41 examples get every count.
  int max_curve_points = 40;
  // Vertices per block when the residuals are formed in full space (memory: 3 * block * points doubles).
  // Range >= 1.
  int vertex_block = 4096;
  void Check() const;  // throws OptionsError (formats/options.h)
};

// Leave-one-out generalisation of one sample set.
struct GeneralisationCurve {
  std::string name;             // e.g. "identity shape"
  int num_examples = 0;         // n
  int num_vertices = 0;         // N (samples have 3N rows, x, y, z interleaved)
  std::vector<int> held_out;    // examples held out, in turn
  std::vector<int> components;  // k (0 = the others' mean only), ascending
  // Averages over the held-out examples of: the mean per-vertex distance |x_v - x'_v| (mm) between the
  // example and its reconstruction from the others' mean and first k components; the RMS per-vertex
  // distance (mm); and the largest mean per-vertex distance of one example.
  std::vector<double> mean_distance_mm, rms_distance_mm, worst_mean_distance_mm;
  // Per held-out example (same order as held_out): its mean per-vertex distance with the most components.
  std::vector<double> final_distance_mm;
  std::vector<std::string> labels;  // of the held-out examples, when known (AnalyzeModelQuality)
  nlohmann::json ToJson() const;
};

// `samples`: #3N by #n examples (mm), n >= 3. For each held-out example i: PCA of the other n - 1 (their
// mean and up to n - 2 components), then the orthogonal projection of x_i onto that affine subspace with
// the first k components. Computed exactly from the samples' Gram matrix (one eigenproblem of size n - 1 per
// held-out example); only the per-vertex distances need the full #3N residuals. Throws OptionsError.
GeneralisationCurve LeaveOneOut(const std::string& name, const Eigen::MatrixXd& samples,
                                const GeneralisationOptions& options = {});

struct QualityOptions {
  GeneralisationOptions generalisation;
  void Check() const { generalisation.Check(); }  // throws OptionsError (formats/options.h)
};

struct QualityAnalysis {
  std::vector<CompactnessCurve> compactness;        // identity shape, identity colour, [expression shape]
  std::vector<GeneralisationCurve> generalisation;  // identity shape, [expression shape]
  nlohmann::json ToJson() const;
};

// Compactness of every block of `model` and leave-one-out generalisation of its identity shapes and, when it
// has an expression block, of its expressions. Throws FormatError when the model has no identity examples
// or fewer than 3 (identity or expression) examples; OptionsError for bad options.
QualityAnalysis AnalyzeModelQuality(const ModelFile& model, const std::string& display_path,
                                    const QualityOptions& options = {});

// DIR/compactness.png, DIR/generalisation.png and DIR/quality.json (DIR must exist). Atomic writes.
void WriteQualityFigures(const QualityAnalysis& quality, const std::string& dir);

}  // namespace mm
