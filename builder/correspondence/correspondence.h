// Dense correspondence of scans to the reference (seed paper section 2.3): direct matching by the
// multi-channel optical flow, and bootstrapping, which replaces the paper's interactive adjustment: for a
// scan far from the reference, the closest linear combination of the already matched scans (coefficients
// and a rigid pose) is fitted to the scan image by eq. (4) (FitCombinationToScan), and a flow from the
// reference scan, started where the combination puts each vertex, completes the match
// (BootstrapOptions::last_round_from_reference; for another person, from the rendered combination).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "builder/core/pca.h"
#include "builder/core/procrustes.h"
#include "builder/correspondence/optical_flow.h"
#include "builder/correspondence/reference_mesh.h"
#include "formats/scan.h"

namespace mm {

// The result of matching one scan: its shape and texture vectors in the reference's vertex order.
struct ScanMatch {
  FaceVectors vectors;          // S_i, T_i (eqs. 2, 3), scan frame
  Eigen::Matrix2Xf scan_pixel;  // 2 by #N: (row, col) on the scan that each reference vertex maps to
  ScanFlow flow;                // the final flow (reference pixels, or approximation pixels when bootstrapped)
  ScanFlowStats flow_stats;
  std::string method;  // "mm-flow" (direct) or "bootstrap"
  double seconds = 0;
};

// Direct matching: the flow from the reference scan to `scan`, sampled at the reference vertices.
ScanMatch MatchDirect(const ReferenceMesh& mesh, const CylindricalScan& reference, const CylindricalScan& scan,
                      const ScanFlowOptions& flow_options = {});

// The linear space of the matched scans so far (section 2.3: "PCA on batch 1 gives a linear space").
struct LinearFaceSpace {
  PcaResult shape;  // over S_i (#3N)
  PcaResult color;  // over T_i (#3N)
};
// Needs >= 2 matches. Shapes are first rigidly aligned to the first one (absolute orientation) so that head
// motion between scans does not become a principal component.
LinearFaceSpace BuildLinearSpace(const std::vector<const FaceVectors*>& matches);

// The closest linear combination to a scan, found by analysis-by-synthesis (section 2.3: it replaces the
// paper's interactive adjustment of the coefficients): shape and colour coefficients and a rigid pose that
// minimise the difference of eq. (4) between the combination and the scan, on the scan's own cylinder.
// Every (sampled) reference vertex k sits at x_k = R (mean_k + B_k alpha) + t; the scan pixel (h, phi) it
// projects to gives the residuals r_scan(h, phi) - rho(x_k) (mm, rho = distance from the axis) and
// T_k(beta) - (R, G, B)_scan(h, phi), under Huber penalties (occlusions, the mouth, a person's own skin
// detail), plus the PCA prior of the point fit below. Gauss-Newton, the first half of the iterations on
// scan images blurred by `coarse_blur_px` (a wider basin), the rest on the scan itself.
struct ImageFitOptions {
  int iterations = 10;  // Gauss-Newton iterations (0 = no image fit). Range >= 0.
  // Weight of a squared colour difference (linear RGB, 0..1) against a squared radius difference, mm^2 per
  // squared colour unit: 100 weighs a colour difference of 0.1 like 1 mm of radius. Range >= 0.
  double color_weight = 100.0;
  double radius_huber_mm = 2.0;  // Huber threshold of the radius residual, mm. Range > 0.
  double color_huber = 0.1;      // Huber threshold of each colour residual, colour units (0..1). Range > 0.
  double coarse_blur_px = 2.0;   // Gaussian sigma of the first half's scan images, pixels. Range >= 0.
  // Every vertex_step-th vertex of the reference grid in rows and in columns takes part (each one stands
  // for vertex_step^2 vertices in the balance against the prior), in mesh vertices. Range >= 1.
  int vertex_step = 2;
  void Check() const;  // throws OptionsError "ImageFitOptions.field = value: rule" (formats/options.h)
  std::string Key() const;
};

struct ImageFitStats {
  int vertices = 0;          // vertices with a residual in the last iteration
  double radius_rms_mm = 0;  // RMS radius residual of the last iteration (before its step)
  double seconds = 0;
};

// Refines `shape_coefficients`, `color_coefficients` (sizes of the space's bases) and `pose` (combination
// frame -> scan frame) from their given values. `shape_prior_mm2` and `color_prior` weigh sum (alpha_i /
// sigma_i)^2 and sum (beta_i / sigma_i)^2 (BootstrapOptions). Throws OptionsError for invalid options or
// sizes.
void FitCombinationToScan(const ReferenceMesh& mesh, const LinearFaceSpace& space, const CylindricalScan& scan,
                          const ImageFitOptions& options, double shape_prior_mm2, double color_prior,
                          Eigen::VectorXd* shape_coefficients, Eigen::VectorXd* color_coefficients,
                          SimilarityTransform* pose, ImageFitStats* stats = nullptr);

// Every field: what it means, its unit and its valid range; why the defaults are what they are:
// docs/CORRESPONDENCE.md, "Why the defaults are what they are".
struct BootstrapOptions {
  // Rounds of (approximation, flow to the scan, refit of coefficients and pose); the last round's flow is
  // the match. Range >= 1.
  int rounds = 1;
  // Before each round's flow, the combination is fitted to the scan image itself (FitCombinationToScan;
  // iterations = 0: only the refit to the flow's points between rounds).
  ImageFitOptions image_fit;
  // Weight of the prior on the shape coefficients, mm^2: minimises |S(alpha) - X|^2 + prior * sum
  // (alpha_i/sigma_i)^2 with X the points the flow found (mm). Range >= 0.
  double shape_prior_mm2 = 50.0;
  // The same for the colour coefficients: a weight on sum (beta_i/sigma_i)^2, in squared colour units (0..1
  // scale) against the colour differences of the refit to the flow's points (FitCombinationToScan adds it to
  // its normal equations as given, beside shape_prior_mm2). Range >= 0.
  double color_prior = 0.05;
  ScanFlowOptions flow;  // the flows of every round (the last one's as given; see fast_early_rounds)
  // Rounds before the last only refit the coefficients and pose, which needs the flow's points to a
  // millimetre, not its finest detail: they run `flow` without the variational refinement at the finest
  // level (finest_level_variational_warps = 0, one window iteration there) and without the second coarse
  // pass (ScanFlowOptions::alternative_radius_weight_level_factor). The last round runs `flow` as given.
  bool fast_early_rounds = true;
  // The last round's flow runs from the reference scan itself, started where the approximation puts every
  // vertex (ScanFlowOptions::initial_flow_level below), rather than from the rendered approximation: the
  // reference's texture is sharper than the approximation's per-vertex colours, and the match needs no
  // composition of two mappings. Earlier rounds flow from the rendered approximation (section 2.3), whose
  // geometry is what the coefficients are fitted to.
  bool last_round_from_reference = true;
  // The pyramid level (levels, 0 = finest) at which that last flow starts from the approximation's mapping:
  // the levels above it, where the direct flow goes wrong on far scans, are skipped. Range >= 0.
  int last_round_start_level = 2;
  // Window iterations of that last flow at the finest level (-1 = flow.finest_level_iterations): started
  // near the answer it needs fewer than a direct flow. Range >= -1.
  int last_round_finest_iterations = 4;
  // Throws OptionsError "BootstrapOptions.field = value: rule" (image_fit's and flow's rules nested).
  void Check() const;
  // Every field, the flow's too, as text (ScanFlowOptions::Key).
  std::string Key() const;
  // For scans of another person than the reference's: ScanFlowOptions::CrossSubject(), and the last flow
  // runs from the rendered approximation (from the reference, the smooth cross-subject flow's coarse levels
  // leave the fitted start).
  static BootstrapOptions CrossSubject();
};

struct BootstrapStats {
  int rounds = 0;  // rounds run (fewer than asked when too few vertices were measured)
  Eigen::VectorXd shape_coefficients, color_coefficients;
  SimilarityTransform pose;        // approximation frame -> scan frame
  std::vector<double> fit_rms_mm;  // per round: RMS of |S(alpha) - X| over measured vertices
  // Wall seconds per round of: the approximation (rendering, or the initial flow of the last round from the
  // reference), the flow, and the sampling plus refit.
  std::vector<double> approximation_seconds, flow_seconds, fit_seconds;
  std::vector<ImageFitStats> image_fits;  // per round, when BootstrapOptions::image_fit runs
};

// Matches `scan` through the closest linear combination of `space` (in the reference scan's cylindrical
// frame: same rows, columns, steps and axis as `scan`). `mesh` is on `reference`, the scan the space's
// matches were made from.
ScanMatch MatchBootstrapped(const ReferenceMesh& mesh, const CylindricalScan& reference, const LinearFaceSpace& space,
                            const CylindricalScan& scan, const BootstrapOptions& options = {},
                            BootstrapStats* stats = nullptr);

// A face instance (#3N positions, #3N colours) with the reference triangles, scanned as the cylindrical
// image the flow compares with a scan (no noise, no missing-data simulation beyond what the geometry hides).
CylindricalScan RenderCylindrical(const ReferenceMesh& mesh, const Eigen::VectorXf& shape_mm,
                                  const Eigen::VectorXf& color, const CylindricalScan& like);

}  // namespace mm
