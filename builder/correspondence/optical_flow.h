// Dense correspondence between two cylindrical scans by multi-channel optical flow (seed paper section
// 2.3): a coarse-to-fine, gradient-based flow in the spirit of Bergen and Hingorani (the paper's
// reference 1), generalised from grey levels to the four channels r, R, G, B of a scan so that it
// minimises eq. (4) at every point (h, phi):
//   (r(h,phi) - r'(h',phi'))^2 + (R - R')^2 + (G - G')^2 + (B - B')^2,
// here with per-channel weights, because radius (mm) and colour (0..1) have different units.
// The azimuth phi is periodic; missing data (validity masks) gets no weight in the data term, and the
// flow there is filled in from its neighbourhood by the smoothness step, so holes neither attract nor
// block the flow.
// Each pyramid level runs the window model (local translation, Bergen-Hingorani) and then a variational
// refinement (Brox et al. 2004 style: eq. (4) under a Charbonnier penalty, edge-preserving smoothness
// whose links skip the reference's holes and pixels without a counterpart in the target), which is exact
// per pixel where the window model averages over 7 x 7 pixels and across the lips.
#pragma once

#include <string>
#include <vector>

#include "formats/scan.h"

namespace mm {

// Every field: what it means, its unit and its valid range (Check() enforces the ranges). Why the defaults
// are what they are, with the measurements behind them: docs/CORRESPONDENCE.md, "Why the defaults are what
// they are", under the field's name.
struct ScanFlowOptions {
  // Weight of the radius channel, per mm: a radius difference of 1/radius_weight mm costs as much as a
  // colour difference of 1/color_weight. Range (0, inf).
  float radius_weight = 0.1f;
  // Weight of each colour channel (R, G, B in 0..1), per unit of colour. Range (0, inf).
  float color_weight = 8.0f;
  // The radius channel enters the data term band-passed, as in Bergen and Hingorani's Laplacian pyramid:
  // minus its Gaussian-smoothed self with this standard deviation, pixels of each level. A head that moves
  // in depth changes r by a smooth offset that no (h, phi) displacement can explain; the band-pass keeps
  // the shape's structure and drops that offset. 0 = raw radius. Range >= 0.
  float radius_highpass_sigma_px = 6.0f;
  // Dimensionless factor by which the radius weight grows per pyramid level above the finest (level L:
  // radius_weight * factor^L): at coarse levels the shape carries the large motions of an opening jaw, where
  // the skin's colour has little structure; at the finest level colour locates the surface more precisely.
  // Range (0, inf).
  float radius_weight_level_factor = 3.0f;
  // A second pass over the coarse levels (all but the finest) with this radius_weight_level_factor instead
  // (dimensionless); 0 = off. The finest level then continues the pass whose remaining eq. (4) cost at level
  // 1, measured with the finest level's weights (factor^0), is lower; the alternative only when its cost is
  // below alternative_cost_ratio times the other's. Range >= 0.
  float alternative_radius_weight_level_factor = 1.0f;
  // Dimensionless ratio of the two passes' level-1 costs below which the alternative pass wins (1 = the lower
  // cost wins). Range (0, inf).
  float alternative_cost_ratio = 0.5f;
  // The same band-pass for the colour channels, standard deviation in pixels of each level (0 = raw colour).
  // Between different persons skin tones differ by smooth offsets that no displacement explains; within one
  // person the scanner's shading changes with the pose. Range >= 0.
  float color_highpass_sigma_px = 3.0f;
  // Gaussian smoothing (standard deviation, pixels of the finer level) before each 2 x 2 downsampling of the
  // pyramid; 0 = plain 2 x 2 averaging. Range >= 0.
  float pyramid_blur_sigma_px = 0.0f;
  // Number of pyramid levels; 0 = as many as keep the coarsest level >= min_level_size pixels. Range >= 0.
  int pyramid_levels = 0;
  // Smallest number of rows and of columns of a pyramid level, pixels (a level is only added while both
  // halves stay >= this). Range >= 4.
  int min_level_size = 24;
  // Gradient (warping) iterations per level of the window model. Range >= 0 (0 only with
  // variational_warps >= 1).
  int iterations_per_level = 6;
  // Half width of the window over which the local translation model is fitted (Bergen-Hingorani), pixels of
  // the level: the window is (2 r + 1)^2 pixels. Range >= 1.
  int window_radius = 3;
  // Tikhonov term added to the 2 x 2 normal equations, dimensionless: relative to the mean trace of the
  // structure tensor; keeps the update small where the images have no structure. Range >= 0.
  float regularization = 0.02f;
  // Standard deviation (pixels, at every level) of the confidence-weighted smoothing of the flow after each
  // window iteration: the smoothness term. Range >= 0 (0 = none).
  float smoothness_sigma = 2.0f;
  // Median filter of the flow after each iteration, side in pixels (0 = none): removes isolated outliers
  // without blurring motion boundaries (Sun, Roth and Black, "Secrets of optical flow", 2010). Range {0, 3, 5}.
  int median_filter_px = 5;
  // Largest update per window iteration, pixels of the current level. Range (0, inf).
  float max_step_px = 1.0f;

  // Window iterations and variational warps at the finest level (-1 = iterations_per_level and
  // variational_warps). Range >= -1; not both 0.
  int finest_level_iterations = -1;
  int finest_level_variational_warps = -1;

  // Image gradients by the five-point stencil (-1, 8, 0, -8, 1) / 12 where the data allows, else central
  // differences.
  bool five_point_gradient = false;

  // ---- variational refinement (after the window iterations of each level) ----
  // Warps per level of a variational refinement in the manner of Brox, Bruhn, Papenberg and Weickert
  // (ECCV 2004): eq. (4) linearised around the current flow, under a robust (Charbonnier) penalty, plus an
  // edge-preserving (Charbonnier) smoothness term on the flow gradient whose links never cross missing data
  // of the reference, solved by coupled 2 x 2 SOR. Unlike the window model it is exact per pixel, and
  // unlike the Gaussian smoothing above it does not average the flow of the upper and the lower lip across
  // the mouth. 0 = off. Range >= 0.
  int variational_warps = 3;
  // Relinearisations of the robust weights per warp (lagged nonlinearity), iterations. Range >= 1.
  int variational_lagged_iterations = 1;
  // SOR sweeps per relinearisation, iterations. Range >= 1.
  int variational_sor_iterations = 10;
  // Over-relaxation factor of SOR, dimensionless. Range (0, 2).
  float variational_sor_omega = 1.7f;
  // Dimensionless smoothness weight, relative to the level's mean squared image gradient (so it is
  // independent of the channel weights and of the level). Range (0, inf).
  float variational_smoothness = 1.0f;
  // Charbonnier scale of the data term, as a displacement in pixels of the level: a residual larger than the
  // image change that this many pixels of motion cause on average (sqrt of the mean squared gradient) is
  // down-weighted (~1/|residual|); below it the penalty is quadratic, i.e. eq. (4) itself. Range (0, inf).
  float variational_data_epsilon_px = 0.5f;
  // Charbonnier scale of the smoothness term, a flow gradient in pixels per pixel (dimensionless): larger
  // flow gradients, i.e. motion boundaries, are smoothed less. Range (0, inf).
  float variational_smoothness_epsilon = 0.1f;
  // Largest change of the flow per warp, pixels of the level: a safeguard where data and smoothness are
  // both weak. Range (0, inf).
  float variational_max_step_px = 4.0f;
  // Image-driven smoothness, a dimensionless factor: a link between neighbours is weighted by
  // exp(-|I_p - I_q|^2 / (factor * mean |I_p - I_q|^2)) over the reference's weighted channels, so the flow
  // can change across the reference's strong edges (teeth to lip, lip to skin). 0 = off. Range >= 0.
  float variational_edge_factor = 0.0f;
  // Occlusion handling: links of a pixel are also weighted by its robust data weight, so pixels without a
  // counterpart in the target (teeth of the reference in a closed mouth) neither pull nor get pulled by
  // their neighbours' flow as strongly.
  bool variational_occlusion = true;

  // ---- the mouth ----
  // Teeth: pixels with every colour channel above teeth_min_value (colour, 0..1) and green above
  // teeth_min_green_ratio (dimensionless) times red, within teeth_hole_distance_px (pixels of the scan) of
  // missing data (next to the mouth opening). A reference teeth pixel whose warped position shows no teeth
  // (the target's teeth fraction at that level, 0..1, below teeth_target_fraction) is occluded by the
  // target's lips: no data term (teeth_occlusion; also in the window model: teeth_window), links to its
  // neighbours cut as to a hole. teeth_bandpass: teeth are left out of the Gaussian the band-pass subtracts,
  // so the lips next to them keep the band-passed values they have next to a closed mouth. Ranges:
  // teeth_min_value, teeth_min_green_ratio, teeth_hole_distance_px >= 0; teeth_target_fraction [0, 1].
  bool teeth_occlusion = true;
  bool teeth_window = true;
  bool teeth_bandpass = true;
  float teeth_min_value = 0.45f;
  float teeth_min_green_ratio = 0.8f;
  int teeth_hole_distance_px = 4;
  float teeth_target_fraction = 0.25f;
  // Mouth-opening channel, a fifth data channel (not part of eq. (4) and of the reported costs): the support
  // (valid data and no teeth, 0/1) Gaussian-smoothed with opening_sigma_px (standard deviation,
  // full-resolution pixels), times opening_weight (dimensionless, like a weighted colour channel), so that
  // the edge of the lips against the opening matches the same edge on the target (the lips' colour has no
  // vertical structure). It applies only to reference pixels near the reference's opening (smoothed support
  // below opening_near_fraction, a fraction of 1) whose warped position is near the target's (opening_both),
  // so that a hole of one scan alone neither attracts nor blocks the flow. Ranges: opening_weight >= 0
  // (0 = off), opening_sigma_px (0, inf), opening_near_fraction (0, 1].
  float opening_weight = 2.0f;
  float opening_sigma_px = 1.5f;
  float opening_near_fraction = 0.999f;
  bool opening_both = true;
  // At the pyramid levels <= fine_smoothness_levels (0 = the finest only, -1 = none; range >= -1): the window
  // smoothing sigma fine_smoothness_sigma (pixels; < 0 = smoothness_sigma) and the variational smoothness
  // weight fine_variational_smoothness (dimensionless, as variational_smoothness; <= 0 = variational_smoothness)
  // instead of smoothness_sigma / variational_smoothness.
  int fine_smoothness_levels = 1;
  float fine_smoothness_sigma = 3.0f;
  float fine_variational_smoothness = 0.6f;

  // Where a given initial flow (ComputeScanFlow's `initial`) enters the pyramid: this level (0 = finest;
  // clamped to the coarsest), downsampled to it; the coarser levels are skipped. -1 = the coarsest level.
  // Range >= -1.
  int initial_flow_level = -1;

  // Settings for matching different persons (neutral identities to their reference): a much smoother flow
  // (window smoothing and variational smoothness), no second coarse pass, the same smoothness at the fine
  // levels.
  static ScanFlowOptions CrossSubject();

  // Throws OptionsError "ScanFlowOptions.field = value: rule" (formats/options.h).
  void Check() const;
  // Every field as "name=value" text (exact float digits): a key for results computed with these options.
  std::string Key() const;
};

// The mapping (h, phi) -> (h', phi') from the reference scan to the target, in pixels: reference pixel
// (row i, column j) corresponds to target position (i + d_row, j + d_col) (columns modulo width).
struct ScanFlow {
  int height = 0, width = 0;
  std::vector<float> d_row, d_col;  // #height*#width, pixels
  std::vector<float> confidence;    // #height*#width, >= 0 (0 where nothing constrained the flow locally)
};

struct ScanFlowStats {
  int levels = 0;
  double seconds = 0;
  double final_cost = 0;  // mean weighted eq. (4) over pixels valid in both, after warping
  // The radius_weight_level_factor the flow used (the options' or their alternative), and the two passes'
  // costs at level 1 with the finest level's weights (0 when only one pass ran).
  float radius_weight_level_factor = 0;
  double coarse_cost = 0, alternative_coarse_cost = 0;
};

// Computes the flow from `reference` to `target`. Both scans must have the same size. `initial` (optional,
// reference-sized) is a flow to start from (bootstrapping: the mapping a linear combination of matched scans
// gives), entering at options.initial_flow_level; without it the flow starts at zero on the coarsest level.
// Throws OptionsError for invalid options or mismatched scans.
ScanFlow ComputeScanFlow(const CylindricalScan& reference, const CylindricalScan& target,
                         const ScanFlowOptions& options = {}, ScanFlowStats* stats = nullptr,
                         const ScanFlow* initial = nullptr);

// Channel value of `scan` at a continuous pixel position (row, col), bilinear, periodic in col.
// Returns false when any of the four neighbours is missing (or row is outside the scan).
struct ScanSample {
  float radius_mm = 0, red = 0, green = 0, blue = 0;
};
bool SampleScan(const CylindricalScan& scan, float row, float col, ScanSample* sample);

// The 3D point (scanner frame, mm) that pixel position (row, col) with radius r sees (formats/scan.h).
void ScanPointMm(const CylindricalScan& scan, float row, float col, float radius_mm, float xyz[3]);

}  // namespace mm
