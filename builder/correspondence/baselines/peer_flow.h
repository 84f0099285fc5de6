// Peer optical flows for the correspondence of seed paper section 2.3: OpenCV's DIS flow (Kroeger et al.
// 2016) and Farneback's polynomial-expansion flow, run on one single-channel image of each scan. They are
// the baselines the multi-channel flow of builder/correspondence/optical_flow.h (eq. (4) over r, R, G, B) is measured
// against; both return the same ScanFlow, so the same measurement (tests/builder/correspondence) applies.
//
// The single-channel image of a scan is
//   I = luminance_weight * Y(R, G, B) + radius_weight_per_mm * bandpass(r),
// with Y the Rec. 709 luminance (0..1) and bandpass(r) the radius minus its mask-normalised Gaussian
// smoothing (mm), as ours does for the radius channel. Missing data is filled (push-pull interpolation from
// the valid neighbourhood) so that holes do not create edges; the image is then mapped to 0..255 with one
// contrast stretch shared by both scans (brightness constancy needs the same mapping), as 8-bit for DIS and
// float for Farneback. Both images are padded with wrap-around columns (phi is periodic) before OpenCV sees
// them, and the flow is cropped back.
#pragma once

#include <string>

#include "builder/correspondence/optical_flow.h"
#include "formats/scan.h"

namespace mm {

enum class PeerFlowMethod { kDis, kFarneback };

// The default settings are the best found on the synthetic scanner (reference "expressions/open-2",
// targets sil, aa, PP, open-4, width-1, ou, E; error = 3D distance to the true corresponding point over the
// face's skin, as in tests/builder/correspondence/synthetic_scans_test.cc). See peer_flow.cc for what was tried.
struct PeerFlowOptions {
  PeerFlowMethod method = PeerFlowMethod::kDis;

  // ---- the single-channel image ----
  // Weight of the colour luminance Y (0..1). Range >= 0; luminance_weight + radius_weight_per_mm > 0.
  float luminance_weight = 1.0f;
  // Weight of the band-passed radius, per mm (1 mm of band-passed radius counts as this much luminance).
  // Range >= 0.
  float radius_weight_per_mm = 0.005f;
  // Standard deviation (pixels) of the Gaussian subtracted from the radius for the band-pass. Range > 0.
  float radius_highpass_sigma_px = 6.0f;
  // Standard deviation (pixels) of a Gaussian pre-smoothing of the image (0 = none). Range [0, 10].
  float image_blur_sigma_px = 0.0f;
  // Contrast stretch: the stretch_percentile and (100 - stretch_percentile) percentiles of the valid pixels
  // of both images map to 0 and 255. Range [0, 25) percent.
  float stretch_percentile = 1.0f;
  // Wrap-around columns added on each side before the flow, then cropped. Range [0, width].
  int wrap_pad_px = 64;

  // ---- DIS (cv::DISOpticalFlow) ----
  // Preset the settings below start from: 0 = ultrafast, 1 = fast, 2 = medium (cv::DISOpticalFlow::PRESET_*).
  // Every field below overrides the preset's value. Range {0, 1, 2}.
  int dis_preset = 2;
  int dis_finest_scale = 0;                  // finest pyramid level used (0 = full resolution). Range [0, 10].
  int dis_patch_size = 8;                    // patch side, pixels. Range [3, 64].
  int dis_patch_stride = 2;                  // patch spacing, pixels. Range [1, dis_patch_size].
  int dis_gradient_descent_iterations = 25;  // per patch and level. Range [1, 1000].
  int dis_variational_iterations = 10;       // variational refinement iterations per level (0 = off). [0, 1000]
  float dis_variational_alpha = 20.0f;       // smoothness weight of the refinement. Range >= 0.
  float dis_variational_delta = 5.0f;        // colour-constancy weight. Range >= 0.
  float dis_variational_gamma = 0.0f;        // gradient-constancy weight. Range >= 0.
  bool dis_use_mean_normalization = true;    // patch means subtracted (robust to illumination changes)
  bool dis_use_spatial_propagation = true;   // propagate good patch flows to neighbours

  // ---- Farneback (cv::calcOpticalFlowFarneback) ----
  double farneback_pyr_scale = 0.5;   // image scale between pyramid levels. Range (0, 1).
  int farneback_levels = 5;           // pyramid levels including the full image (OpenCV's levels + 1). [1, 12]
  int farneback_winsize = 13;         // averaging window, pixels. Range [3, 101], odd.
  int farneback_iterations = 2;       // iterations per level. Range [1, 100].
  int farneback_poly_n = 7;           // neighbourhood of the polynomial expansion, pixels. {5, 7}.
  double farneback_poly_sigma = 1.5;  // Gaussian of the polynomial expansion, pixels. Range (0, 5].
  bool farneback_gaussian = true;     // Gaussian rather than box window (cv::OPTFLOW_FARNEBACK_GAUSSIAN)
  // Factor on the 0..255 float image Farneback sees. Its flow solve adds a fixed 1e-3 to the determinant of
  // the window-summed polynomial structure (quadratic in the image's curvature): on smooth skin at the
  // 0..255 scale that constant dominates and the flow stays at 0; a larger gain makes it negligible.
  // Range (0, 1e6].
  double farneback_gain = 100.0;

  // Method presets: the tuned settings of each method (the defaults, with `method` set).
  static PeerFlowOptions Dis();
  static PeerFlowOptions Farneback();

  // Throws OptionsError naming the field, its value and the violated rule.
  void Check() const;
};

// Computes the flow from `reference` to `target` (same size) with the peer method of `options`: reference
// pixel (i, j) maps to target (i + d_row, j + d_col), columns modulo width, as ComputeScanFlow. The flow's
// confidence is 1 at valid reference pixels and 0 elsewhere (the peers give no per-pixel confidence).
// `stats` (optional): levels used (Farneback; 0 for DIS, whose pyramid depth is internal), wall time, and as
// final_cost the mean squared difference of the two single-channel images (0..255 scale) after warping,
// over pixels valid in both -- not eq. (4), which the peers do not see.
// Throws OptionsError for invalid options or mismatched or too small scans.
ScanFlow ComputePeerFlow(const CylindricalScan& reference, const CylindricalScan& target,
                         const PeerFlowOptions& options = {}, ScanFlowStats* stats = nullptr);

}  // namespace mm
