// Dense correspondence of scans to the reference (seed paper section 2.3): direct matching by the
// multi-channel optical flow, and bootstrapping, which replaces the paper's interactive adjustment: for a
// scan far from the reference, the closest linear combination of the already matched scans (coefficients
// and a rigid pose) is rendered as a cylindrical image, a fast flow from that approximation to the scan
// refines the combination, and a last flow from the reference scan, started where the combination puts
// each vertex, completes the match (BootstrapOptions::last_round_from_reference).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "builder/optical_flow.h"
#include "builder/pca.h"
#include "builder/procrustes.h"
#include "builder/reference_mesh.h"
#include "formats/scan.h"

namespace mm {

// The result of matching one scan: its shape and texture vectors in the reference's vertex order.
struct ScanMatch {
  FaceVectors vectors;         // S_i, T_i (eqs. 2, 3), scan frame
  Eigen::Matrix2Xf scan_pixel; // 2 by #N: (row, col) on the scan that each reference vertex maps to
  ScanFlow flow;               // the final flow (reference pixels, or approximation pixels when bootstrapped)
  ScanFlowStats flow_stats;
  std::string method;          // "mm-flow" (direct) or "bootstrap"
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

struct BootstrapOptions {
  // Rounds of (approximation, flow to the scan, refit of coefficients and pose); the last round's flow is
  // the match. Range >= 1. Measured on the synthetic expressions (reference open-2, batch 3 of `mm-build
  // correspond`): 2 rounds 0.458 mm, 3 rounds 0.455 mm, 4 rounds 0.458 mm; 2 cost one flow less.
  int rounds = 2;
  // Weight of the prior on the coefficients: minimises |S(alpha) - X|^2 + prior * sum (alpha_i/sigma_i)^2
  // with X the points the flow found, in mm^2. Range >= 0.
  double shape_prior_mm2 = 50.0;
  double color_prior = 0.05;
  ScanFlowOptions flow;
  // Rounds before the last only refit the coefficients and pose, which needs the flow's points to a
  // millimetre, not its finest detail: they run `flow` without the variational refinement at the finest
  // level (finest_level_variational_warps = 0, one window iteration there), which costs a third of the
  // whole flow (batch 3 as below: 0.460 mm with one window iteration or two), and without the second
  // coarse pass (ScanFlowOptions::alternative_radius_weight_level_factor; batch 3 unchanged, 0.463 mm, the
  // flow 370 -> 208 ms). The last round runs `flow` as given.
  bool fast_early_rounds = true;
  // The last round's flow runs from the reference scan itself, started where the approximation puts every
  // vertex (ScanFlowOptions::initial_flow_level below), rather than from the rendered approximation: the
  // reference's texture is sharper than the approximation's per-vertex colours, and the match needs no
  // composition of two mappings. Batch 3 of the synthetic expressions: 0.458 mm against 0.520 mm from the
  // rendered approximation (the direct flow: 0.504 mm). Earlier rounds flow from the rendered
  // approximation (section 2.3), whose geometry is what the coefficients are fitted to.
  bool last_round_from_reference = true;
  // The pyramid level at which that last flow starts from the approximation's mapping (0 = finest): the
  // levels above it, where the direct flow goes wrong on far scans, are skipped. Batch 3 as above: level 2
  // 0.455 mm, level 1 0.454 mm, level 0 0.483 mm, the coarsest (6) 0.505 mm (the coarse levels lose the
  // start). Range >= 0.
  int last_round_start_level = 2;
  // Window iterations of that last flow at the finest level (-1 = flow.finest_level_iterations): started
  // near the answer it needs fewer than the 6 of a direct flow. Batch 3 as above: 6 0.459 mm, 4 0.460 mm,
  // 3 0.465 mm, 2 0.470 mm. Range >= -1.
  int last_round_finest_iterations = 4;
  bool Check(std::string* error) const;
  // Every field, the flow's too, as text (ScanFlowOptions::Key).
  std::string Key() const;
};

struct BootstrapStats {
  int rounds = 0;                 // rounds run (fewer than asked when too few vertices were measured)
  Eigen::VectorXd shape_coefficients, color_coefficients;
  SimilarityTransform pose;       // approximation frame -> scan frame
  std::vector<double> fit_rms_mm; // per round: RMS of |S(alpha) - X| over measured vertices
  // Wall seconds per round of: the approximation (rendering, or the initial flow of the last round from the
  // reference), the flow, and the sampling plus refit.
  std::vector<double> approximation_seconds, flow_seconds, fit_seconds;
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
