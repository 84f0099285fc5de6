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

struct ScanFlowOptions {
  // Weight of the radius channel, per mm: a radius difference of 1/radius_weight mm costs as much as a
  // colour difference of 1/color_weight. Range (0, inf).
  float radius_weight = 0.1f;
  // Weight of each colour channel (R, G, B in 0..1). Range (0, inf).
  float color_weight = 8.0f;
  // The radius channel enters the data term band-passed, as in Bergen and Hingorani's Laplacian pyramid:
  // minus its Gaussian-smoothed self with this standard deviation (pixels of each level). A head that moves
  // in depth changes r by a smooth offset that no (h, phi) displacement can explain; the band-pass keeps
  // the shape's structure and drops that offset. 0 = raw radius. Range >= 0.
  float radius_highpass_sigma_px = 6.0f;
  // The radius weight grows by this factor per pyramid level above the finest (level L: radius_weight *
  // factor^L): at coarse levels the shape carries the large motions of an opening jaw, where the skin's
  // colour has little structure; at the finest level colour locates the surface more precisely. Range > 0.
  float radius_weight_level_factor = 3.0f;
  // A second pass over the coarse levels (all but the finest) with this radius_weight_level_factor instead;
  // 0 = off. The finest level then continues the pass whose remaining eq. (4) cost at level 1, measured with
  // the finest level's weights (factor^0), is lower; the alternative only when its cost is below
  // alternative_cost_ratio times the other's. The 3x boost is what catches the synthetic wide-open mouths,
  // but on real face shapes it carries the whole lower face 5-10 mm too far on wide jaw openings (ICT-FaceKit,
  // reference neutral, mean: jawOpen 0.6 3.09 mm, jawOpen + mouthClose 0.5 2.16 mm, smile 1.28 mm; factor 1:
  // 0.27, 0.06, 0.06 mm). There the factor-1 pass leaves 0.31-0.35 times the factor-3 cost at level 1; on the
  // 34 synthetic expressions (reference open-2) never below 0.70 times (open-8, where factor 1 is worse: 2.01
  // against 1.51 mm), on the synthetic and ICT identities (CrossSubject) 0.87-1.23 times. Measured, direct
  // flow: ICT six expressions 0.06-0.50 mm (jawOpen 0.3, funnel and pucker keep factor 3, ratios 0.61-0.77:
  // 0.50 / 0.31 / 0.19 mm against 0.15 / 0.15 / 0.06 mm with factor 1); the synthetic expressions (direct
  // flows 0.318 mm mean of means, worst open-8 1.51 mm; `mm-build correspond` 0.289 mm over the 35) and
  // identities unchanged; about 25 % more time per flow (the coarse levels twice). Choosing by the
  // final cost of two complete flows instead separates less well (synthetic ratios down to 0.64, width-4,
  // against 0.29-0.33 on the three ICT failures) and doubles the time. Range >= 0.
  float alternative_radius_weight_level_factor = 1.0f;
  // Range > 0. 1 = the lower cost at level 1 wins: that picks factor 1 on 9 of the 34 synthetic expressions
  // (0.351 mm mean of means, oh 0.37 -> 0.78 mm, open-8 1.51 -> 2.01 mm).
  float alternative_cost_ratio = 0.5f;
  // The same band-pass for the colour channels (0 = raw colour). Between different persons skin tones
  // differ by smooth offsets that no displacement explains; within one person the scanner's shading
  // changes with the pose. Range >= 0.
  float color_highpass_sigma_px = 3.0f;
  // Gaussian smoothing (pixels of the finer level) before each 2 x 2 downsampling of the pyramid; 0 = plain
  // 2 x 2 averaging. Measured on the synthetic expression scans (reference open-2): 0.8 helps the direct
  // flow on wide-open mouths (aa 1.65 -> 0.97 mm, batch 3 0.91 -> 0.81 mm) but makes batch 1 (0.27 ->
  // 0.29 mm) and the bootstrapped matches (batch 3 0.79 -> 0.90 mm) worse, and all 35 scans through
  // `mm-build correspond` 0.44 -> 0.50 mm; so it is off by default. Range >= 0.
  float pyramid_blur_sigma_px = 0.0f;
  // Number of pyramid levels; 0 = as many as keep the coarsest level >= min_level_size pixels. Range >= 0.
  int pyramid_levels = 0;
  int min_level_size = 24;
  // Gradient (warping) iterations per level of the window model. Range >= 0 (0 only with
  // variational_warps >= 1).
  int iterations_per_level = 6;
  // Half width of the window over which the local translation model is fitted (Bergen-Hingorani). >= 1.
  int window_radius = 3;
  // Tikhonov term added to the 2x2 normal equations, relative to the mean structure tensor; keeps the
  // update small where the images have no structure. Range >= 0.
  float regularization = 0.02f;
  // Standard deviation (pixels, at every level) of the confidence-weighted smoothing of the flow after each
  // iteration: the smoothness term. Range >= 0 (0 = none).
  float smoothness_sigma = 2.0f;
  // Median filter of the flow after each iteration (3 or 5 pixels; 0 = none): removes isolated outliers
  // without blurring motion boundaries (Sun, Roth and Black, "Secrets of optical flow", 2010). On the
  // synthetic scans (reference open-2; sil, aa, PP, E, ou) 5 lowered the mean error by 4 to 11 %.
  int median_filter_px = 5;
  // Largest update per iteration, pixels of the current level.
  float max_step_px = 1.0f;

  // Window iterations and variational warps at the finest level (-1 = iterations_per_level and
  // variational_warps): the finest level costs three times all coarser ones together. Range >= -1.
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
  // Relinearisations of the robust weights per warp (lagged nonlinearity). Range >= 1.
  int variational_lagged_iterations = 1;
  // SOR sweeps per relinearisation. Range >= 1.
  int variational_sor_iterations = 10;
  // Over-relaxation factor of SOR. Range (0, 2).
  float variational_sor_omega = 1.7f;
  // Smoothness weight relative to the level's mean squared image gradient (so it is independent of the
  // channel weights and of the level). Range > 0.
  float variational_smoothness = 1.0f;
  // Charbonnier scale of the data term, as a displacement: a residual larger than the image change that
  // this many pixels of motion cause on average (sqrt of the mean squared gradient) is down-weighted
  // (~1/|residual|); below it the penalty is quadratic, i.e. eq. (4) itself. Range > 0.
  float variational_data_epsilon_px = 0.5f;
  // Charbonnier scale of the smoothness term (flow gradient, pixels per pixel): larger flow gradients,
  // i.e. motion boundaries, are smoothed less. Range > 0.
  float variational_smoothness_epsilon = 0.1f;
  // Largest change of the flow per warp, pixels of the level: a safeguard where data and smoothness are
  // both weak (it keeps a diverging match within reach, e.g. raw colour between persons: 185 px -> 31 px
  // endpoint error); 4 px leaves the scans' matches unchanged, 1-2 px made them worse. Range > 0.
  float variational_max_step_px = 4.0f;
  // Image-driven smoothness: a link between neighbours is weighted by exp(-|I_p - I_q|^2 / (factor * mean
  // |I_p - I_q|^2)) over the reference's weighted channels, so the flow can change across the reference's
  // strong edges (teeth to lip, lip to skin). 0 = off. Range >= 0.
  float variational_edge_factor = 0.0f;
  // Occlusion handling: links of a pixel are also weighted by its robust data weight, so pixels without a
  // counterpart in the target (teeth of the reference in a closed mouth) neither pull nor get pulled by
  // their neighbours' flow as strongly.
  bool variational_occlusion = true;
  // ---- the mouth (reference open-2 -> sil: 0.228 -> 0.203 mm, DIS 0.207; 34 expressions 0.318 -> 0.309 mm
  // mean of means, worst open-8 1.51 -> 1.39 mm; peers' tuning set 0.317 -> 0.314 mm) ----
  // Teeth: pixels with every colour channel above teeth_min_value and green above teeth_min_green_ratio times
  // red, within teeth_hole_distance_px of missing data (next to the mouth opening). A reference teeth pixel
  // whose warped position shows no teeth (the target's teeth fraction at that level below
  // teeth_target_fraction) is occluded by the target's lips: no data term (teeth_occlusion; also in the window
  // model: teeth_window), links to its neighbours cut as to a hole. teeth_bandpass: teeth are left out of the
  // Gaussian the band-pass subtracts, so the lips next to them keep the band-passed values they have next to a
  // closed mouth. Without the band-pass part sil is 0.231 mm.
  bool teeth_occlusion = true;
  bool teeth_window = true;
  bool teeth_bandpass = true;
  float teeth_min_value = 0.45f;
  float teeth_min_green_ratio = 0.8f;
  int teeth_hole_distance_px = 4;
  float teeth_target_fraction = 0.25f;
  // Mouth-opening channel, a fifth data channel (not part of eq. (4) and of the reported costs): the support
  // (valid data and no teeth) Gaussian-smoothed with opening_sigma_px (full-resolution pixels), times
  // opening_weight, so that the edge of the lips against the opening matches the same edge on the target
  // (the lips' colour has no vertical structure). It applies only to reference pixels near the reference's
  // opening (smoothed support below opening_near_fraction) whose warped position is near the target's
  // (opening_both), so that a hole of one scan alone neither attracts nor blocks the flow
  // (HolesNeitherAttractNorBlockTheFlow: 0.106 px around the holes; reference-side test only: 0.22 px).
  // 0 = off. Range >= 0.
  float opening_weight = 2.0f;
  float opening_sigma_px = 1.5f;
  float opening_near_fraction = 0.999f;
  bool opening_both = true;
  // At the levels <= fine_smoothness_levels (0 = the finest only, -1 = none): the window smoothing sigma and
  // the variational smoothness weight instead of smoothness_sigma / variational_smoothness (< 0 = same).
  // Smoother at all levels loses the wide-open mouths (open-7 0.77 -> 1.62 mm, open-8 1.51 -> 2.31 mm).
  int fine_smoothness_levels = 1;
  float fine_smoothness_sigma = 3.0f;
  float fine_variational_smoothness = 0.6f;

  // Where a given initial flow (ComputeScanFlow's `initial`) enters the pyramid: this level (0 = finest;
  // clamped to the coarsest), downsampled to it; the coarser levels are skipped. -1 = the coarsest level.
  // Range >= -1.
  int initial_flow_level = -1;

  // Settings for matching different persons (neutral identities to their reference): a much smoother flow
  // (window smoothing and variational smoothness). On the synthetic identities (reference id-000, the nine
  // others) 1.53 mm mean, against 2.36 mm with the defaults.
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
  std::vector<float> d_row, d_col;   // #height*#width, pixels
  std::vector<float> confidence;     // #height*#width, >= 0 (0 where nothing constrained the flow locally)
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
