#include "builder/correspondence/optical_flow.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <vector>

#include "formats/error.h"
#include "formats/options.h"

namespace mm {

ScanFlowOptions ScanFlowOptions::CrossSubject() {
  ScanFlowOptions options;
  options.color_highpass_sigma_px = 3.0f;
  options.smoothness_sigma = 6.0f;
  // Person-specific detail (moles, pores) has no counterpart on another face: a much stronger and nearly
  // quadratic smoothness interpolates between the shared features (measured on identities 001-009 to
  // id-000: 1.69 -> 1.53 mm mean).
  options.variational_smoothness = 30.0f;
  options.variational_smoothness_epsilon = 1.0f;
  // The second coarse pass with the alternative radius factor never won on the identities (synthetic and
  // ICT-FaceKit: level-1 cost ratios 0.87-1.23); it would cost a quarter more time.
  options.alternative_radius_weight_level_factor = 0;
  // Keep the much smoother flow above at the fine levels too (the same-person fine-level settings would
  // replace it: ICT-FaceKit random identities with their own skin 2.41 -> 3.04 mm).
  options.fine_smoothness_levels = -1;
  return options;
}

std::string ScanFlowOptions::Key() const {
  std::ostringstream out;
  out.precision(9);
  out << "radius_weight=" << radius_weight << ";";
  out << "color_weight=" << color_weight << ";";
  out << "radius_highpass_sigma_px=" << radius_highpass_sigma_px << ";";
  out << "radius_weight_level_factor=" << radius_weight_level_factor << ";";
  out << "alternative_radius_weight_level_factor=" << alternative_radius_weight_level_factor << ";";
  out << "alternative_cost_ratio=" << alternative_cost_ratio << ";";
  out << "color_highpass_sigma_px=" << color_highpass_sigma_px << ";";
  out << "pyramid_blur_sigma_px=" << pyramid_blur_sigma_px << ";";
  out << "pyramid_levels=" << pyramid_levels << ";";
  out << "min_level_size=" << min_level_size << ";";
  out << "iterations_per_level=" << iterations_per_level << ";";
  out << "window_radius=" << window_radius << ";";
  out << "regularization=" << regularization << ";";
  out << "smoothness_sigma=" << smoothness_sigma << ";";
  out << "median_filter_px=" << median_filter_px << ";";
  out << "max_step_px=" << max_step_px << ";";
  out << "finest_level_iterations=" << finest_level_iterations << ";";
  out << "finest_level_variational_warps=" << finest_level_variational_warps << ";";
  out << "five_point_gradient=" << five_point_gradient << ";";
  out << "variational_warps=" << variational_warps << ";";
  out << "variational_lagged_iterations=" << variational_lagged_iterations << ";";
  out << "variational_sor_iterations=" << variational_sor_iterations << ";";
  out << "variational_sor_omega=" << variational_sor_omega << ";";
  out << "variational_smoothness=" << variational_smoothness << ";";
  out << "variational_data_epsilon_px=" << variational_data_epsilon_px << ";";
  out << "variational_smoothness_epsilon=" << variational_smoothness_epsilon << ";";
  out << "variational_max_step_px=" << variational_max_step_px << ";";
  out << "variational_edge_factor=" << variational_edge_factor << ";";
  out << "variational_occlusion=" << variational_occlusion << ";";
  out << "initial_flow_level=" << initial_flow_level << ";";
  out << "teeth_occlusion=" << teeth_occlusion << ";";
  out << "teeth_window=" << teeth_window << ";";
  out << "teeth_bandpass=" << teeth_bandpass << ";";
  out << "teeth_min_value=" << teeth_min_value << ";";
  out << "teeth_min_green_ratio=" << teeth_min_green_ratio << ";";
  out << "teeth_hole_distance_px=" << teeth_hole_distance_px << ";";
  out << "teeth_target_fraction=" << teeth_target_fraction << ";";
  out << "opening_weight=" << opening_weight << ";";
  out << "opening_sigma_px=" << opening_sigma_px << ";";
  out << "opening_near_fraction=" << opening_near_fraction << ";";
  out << "opening_both=" << opening_both << ";";
  out << "fine_smoothness_levels=" << fine_smoothness_levels << ";";
  out << "fine_smoothness_sigma=" << fine_smoothness_sigma << ";";
  out << "fine_variational_smoothness=" << fine_variational_smoothness << ";";
  return out.str();
}

void ScanFlowOptions::Check() const {
  const OptionChecker check("ScanFlowOptions");
  check.Require(radius_weight > 0 && std::isfinite(radius_weight), "radius_weight", radius_weight,
                "must be finite and > 0");
  check.Require(color_weight > 0 && std::isfinite(color_weight), "color_weight", color_weight,
                "must be finite and > 0");
  check.Require(radius_weight_level_factor > 0 && std::isfinite(radius_weight_level_factor),
                "radius_weight_level_factor", radius_weight_level_factor, "must be finite and > 0");
  check.Require(alternative_radius_weight_level_factor >= 0 && std::isfinite(alternative_radius_weight_level_factor),
                "alternative_radius_weight_level_factor", alternative_radius_weight_level_factor,
                "must be finite and >= 0");
  check.Require(alternative_cost_ratio > 0 && std::isfinite(alternative_cost_ratio), "alternative_cost_ratio",
                alternative_cost_ratio, "must be finite and > 0");
  check.Require(pyramid_levels >= 0, "pyramid_levels", pyramid_levels, "must be >= 0");
  check.Require(teeth_min_value >= 0, "teeth_min_value", teeth_min_value, "must be >= 0");
  check.Require(teeth_min_green_ratio >= 0, "teeth_min_green_ratio", teeth_min_green_ratio, "must be >= 0");
  check.Require(teeth_target_fraction >= 0 && teeth_target_fraction <= 1, "teeth_target_fraction",
                teeth_target_fraction, "must be in [0, 1]");
  check.Require(teeth_hole_distance_px >= 0, "teeth_hole_distance_px", teeth_hole_distance_px, "must be >= 0");
  check.Require(opening_weight >= 0 && std::isfinite(opening_weight), "opening_weight", opening_weight,
                "must be finite and >= 0");
  check.Require(opening_sigma_px > 0, "opening_sigma_px", opening_sigma_px, "must be > 0");
  check.Require(opening_near_fraction > 0 && opening_near_fraction <= 1, "opening_near_fraction", opening_near_fraction,
                "must be in (0, 1]");
  check.Require(fine_smoothness_levels >= -1, "fine_smoothness_levels", fine_smoothness_levels, "must be >= -1");
  check.Require(initial_flow_level >= -1, "initial_flow_level", initial_flow_level, "must be >= -1");
  check.Require(min_level_size >= 4, "min_level_size", min_level_size, "must be >= 4");
  check.Require(iterations_per_level >= 0, "iterations_per_level", iterations_per_level, "must be >= 0");
  check.Require(iterations_per_level != 0 || variational_warps != 0, "iterations_per_level", iterations_per_level,
                "at least one of iterations_per_level and variational_warps must be >= 1 (both are 0)");
  check.Require(finest_level_iterations >= -1, "finest_level_iterations", finest_level_iterations, "must be >= -1");
  check.Require(finest_level_variational_warps >= -1, "finest_level_variational_warps", finest_level_variational_warps,
                "must be >= -1");
  check.Require(finest_level_iterations != 0 || finest_level_variational_warps != 0, "finest_level_iterations",
                finest_level_iterations,
                "the finest level needs one window iteration or variational warp (both finest_level_* are 0)");
  check.Require(window_radius >= 1, "window_radius", window_radius, "must be >= 1");
  check.Require(regularization >= 0, "regularization", regularization, "must be >= 0");
  check.Require(smoothness_sigma >= 0, "smoothness_sigma", smoothness_sigma, "must be >= 0");
  check.Require(radius_highpass_sigma_px >= 0, "radius_highpass_sigma_px", radius_highpass_sigma_px, "must be >= 0");
  check.Require(median_filter_px == 0 || median_filter_px == 3 || median_filter_px == 5, "median_filter_px",
                median_filter_px, "must be 0, 3 or 5");
  check.Require(pyramid_blur_sigma_px >= 0, "pyramid_blur_sigma_px", pyramid_blur_sigma_px, "must be >= 0");
  check.Require(color_highpass_sigma_px >= 0, "color_highpass_sigma_px", color_highpass_sigma_px, "must be >= 0");
  check.Require(max_step_px > 0, "max_step_px", max_step_px, "must be > 0");
  check.Require(variational_max_step_px > 0, "variational_max_step_px", variational_max_step_px, "must be > 0");
  check.Require(variational_warps >= 0, "variational_warps", variational_warps, "must be >= 0");
  check.Require(variational_lagged_iterations >= 1, "variational_lagged_iterations", variational_lagged_iterations,
                "must be >= 1");
  check.Require(variational_sor_iterations >= 1, "variational_sor_iterations", variational_sor_iterations,
                "must be >= 1");
  check.Require(variational_sor_omega > 0 && variational_sor_omega < 2, "variational_sor_omega", variational_sor_omega,
                "must be in (0, 2)");
  check.Require(variational_smoothness > 0 && std::isfinite(variational_smoothness), "variational_smoothness",
                variational_smoothness, "must be finite and > 0");
  check.Require(variational_data_epsilon_px > 0 && std::isfinite(variational_data_epsilon_px),
                "variational_data_epsilon_px", variational_data_epsilon_px, "must be finite and > 0");
  check.Require(variational_smoothness_epsilon > 0 && std::isfinite(variational_smoothness_epsilon),
                "variational_smoothness_epsilon", variational_smoothness_epsilon, "must be finite and > 0");
}

namespace {

constexpr int kChannels = 5;  // r, R, G, B and the mouth-opening channel (ScanFlowOptions::opening_*)
constexpr int kEq4Channels = 4;

// One pyramid level of a scan: weighted channels (zero where missing) and a 0/1 mask.
struct Level {
  std::array<cv::Mat, kChannels> channel;  // CV_32F
  cv::Mat mask;                            // CV_32F, 1 = valid
  cv::Mat teeth;                           // CV_32F, fraction of teeth-coloured pixels next to a hole
  int rows() const { return mask.rows; }
  int cols() const { return mask.cols; }
};

void WrapFilter(const cv::Mat& in, cv::Mat* out, int radius, bool gaussian, double sigma);

Level LevelFromScan(const CylindricalScan& scan, const ScanFlowOptions& options) {
  Level level;
  level.mask = cv::Mat(scan.height, scan.width, CV_32F);
  for (int c = 0; c < kChannels; ++c) level.channel[c] = cv::Mat(scan.height, scan.width, CV_32F);
  const std::vector<float>* sources[kEq4Channels] = {&scan.radius_mm, &scan.red, &scan.green, &scan.blue};
  const float weights[kEq4Channels] = {options.radius_weight, options.color_weight, options.color_weight,
                                       options.color_weight};
  for (int i = 0; i < scan.height; ++i) {
    float* m = level.mask.ptr<float>(i);
    for (int j = 0; j < scan.width; ++j) {
      const std::size_t k = scan.index(i, j);
      const bool valid = scan.valid[k] != 0 && std::isfinite(scan.radius_mm[k]);
      m[j] = valid ? 1.f : 0.f;
      for (int c = 0; c < kEq4Channels; ++c) {
        level.channel[c].ptr<float>(i)[j] = valid ? (*sources[c])[k] * weights[c] : 0.f;
      }
    }
  }
  // Teeth: bright, unsaturated (R ~ G) pixels within teeth_hole_distance_px of missing data (the mouth).
  level.teeth = cv::Mat::zeros(scan.height, scan.width, CV_32F);
  if (options.teeth_occlusion || options.opening_weight > 0) {
    cv::Mat holes = 1.f - level.mask, near;
    const int d = options.teeth_hole_distance_px;
    cv::dilate(holes, near, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * d + 1, 2 * d + 1)));
    for (int i = 0; i < scan.height; ++i) {
      const float* m = level.mask.ptr<float>(i);
      const float* nr = near.ptr<float>(i);
      float* t = level.teeth.ptr<float>(i);
      for (int j = 0; j < scan.width; ++j) {
        if (m[j] == 0 || nr[j] == 0) continue;
        const std::size_t k = scan.index(i, j);
        const float r = scan.red[k], g = scan.green[k], b = scan.blue[k];
        t[j] =
            std::min(r, std::min(g, b)) > options.teeth_min_value && g > options.teeth_min_green_ratio * r ? 1.f : 0.f;
      }
    }
  }
  // The mouth-opening channel: the Gaussian-smoothed support (data and no teeth), so that the edge of the
  // lips against the opening (missing data or teeth) is a feature that matches the same edge on the target.
  level.channel[4] = cv::Mat::zeros(scan.height, scan.width, CV_32F);
  if (options.opening_weight > 0) {
    const cv::Mat support = level.mask.mul(1.f - level.teeth);
    const float sigma = options.opening_sigma_px;
    const int radius = std::max(1, static_cast<int>(std::ceil(2.5 * sigma)));
    cv::Mat smooth;
    WrapFilter(support, &smooth, radius, true, sigma);
    level.channel[4] = smooth.mul(level.mask) * options.opening_weight;
  }
  return level;
}

// 2x2 masked averaging; a coarse pixel is valid when at least 3 of its 4 fine pixels are.
Level Downsample(const Level& fine) {
  const int rows = fine.rows() / 2, cols = fine.cols() / 2;
  Level coarse;
  coarse.mask = cv::Mat(rows, cols, CV_32F);
  cv::resize(fine.teeth, coarse.teeth, cv::Size(cols, rows), 0, 0, cv::INTER_AREA);
  for (int c = 0; c < kChannels; ++c) coarse.channel[c] = cv::Mat(rows, cols, CV_32F);
  for (int i = 0; i < rows; ++i) {
    const float* m0 = fine.mask.ptr<float>(2 * i);
    const float* m1 = fine.mask.ptr<float>(2 * i + 1);
    for (int j = 0; j < cols; ++j) {
      const float count = m0[2 * j] + m0[2 * j + 1] + m1[2 * j] + m1[2 * j + 1];
      const bool valid = count >= 3;
      coarse.mask.ptr<float>(i)[j] = valid ? 1.f : 0.f;
      for (int c = 0; c < kChannels; ++c) {
        const float* v0 = fine.channel[c].ptr<float>(2 * i);
        const float* v1 = fine.channel[c].ptr<float>(2 * i + 1);
        const float sum = v0[2 * j] * m0[2 * j] + v0[2 * j + 1] * m0[2 * j + 1] + v1[2 * j] * m1[2 * j] +
                          v1[2 * j + 1] * m1[2 * j + 1];
        coarse.channel[c].ptr<float>(i)[j] = valid ? sum / count : 0.f;
      }
    }
  }
  return coarse;
}

// Central-difference gradients (per pixel of this level), periodic in columns; mask = 1 where the
// pixel and its four neighbours are valid.
struct Gradients {
  std::array<cv::Mat, kChannels> d_col, d_row;
  cv::Mat mask;
};

Gradients ComputeGradients(const Level& level, bool five_point) {
  const int rows = level.rows(), cols = level.cols();
  Gradients g;
  g.mask = cv::Mat::zeros(rows, cols, CV_32F);
  for (int c = 0; c < kChannels; ++c) {
    g.d_col[c] = cv::Mat::zeros(rows, cols, CV_32F);
    g.d_row[c] = cv::Mat::zeros(rows, cols, CV_32F);
  }
  for (int i = 1; i + 1 < rows; ++i) {
    const float* mu = level.mask.ptr<float>(i - 1);
    const float* m = level.mask.ptr<float>(i);
    const float* md = level.mask.ptr<float>(i + 1);
    float* gm = g.mask.ptr<float>(i);
    for (int j = 0; j < cols; ++j) {
      const int jl = j == 0 ? cols - 1 : j - 1;
      const int jr = j + 1 == cols ? 0 : j + 1;
      if (m[j] * mu[j] * md[j] * m[jl] * m[jr] == 0) continue;
      gm[j] = 1;
      // The five-point stencil (-1, 8, 0, -8, 1) / 12 where the second neighbours are valid too: exact for
      // cubics, so less bias of the linearised data term on curved intensity profiles (Sun, Roth and Black).
      const int jl2 = jl == 0 ? cols - 1 : jl - 1;
      const int jr2 = jr + 1 == cols ? 0 : jr + 1;
      const bool wide_col = five_point && m[jl2] * m[jr2] != 0;
      const bool wide_row = five_point && i >= 2 && i + 2 < rows &&
                            level.mask.ptr<float>(i - 2)[j] * level.mask.ptr<float>(i + 2)[j] != 0;
      for (int c = 0; c < kChannels; ++c) {
        const cv::Mat& v = level.channel[c];
        const float* row = v.ptr<float>(i);
        g.d_col[c].ptr<float>(i)[j] =
            wide_col ? (row[jl2] - 8 * row[jl] + 8 * row[jr] - row[jr2]) / 12.f : 0.5f * (row[jr] - row[jl]);
        g.d_row[c].ptr<float>(i)[j] = wide_row ? (v.ptr<float>(i - 2)[j] - 8 * v.ptr<float>(i - 1)[j] +
                                                  8 * v.ptr<float>(i + 1)[j] - v.ptr<float>(i + 2)[j]) /
                                                     12.f
                                               : 0.5f * (v.ptr<float>(i + 1)[j] - v.ptr<float>(i - 1)[j]);
      }
    }
  }
  return g;
}

// Bilinear sample of several planes at (row, col), periodic in col; false when outside or any of the
// four neighbours is masked out.
struct Bilinear {
  int r0, c0, c1;
  float wr, wc;
};

inline bool BilinearAt(const cv::Mat& mask, float row, float col, Bilinear* b) {
  const int rows = mask.rows, cols = mask.cols;
  if (!(row >= 0) || row > rows - 1) return false;
  const float fr = std::floor(row);
  b->r0 = std::min(static_cast<int>(fr), rows - 2);
  b->wr = row - static_cast<float>(b->r0);
  float fc = std::floor(col);
  b->wc = col - fc;
  int c0 = static_cast<int>(fc) % cols;
  if (c0 < 0) c0 += cols;
  b->c0 = c0;
  b->c1 = c0 + 1 == cols ? 0 : c0 + 1;
  const float* m0 = mask.ptr<float>(b->r0);
  const float* m1 = mask.ptr<float>(b->r0 + 1);
  return m0[b->c0] * m0[b->c1] * m1[b->c0] * m1[b->c1] != 0;
}

inline float Interpolate(const cv::Mat& plane, const Bilinear& b) {
  const float* p0 = plane.ptr<float>(b.r0);
  const float* p1 = plane.ptr<float>(b.r0 + 1);
  const float top = p0[b.c0] + b.wc * (p0[b.c1] - p0[b.c0]);
  const float bottom = p1[b.c0] + b.wc * (p1[b.c1] - p1[b.c0]);
  return top + b.wr * (bottom - top);
}

// Filters with wrap-around in columns and reflection in rows.
void WrapFilter(const cv::Mat& in, cv::Mat* out, int radius, bool gaussian, double sigma) {
  cv::Mat padded;
  cv::copyMakeBorder(in, padded, radius, radius, radius, radius, cv::BORDER_REFLECT, 0);
  // Columns: replace the reflected side bands with wrapped ones.
  in.colRange(in.cols - radius, in.cols).copyTo(padded(cv::Rect(0, radius, radius, in.rows)));
  in.colRange(0, radius).copyTo(padded(cv::Rect(in.cols + radius, radius, radius, in.rows)));
  cv::Mat filtered;
  if (gaussian) {
    cv::GaussianBlur(padded, filtered, cv::Size(2 * radius + 1, 2 * radius + 1), sigma, sigma, cv::BORDER_REFLECT);
  } else {
    cv::boxFilter(padded, filtered, CV_32F, cv::Size(2 * radius + 1, 2 * radius + 1), cv::Point(-1, -1), false,
                  cv::BORDER_REFLECT);
  }
  filtered(cv::Rect(radius, radius, in.cols, in.rows)).copyTo(*out);
}

// A deep copy (cv::Mat copies share their pixels): the filters below write their output in place.
Level Clone(const Level& level) {
  Level out;
  out.mask = level.mask.clone();
  out.teeth = level.teeth.clone();
  for (int c = 0; c < kChannels; ++c) out.channel[c] = level.channel[c].clone();
  return out;
}

// Channels minus their mask-normalised Gaussian smoothing (a band-pass level): the radius with
// `radius_sigma`, the colours with `color_sigma` (0 = unchanged).
Level BandPass(const Level& level, float radius_sigma, float color_sigma, bool exclude_teeth = false) {
  Level out = Clone(level);
  const cv::Mat support = exclude_teeth ? cv::Mat(level.mask.mul(1.f - level.teeth)) : level.mask;
  for (int c = 0; c < kChannels; ++c) {
    const float sigma = c == 0 ? radius_sigma : c < kEq4Channels ? color_sigma : 0.f;
    if (sigma <= 0) continue;
    const int radius = std::max(1, static_cast<int>(std::ceil(2.5 * sigma)));
    cv::Mat weighted = level.channel[c].mul(support), smooth, mask_smooth;
    WrapFilter(weighted, &smooth, radius, true, sigma);
    WrapFilter(support, &mask_smooth, radius, true, sigma);
    for (int i = 0; i < level.rows(); ++i) {
      const float* m = level.mask.ptr<float>(i);
      const float* s = smooth.ptr<float>(i);
      const float* w = mask_smooth.ptr<float>(i);
      float* r = out.channel[c].ptr<float>(i);
      for (int j = 0; j < level.cols(); ++j) r[j] = m[j] != 0 && w[j] > 1e-6f ? r[j] - s[j] / w[j] : 0.f;
    }
  }
  return out;
}

// Mask-normalised Gaussian smoothing of every channel.
Level Smoothed(const Level& level, float sigma) {
  Level out = Clone(level);
  const int radius = std::max(1, static_cast<int>(std::ceil(2.5 * sigma)));
  cv::Mat mask_smooth;
  WrapFilter(level.mask, &mask_smooth, radius, true, sigma);
  for (int c = 0; c < kChannels; ++c) {
    cv::Mat weighted = level.channel[c].mul(level.mask), smooth;
    WrapFilter(weighted, &smooth, radius, true, sigma);
    for (int i = 0; i < level.rows(); ++i) {
      const float* m = level.mask.ptr<float>(i);
      const float* sm = smooth.ptr<float>(i);
      const float* w = mask_smooth.ptr<float>(i);
      float* r = out.channel[c].ptr<float>(i);
      for (int j = 0; j < level.cols(); ++j) r[j] = m[j] != 0 && w[j] > 1e-6f ? sm[j] / w[j] : 0.f;
    }
  }
  return out;
}

// Median filter with wrap-around in columns (OpenCV's float median supports 3 and 5).
void WrapMedian(cv::Mat* plane, int size) {
  const int pad = size / 2;
  cv::Mat padded;
  cv::copyMakeBorder(*plane, padded, pad, pad, pad, pad, cv::BORDER_REFLECT);
  plane->colRange(plane->cols - pad, plane->cols).copyTo(padded(cv::Rect(0, pad, pad, plane->rows)));
  plane->colRange(0, pad).copyTo(padded(cv::Rect(plane->cols + pad, pad, pad, plane->rows)));
  cv::medianBlur(padded, padded, size);
  padded(cv::Rect(pad, pad, plane->cols, plane->rows)).copyTo(*plane);
}

void UpsampleFlow(const cv::Mat& coarse, const cv::Size& size, cv::Mat* fine) {
  // Positions scale by 2 (pixel centres of the 2x2 blocks), and so do the displacements.
  cv::Mat up;
  cv::resize(coarse, up, size, 0, 0, cv::INTER_LINEAR);
  *fine = up * 2.0;
}

// The mouth-opening channel only acts on reference pixels near the reference's own opening (smoothed
// support below opening_near_fraction) whose warped position is near the target's (opening_both): a hole of
// only one of the two scans neither attracts nor blocks the flow.
inline bool OpeningApplies(const Level& ref, const Level& tgt, int i, int j, const Bilinear& b,
                           const ScanFlowOptions& options) {
  const float near = options.opening_near_fraction * options.opening_weight;
  return options.opening_weight > 0 && ref.channel[4].ptr<float>(i)[j] < near &&
         (!options.opening_both || Interpolate(tgt.channel[4], b) < near);
}

// A reference pixel showing teeth whose warped position in the target shows none (a closed mouth covers
// them): it has no counterpart, so no data term, and its links to the lips are cut like those to a hole.
inline bool TeethOccluded(const Level& ref, const Level& tgt, int i, int j, const Bilinear& b,
                          const ScanFlowOptions& options) {
  if (!options.teeth_occlusion || ref.teeth.ptr<float>(i)[j] < 0.5f) return false;
  return Interpolate(tgt.teeth, b) < options.teeth_target_fraction;
}

// Mean weighted eq. (4) over reference pixels whose warped position has complete target data.
double MeanCost(const Level& ref, const Level& tgt, const cv::Mat& flow_row, const cv::Mat& flow_col) {
  double sum = 0, count = 0;
  for (int i = 0; i < ref.rows(); ++i) {
    const float* fr = flow_row.ptr<float>(i);
    const float* fc = flow_col.ptr<float>(i);
    const float* rm = ref.mask.ptr<float>(i);
    for (int j = 0; j < ref.cols(); ++j) {
      Bilinear b;
      if (rm[j] == 0 || !BilinearAt(tgt.mask, static_cast<float>(i) + fr[j], static_cast<float>(j) + fc[j], &b)) {
        continue;
      }
      for (int c = 0; c < kEq4Channels; ++c) {
        const float e = Interpolate(tgt.channel[c], b) - ref.channel[c].ptr<float>(i)[j];
        sum += e * e;
      }
      count += 1;
    }
  }
  return count > 0 ? sum / count : 0;
}

// A link's weight where one end is missing data of the reference (or occluded teeth, or a pixel without a
// counterpart): the flows on the two sides of a hole stay apart.
constexpr float kLinkToHole = 0.01f;

// The state of the variational refinement of one level that lives across its warps, lagged iterations and
// SOR sweeps: per pixel p (row-major, #rows*#cols), per channel c at p * kChannels + c.
struct VariationalState {
  int rows = 0, cols = 0;
  std::size_t n = 0;
  // The linearisation of eq. (4) around the warp's flow (u0, v0): residual e_c and symmetric gradient g_c.
  std::vector<float> e, gx, gy;
  std::vector<std::uint8_t> data_ok, ref_ok, occluded;
  // The per-pixel normal equations (A w = c without the neighbours), the robust smoothness weight, the link
  // weights to the right and the lower neighbour, and the inverse of each pixel's 2 x 2 system.
  std::vector<float> a11, a12, a22, c1, c2, psi_s, w_right, w_down;
  std::vector<float> u0, v0, inv11, inv12, inv22;
  std::vector<float> edge_right, edge_down, reliability;
  float* u = nullptr;  // the flow being refined (along columns), into the caller's continuous CV_32F matrix
  float* v = nullptr;  // along rows

  VariationalState(const Level& ref, cv::Mat* flow_row, cv::Mat* flow_col)
      : rows(ref.rows()),
        cols(ref.cols()),
        n(static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols)),
        e(n * kChannels),
        gx(n * kChannels),
        gy(n * kChannels),
        data_ok(n),
        ref_ok(n),
        occluded(n),
        a11(n),
        a12(n),
        a22(n),
        c1(n),
        c2(n),
        psi_s(n),
        w_right(n),
        w_down(n),
        u0(n),
        v0(n),
        inv11(n),
        inv12(n),
        inv22(n),
        edge_right(n, 1.f),
        edge_down(n, 1.f),
        reliability(n, 1.f),
        u(flow_col->ptr<float>(0)),  // continuous CV_32F matrices (created by the caller, never views)
        v(flow_row->ptr<float>(0)) {
    for (int i = 0; i < rows; ++i) {
      const float* rm = ref.mask.ptr<float>(i);
      for (int j = 0; j < cols; ++j) ref_ok[static_cast<std::size_t>(i) * cols + j] = rm[j] != 0;
    }
  }
};

// Image-driven link weights: exp(-|I_p - I_q|^2 / (k * mean |I_p - I_q|^2)) over the reference's channels,
// so the flow may differ across strong edges of the reference (lip and teeth, lip and skin). The first pass
// sums the mean, the second sets the weights.
void EdgeLinkWeights(const Level& ref, float edge_factor, VariationalState* s) {
  const int rows = s->rows, cols = s->cols;
  double sum = 0, count = 0;
  for (int pass = 0; pass < 2; ++pass) {
    const float scale =
        pass == 0 ? 0.f : static_cast<float>(1.0 / (edge_factor * std::max(1e-20, sum / std::max(1.0, count))));
    for (int i = 0; i < rows; ++i) {
      for (int j = 0; j < cols; ++j) {
        const int jr = j + 1 == cols ? 0 : j + 1;
        const std::size_t p = static_cast<std::size_t>(i) * cols + j;
        for (int direction = 0; direction < 2; ++direction) {
          const int qi = direction == 0 ? i : i + 1, qj = direction == 0 ? jr : j;
          if (qi >= rows) continue;
          const std::size_t q = static_cast<std::size_t>(qi) * cols + qj;
          if (!s->ref_ok[p] || !s->ref_ok[q]) continue;
          float d2 = 0;
          for (int c = 0; c < kChannels; ++c) {
            const float d = ref.channel[c].ptr<float>(i)[j] - ref.channel[c].ptr<float>(qi)[qj];
            d2 += d * d;
          }
          if (pass == 0) {
            sum += d2;
            count += 1;
          } else {
            (direction == 0 ? s->edge_right : s->edge_down)[p] = std::exp(-d2 * scale);
          }
        }
      }
    }
  }
}

// Linearisation around the current flow: (u0, v0), which pixels have a data term (or are occluded teeth),
// e_c and g_c. Returns the mean squared gradient over the pixels with data, 0 when there are none.
double Linearise(const Level& ref, const Level& tgt, const Gradients& ref_grad, const Gradients& tgt_grad,
                 const ScanFlowOptions& options, VariationalState* s) {
  const int rows = s->rows, cols = s->cols;
  const float* u = s->u;
  const float* v = s->v;
  double trace_sum = 0, trace_count = 0;
  for (int i = 0; i < rows; ++i) {
    const float* rgm = ref_grad.mask.ptr<float>(i);
    for (int j = 0; j < cols; ++j) {
      const std::size_t p = static_cast<std::size_t>(i) * cols + j;
      s->u0[p] = u[p];
      s->v0[p] = v[p];
      s->data_ok[p] = 0;
      s->occluded[p] = 0;
      if (!s->ref_ok[p] || rgm[j] == 0) continue;
      Bilinear b;
      const float row = static_cast<float>(i) + v[p], col = static_cast<float>(j) + u[p];
      if (!BilinearAt(tgt.mask, row, col, &b) || !BilinearAt(tgt_grad.mask, row, col, &b)) continue;
      if (TeethOccluded(ref, tgt, i, j, b, options)) {
        s->occluded[p] = 1;
        continue;
      }
      s->data_ok[p] = 1;
      const int channels = OpeningApplies(ref, tgt, i, j, b, options) ? kChannels : kEq4Channels;
      for (int c = kEq4Channels; c < kChannels; ++c) {
        const std::size_t k = p * kChannels + static_cast<std::size_t>(c);
        s->e[k] = s->gx[k] = s->gy[k] = 0;
      }
      for (int c = 0; c < channels; ++c) {
        const std::size_t k = p * kChannels + static_cast<std::size_t>(c);
        s->e[k] = Interpolate(tgt.channel[c], b) - ref.channel[c].ptr<float>(i)[j];
        s->gx[k] = 0.5f * (Interpolate(tgt_grad.d_col[c], b) + ref_grad.d_col[c].ptr<float>(i)[j]);
        s->gy[k] = 0.5f * (Interpolate(tgt_grad.d_row[c], b) + ref_grad.d_row[c].ptr<float>(i)[j]);
        trace_sum += s->gx[k] * s->gx[k] + s->gy[k] * s->gy[k];
      }
      trace_count += 1;
    }
  }
  if (trace_count == 0) return 0;
  return std::max(1e-20, trace_sum / trace_count);
}

// Robust data weights psi_d' (Charbonnier, 1/eps_d^2 = inv_eps_d2) at the current increment and the
// per-pixel normal equations.
void RobustDataTerms(float inv_eps_d2, VariationalState* s) {
  for (std::size_t p = 0; p < s->n; ++p) {
    s->a11[p] = s->a12[p] = s->a22[p] = s->c1[p] = s->c2[p] = 0;
    s->reliability[p] = 1;
    if (!s->data_ok[p]) continue;
    const float du = s->u[p] - s->u0[p], dv = s->v[p] - s->v0[p];
    float sxx = 0, sxy = 0, syy = 0, sbx = 0, sby = 0, rho2 = 0;
    for (int c = 0; c < kChannels; ++c) {
      const std::size_t k = p * kChannels + static_cast<std::size_t>(c);
      const float r = s->e[k] + s->gx[k] * du + s->gy[k] * dv;
      rho2 += r * r;
      sxx += s->gx[k] * s->gx[k];
      sxy += s->gx[k] * s->gy[k];
      syy += s->gy[k] * s->gy[k];
      sbx += s->gx[k] * s->e[k];
      sby += s->gy[k] * s->e[k];
    }
    const float psi = 1.f / std::sqrt(1.f + rho2 * inv_eps_d2);
    s->reliability[p] = std::max(psi, kLinkToHole);
    s->a11[p] = psi * sxx;
    s->a12[p] = psi * sxy;
    s->a22[p] = psi * syy;
    // (A + lambda W) w = -psi g e + A w0 + lambda sum w_q: the right-hand side without the neighbours.
    s->c1[p] = -psi * sbx + s->a11[p] * s->u0[p] + s->a12[p] * s->v0[p];
    s->c2[p] = -psi * sby + s->a12[p] * s->u0[p] + s->a22[p] * s->v0[p];
  }
}

// Robust smoothness weights from the current flow gradient (forward differences), and from them the weight
// of every link (lambda, the reference's holes and occluded teeth, the image edges, the occlusion weights).
void SmoothnessLinks(float lambda, float inv_eps_s2, bool occlusion, VariationalState* s) {
  const int rows = s->rows, cols = s->cols;
  const float* u = s->u;
  const float* v = s->v;
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      const std::size_t p = static_cast<std::size_t>(i) * cols + j;
      const std::size_t r = static_cast<std::size_t>(i) * cols + (j + 1 == cols ? 0 : j + 1);
      const std::size_t d = i + 1 < rows ? p + static_cast<std::size_t>(cols) : p;
      const float ux = u[r] - u[p], vx = v[r] - v[p], uy = u[d] - u[p], vy = v[d] - v[p];
      s->psi_s[p] = 1.f / std::sqrt(1.f + (ux * ux + vx * vx + uy * uy + vy * vy) * inv_eps_s2);
    }
  }
  const std::vector<std::uint8_t>& ref_ok = s->ref_ok;
  const std::vector<std::uint8_t>& occluded = s->occluded;
  const std::vector<float>& psi_s = s->psi_s;
  const std::vector<float>& reliability = s->reliability;
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      const std::size_t p = static_cast<std::size_t>(i) * cols + j;
      const std::size_t r = static_cast<std::size_t>(i) * cols + (j + 1 == cols ? 0 : j + 1);
      s->w_right[p] = lambda * 0.5f * (psi_s[p] + psi_s[r]) *
                      (ref_ok[p] && ref_ok[r] && occluded[p] == occluded[r] ? s->edge_right[p] : kLinkToHole);
      if (occlusion) s->w_right[p] *= std::sqrt(reliability[p] * reliability[r]);
      if (i + 1 < rows) {
        const std::size_t d = p + static_cast<std::size_t>(cols);
        s->w_down[p] = lambda * 0.5f * (psi_s[p] + psi_s[d]) *
                       (ref_ok[p] && ref_ok[d] && occluded[p] == occluded[d] ? s->edge_down[p] : kLinkToHole);
        if (occlusion) s->w_down[p] *= std::sqrt(reliability[p] * reliability[d]);
      } else {
        s->w_down[p] = 0;
      }
    }
  }
}

// The link weights stay fixed over the SOR sweeps, so each pixel's 2 x 2 system matrix (A + lambda W) and
// its inverse are computed once. A pixel without data or links keeps its flow (zero inverse: marked by
// inv11 = -1).
void InvertPixelSystems(VariationalState* s) {
  const int rows = s->rows, cols = s->cols;
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      const std::size_t p = static_cast<std::size_t>(i) * cols + j;
      const std::size_t l = static_cast<std::size_t>(i) * cols + (j == 0 ? cols - 1 : j - 1);
      float w_sum = s->w_right[p] + s->w_right[l] + s->w_down[p];
      if (i > 0) w_sum += s->w_down[p - static_cast<std::size_t>(cols)];
      const float m11 = s->a11[p] + w_sum, m22 = s->a22[p] + w_sum, m12 = s->a12[p];
      const float det = m11 * m22 - m12 * m12;
      if (!(det > 1e-30f)) {
        s->inv11[p] = -1;
        continue;
      }
      s->inv11[p] = m22 / det;
      s->inv12[p] = -m12 / det;
      s->inv22[p] = m11 / det;
    }
  }
}

// One coupled 2 x 2 SOR sweep (rows top to bottom, in place, so a pixel sees its upper and left neighbours'
// new flow).
void SorSweep(float omega, float max_step, VariationalState* s) {
  const int rows = s->rows, cols = s->cols;
  const float max_step2 = max_step * max_step;
  const std::vector<float>& w_right = s->w_right;
  const std::vector<float>& w_down = s->w_down;
  for (int i = 0; i < rows; ++i) {
    const std::size_t row0 = static_cast<std::size_t>(i) * cols;
    const float* w_up_row = i > 0 ? &w_down[row0 - static_cast<std::size_t>(cols)] : nullptr;
    const float* u_up = i > 0 ? s->u + row0 - cols : nullptr;
    const float* v_up = i > 0 ? s->v + row0 - cols : nullptr;
    const float* u_dn = i + 1 < rows ? s->u + row0 + cols : nullptr;
    const float* v_dn = i + 1 < rows ? s->v + row0 + cols : nullptr;
    float* ur = s->u + row0;
    float* vr = s->v + row0;
    for (int j = 0; j < cols; ++j) {
      const std::size_t p = row0 + static_cast<std::size_t>(j);
      if (s->inv11[p] < 0) continue;
      const int jl = j == 0 ? cols - 1 : j - 1, jr = j + 1 == cols ? 0 : j + 1;
      const float wr = w_right[p], wl = w_right[row0 + static_cast<std::size_t>(jl)];
      float su = wr * ur[jr] + wl * ur[jl];
      float sv = wr * vr[jr] + wl * vr[jl];
      if (u_up != nullptr) {
        su += w_up_row[j] * u_up[j];
        sv += w_up_row[j] * v_up[j];
      }
      if (u_dn != nullptr) {
        su += w_down[p] * u_dn[j];
        sv += w_down[p] * v_dn[j];
      }
      const float r1 = s->c1[p] + su, r2 = s->c2[p] + sv;
      const float u_new = s->inv11[p] * r1 + s->inv12[p] * r2;
      const float v_new = s->inv12[p] * r1 + s->inv22[p] * r2;
      float du = ur[j] + omega * (u_new - ur[j]) - s->u0[p];
      float dv = vr[j] + omega * (v_new - vr[j]) - s->v0[p];
      // The linearisation holds within about a pixel: a longer step (where data and smoothness are both
      // weak, e.g. outliers everywhere) is cut to variational_max_step_px per warp.
      const float step2 = du * du + dv * dv;
      if (step2 > max_step2) {
        const float f = max_step / std::sqrt(step2);
        du *= f;
        dv *= f;
      }
      ur[j] = s->u0[p] + du;
      vr[j] = s->v0[p] + dv;
    }
  }
}

// Confidence: the smaller eigenvalue scale of the per-pixel structure tensor (det / trace), as the window
// model's, where the data term applied.
void StructureConfidence(const VariationalState& s, cv::Mat* confidence) {
  for (std::size_t p = 0; p < s.n; ++p) {
    if (!s.data_ok[p]) continue;
    float sxx = 0, sxy = 0, syy = 0;
    for (int c = 0; c < kChannels; ++c) {
      const std::size_t k = p * kChannels + static_cast<std::size_t>(c);
      sxx += s.gx[k] * s.gx[k];
      sxy += s.gx[k] * s.gy[k];
      syy += s.gy[k] * s.gy[k];
    }
    confidence->ptr<float>(0)[p] = std::max(0.f, (sxx * syy - sxy * sxy) / (sxx + syy + 1e-12f));
  }
}

// The variational refinement of one level (ScanFlowOptions::variational_*): for each warp, eq. (4) is
// linearised around the current flow w0 = (u0, v0) (u along columns, v along rows):
//   e_c(p) + gx_c(p) du + gy_c(p) dv,  e_c = I'_c(p + w0) - I_c(p),
// with the symmetric gradient g_c (mean of the reference's and the warped target's, as the window model),
// and the energy
//   sum_p psi_d(sum_c (e_c + g_c . d)^2) + lambda sum_{p~q} link_pq psi_s(|grad w|^2) |w_p - w_q|^2
// is minimised with the robust weights psi' lagged (Brox et al. 2004): psi_d' = 1 / sqrt(1 + rho^2 /
// eps_d^2) (Charbonnier, normalised to 1 in the quadratic regime where it is eq. (4)), the same form for the
// smoothness. link_pq is 1 between pixels valid in the reference and kLinkToHole otherwise, so missing data
// of the reference (the open mouth) separates the flows on its two sides, and its own flow is a weighted mean
// of its neighbours'. Pixels whose warped position has no target data (or whose gradients are incomplete)
// have no data term: the smoothness carries the flow in. Periodic in columns.
void VariationalRefine(const Level& ref, const Level& tgt, const Gradients& ref_grad, const Gradients& tgt_grad,
                       const ScanFlowOptions& options, int warps, cv::Mat* flow_row, cv::Mat* flow_col,
                       cv::Mat* confidence) {
  VariationalState s(ref, flow_row, flow_col);
  if (options.variational_edge_factor > 0) EdgeLinkWeights(ref, options.variational_edge_factor, &s);
  *confidence = cv::Mat::zeros(s.rows, s.cols, CV_32F);
  for (int warp = 0; warp < warps; ++warp) {
    const double mean_trace = Linearise(ref, tgt, ref_grad, tgt_grad, options, &s);
    if (mean_trace == 0) return;
    const float lambda = static_cast<float>(options.variational_smoothness * mean_trace);
    const float inv_eps_d2 = static_cast<float>(
        1.0 / (options.variational_data_epsilon_px * options.variational_data_epsilon_px * mean_trace));
    const float inv_eps_s2 = 1.f / (options.variational_smoothness_epsilon * options.variational_smoothness_epsilon);
    for (int lagged = 0; lagged < options.variational_lagged_iterations; ++lagged) {
      RobustDataTerms(inv_eps_d2, &s);
      SmoothnessLinks(lambda, inv_eps_s2, options.variational_occlusion, &s);
      InvertPixelSystems(&s);
      for (int sweep = 0; sweep < options.variational_sor_iterations; ++sweep) {
        SorSweep(options.variational_sor_omega, options.variational_max_step_px, &s);
      }
    }
    if (options.median_filter_px > 0) {
      WrapMedian(flow_row, options.median_filter_px);
      WrapMedian(flow_col, options.median_filter_px);
      s.u = flow_col->ptr<float>(0);
      s.v = flow_row->ptr<float>(0);
    }
  }
  StructureConfidence(s, confidence);
}

}  // namespace

bool SampleScan(const CylindricalScan& scan, float row, float col, ScanSample* sample) {
  const int rows = scan.height, cols = scan.width;
  if (!(row >= 0) || row > rows - 1 || rows < 2 || cols < 1) return false;
  int r0 = std::min(static_cast<int>(std::floor(row)), rows - 2);
  const float wr = row - static_cast<float>(r0);
  const float fc = std::floor(col);
  const float wc = col - fc;
  int c0 = static_cast<int>(fc) % cols;
  if (c0 < 0) c0 += cols;
  const int c1 = c0 + 1 == cols ? 0 : c0 + 1;
  const std::size_t k00 = scan.index(r0, c0), k01 = scan.index(r0, c1), k10 = scan.index(r0 + 1, c0),
                    k11 = scan.index(r0 + 1, c1);
  if (!scan.valid[k00] || !scan.valid[k01] || !scan.valid[k10] || !scan.valid[k11]) return false;
  auto lerp = [&](const std::vector<float>& v) {
    const float top = v[k00] + wc * (v[k01] - v[k00]);
    const float bottom = v[k10] + wc * (v[k11] - v[k10]);
    return top + wr * (bottom - top);
  };
  sample->radius_mm = lerp(scan.radius_mm);
  sample->red = lerp(scan.red);
  sample->green = lerp(scan.green);
  sample->blue = lerp(scan.blue);
  return true;
}

void ScanPointMm(const CylindricalScan& scan, float row, float col, float radius_mm, float xyz[3]) {
  const float h = (static_cast<float>(scan.height) / 2 - row) * scan.mm_per_h_step;
  const float phi = (col - static_cast<float>(scan.width) / 2) * scan.radians_per_phi_step;
  xyz[0] = scan.axis_origin_mm.x() + radius_mm * std::sin(phi);
  xyz[1] = scan.axis_origin_mm.y() + h;
  xyz[2] = scan.axis_origin_mm.z() + radius_mm * std::cos(phi);
}

namespace {

// The reference's and the target's pyramids, finest first (the levels' weighted channels before the
// band-pass).
struct Pyramids {
  std::vector<Level> ref, tgt;
  int levels() const { return static_cast<int>(ref.size()); }
};

// The flow of one coarse-to-fine pass so far (at the resolution of the last level run).
struct Pass {
  cv::Mat flow_row, flow_col, confidence;
  double final_cost = 0;
  Pass Clone() const { return {flow_row.clone(), flow_col.clone(), confidence.clone(), final_cost}; }
};

// One pyramid level as the window model and the variational refinement see it: both scans band-passed, with
// the level's radius gain, and their gradients.
struct FlowLevel {
  int level = 0;
  Level ref, tgt;
  Gradients ref_grad, tgt_grad;
  int rows() const { return ref.rows(); }
  int cols() const { return ref.cols(); }
};

// The per-pixel structure tensor and mismatch of the window model (summed over the window in place), and a
// 0/1 weight where they are complete.
struct WindowTerms {
  cv::Mat axx, axy, ayy, bx, by, weight;
};

void CheckFlowInputs(const CylindricalScan& reference, const CylindricalScan& target, const ScanFlowOptions& options,
                     const ScanFlow* initial) {
  options.Check();
  if (reference.height != target.height || reference.width != target.width) {
    throw OptionsError("ComputeScanFlow: the scans differ in size (" + std::to_string(reference.height) + "x" +
                       std::to_string(reference.width) + " vs " + std::to_string(target.height) + "x" +
                       std::to_string(target.width) + ")");
  }
  if (reference.height < 8 || reference.width < 8) throw OptionsError("ComputeScanFlow: scans smaller than 8x8");
  if (initial != nullptr &&
      (initial->height != reference.height || initial->width != reference.width ||
       initial->d_row.size() != reference.valid.size() || initial->d_col.size() != reference.valid.size())) {
    throw OptionsError("ComputeScanFlow: the initial flow is not the reference's size");
  }
}

Pyramids BuildPyramids(const CylindricalScan& reference, const CylindricalScan& target,
                       const ScanFlowOptions& options) {
  Pyramids p;
  p.ref.push_back(LevelFromScan(reference, options));
  p.tgt.push_back(LevelFromScan(target, options));
  const int max_levels = options.pyramid_levels > 0 ? options.pyramid_levels : 64;
  while (p.levels() < max_levels) {
    const Level& last = p.ref.back();
    if (last.rows() / 2 < options.min_level_size || last.cols() / 2 < options.min_level_size) break;
    if (last.rows() % 2 != 0 || last.cols() % 2 != 0) break;
    // An anti-aliased pyramid: each level smoothed (mask-normalised) before the 2 x 2 averaging.
    const float blur = options.pyramid_blur_sigma_px;
    p.ref.push_back(Downsample(blur > 0 ? Smoothed(last, blur) : last));
    p.tgt.push_back(Downsample(blur > 0 ? Smoothed(p.tgt.back(), blur) : p.tgt.back()));
  }
  return p;
}

// The pass a flow starts from: empty (zero flow at `first_level`), or the initial flow area-averaged down to
// `first_level`; displacements halve with every level.
Pass InitialPass(const Pyramids& pyramids, int first_level, const ScanFlow* initial) {
  Pass pass;
  if (initial == nullptr) return pass;
  const cv::Size size(pyramids.ref[static_cast<size_t>(first_level)].cols(),
                      pyramids.ref[static_cast<size_t>(first_level)].rows());
  const double scale = 1.0 / std::pow(2.0, first_level);
  const cv::Mat row_full(initial->height, initial->width, CV_32F, const_cast<float*>(initial->d_row.data()));
  const cv::Mat col_full(initial->height, initial->width, CV_32F, const_cast<float*>(initial->d_col.data()));
  cv::resize(row_full, pass.flow_row, size, 0, 0, cv::INTER_AREA);
  cv::resize(col_full, pass.flow_col, size, 0, 0, cv::INTER_AREA);
  pass.flow_row *= scale;
  pass.flow_col *= scale;
  return pass;
}

Level BandPassLevel(const Level& level, const ScanFlowOptions& options) {
  return BandPass(level, options.radius_highpass_sigma_px, options.color_highpass_sigma_px,
                  options.teeth_occlusion && options.teeth_bandpass);
}

// Level `level` of both pyramids band-passed, the radius weighted by level_factor^level.
FlowLevel PrepareLevel(const Pyramids& pyramids, int level, float level_factor, const ScanFlowOptions& options) {
  FlowLevel l;
  l.level = level;
  l.ref = BandPassLevel(pyramids.ref[static_cast<size_t>(level)], options);
  l.tgt = BandPassLevel(pyramids.tgt[static_cast<size_t>(level)], options);
  if (level_factor != 1.0f && level > 0) {
    const double gain = std::pow(static_cast<double>(level_factor), level);
    l.ref.channel[0] *= gain;
    l.tgt.channel[0] *= gain;
  }
  l.ref_grad = ComputeGradients(l.ref, options.five_point_gradient);
  l.tgt_grad = ComputeGradients(l.tgt, options.five_point_gradient);
  return l;
}

// The pass's flow at this level's size: zero on the first level, else the coarser level's upsampled.
void ResizeFlowTo(const FlowLevel& l, Pass* pass) {
  const int rows = l.rows(), cols = l.cols();
  if (pass->flow_row.empty()) {
    pass->flow_row = cv::Mat::zeros(rows, cols, CV_32F);
    pass->flow_col = cv::Mat::zeros(rows, cols, CV_32F);
  } else if (pass->flow_row.rows != rows || pass->flow_row.cols != cols) {
    UpsampleFlow(pass->flow_row, cv::Size(cols, rows), &pass->flow_row);
    UpsampleFlow(pass->flow_col, cv::Size(cols, rows), &pass->flow_col);
  }
}

// Warps the target (and its gradients) by the current flow and fills the per-pixel structure terms; returns
// the mean weighted eq. (4) cost (with the opening channel where it applies) over the warped pixels.
double WindowDataTerms(const FlowLevel& l, const Pass& pass, const ScanFlowOptions& options, WindowTerms* t) {
  const Level& ref = l.ref;
  const Level& tgt = l.tgt;
  double cost_sum = 0, cost_count = 0;
  for (int i = 0; i < l.rows(); ++i) {
    const float* fr = pass.flow_row.ptr<float>(i);
    const float* fc = pass.flow_col.ptr<float>(i);
    const float* rm = ref.mask.ptr<float>(i);
    const float* rgm = l.ref_grad.mask.ptr<float>(i);
    float *pxx = t->axx.ptr<float>(i), *pxy = t->axy.ptr<float>(i), *pyy = t->ayy.ptr<float>(i);
    float *pbx = t->bx.ptr<float>(i), *pby = t->by.ptr<float>(i), *pw = t->weight.ptr<float>(i);
    for (int j = 0; j < l.cols(); ++j) {
      pxx[j] = pxy[j] = pyy[j] = pbx[j] = pby[j] = pw[j] = 0;
      if (rm[j] == 0) continue;
      Bilinear b;
      if (!BilinearAt(tgt.mask, static_cast<float>(i) + fr[j], static_cast<float>(j) + fc[j], &b)) continue;
      if (options.teeth_window && TeethOccluded(ref, tgt, i, j, b, options)) continue;
      const bool grad_ok =
          BilinearAt(l.tgt_grad.mask, static_cast<float>(i) + fr[j], static_cast<float>(j) + fc[j], &b) && rgm[j] != 0;
      float sxx = 0, sxy = 0, syy = 0, sbx = 0, sby = 0, cost = 0;
      const int channels = OpeningApplies(ref, tgt, i, j, b, options) ? kChannels : kEq4Channels;
      for (int c = 0; c < channels; ++c) {
        const float e = Interpolate(tgt.channel[c], b) - ref.channel[c].ptr<float>(i)[j];
        cost += e * e;
        if (!grad_ok) continue;
        // Symmetric gradient: mean of the reference's and the warped target's.
        const float gx = 0.5f * (Interpolate(l.tgt_grad.d_col[c], b) + l.ref_grad.d_col[c].ptr<float>(i)[j]);
        const float gy = 0.5f * (Interpolate(l.tgt_grad.d_row[c], b) + l.ref_grad.d_row[c].ptr<float>(i)[j]);
        sxx += gx * gx;
        sxy += gx * gy;
        syy += gy * gy;
        sbx += gx * e;
        sby += gy * e;
      }
      cost_sum += cost;
      cost_count += 1;
      if (!grad_ok) continue;
      pxx[j] = sxx;
      pxy[j] = sxy;
      pyy[j] = syy;
      pbx[j] = sbx;
      pby[j] = sby;
      pw[j] = 1;
    }
  }
  return cost_count > 0 ? cost_sum / cost_count : 0;
}

// The local translation model (Bergen-Hingorani): the structure terms summed over the window, one
// regularised 2 x 2 solve per pixel, the step capped at max_step_px; the confidence is det / trace of the
// window's structure tensor.
void WindowStep(const ScanFlowOptions& options, WindowTerms* t, Pass* pass) {
  const int r = options.window_radius;
  for (cv::Mat* m : {&t->axx, &t->axy, &t->ayy, &t->bx, &t->by}) WrapFilter(*m, m, r, false, 0);
  const double mean_trace = [&] {
    const cv::Scalar s = cv::sum(t->axx) + cv::sum(t->ayy);
    const double n = std::max(1.0, cv::sum(t->weight)[0]);
    return s[0] / n;
  }();
  const float lambda = static_cast<float>(options.regularization * mean_trace);
  const int rows = t->axx.rows, cols = t->axx.cols;
  pass->confidence = cv::Mat::zeros(rows, cols, CV_32F);
  for (int i = 0; i < rows; ++i) {
    float* fr = pass->flow_row.ptr<float>(i);
    float* fc = pass->flow_col.ptr<float>(i);
    const float *pxx = t->axx.ptr<float>(i), *pxy = t->axy.ptr<float>(i), *pyy = t->ayy.ptr<float>(i);
    const float *pbx = t->bx.ptr<float>(i), *pby = t->by.ptr<float>(i);
    float* conf = pass->confidence.ptr<float>(i);
    for (int j = 0; j < cols; ++j) {
      const float a = pxx[j] + lambda, d = pyy[j] + lambda, b = pxy[j];
      const float det = a * d - b * b;
      if (!(det > 0)) continue;
      // (A + lambda I) [dc, dr] = -[bx, by]
      float dc = -(d * pbx[j] - b * pby[j]) / det;
      float dr = -(a * pby[j] - b * pbx[j]) / det;
      const float step = std::sqrt(dc * dc + dr * dr);
      if (step > options.max_step_px) {
        dc *= options.max_step_px / step;
        dr *= options.max_step_px / step;
      }
      fc[j] += dc;
      fr[j] += dr;
      const float raw_det = pxx[j] * pyy[j] - b * b;
      conf[j] = std::max(0.f, raw_det / (pxx[j] + pyy[j] + 1e-12f));
    }
  }
}

// The smoothness of the window model: the median filter, then confidence-weighted Gaussian smoothing of the
// flow. Where nothing constrains it (holes, featureless areas) the flow keeps its value, coming from the
// coarser level and the neighbours.
void SmoothWindowFlow(int level, const ScanFlowOptions& options, Pass* pass) {
  cv::Mat& flow_row = pass->flow_row;
  cv::Mat& flow_col = pass->flow_col;
  if (options.median_filter_px > 0) {
    WrapMedian(&flow_row, options.median_filter_px);
    WrapMedian(&flow_col, options.median_filter_px);
  }
  const float smoothness_sigma = level <= options.fine_smoothness_levels && options.fine_smoothness_sigma >= 0
                                     ? options.fine_smoothness_sigma
                                     : options.smoothness_sigma;
  if (smoothness_sigma > 0) {
    const int radius = std::max(1, static_cast<int>(std::ceil(2.5 * smoothness_sigma)));
    cv::Mat c_smooth, cr, cc;
    const double eps = 1e-3 * std::max(1e-12, cv::mean(pass->confidence)[0]);
    cv::Mat w = pass->confidence + eps;
    WrapFilter(w, &c_smooth, radius, true, smoothness_sigma);
    cv::Mat wr = w.mul(flow_row), wc = w.mul(flow_col);
    WrapFilter(wr, &cr, radius, true, smoothness_sigma);
    WrapFilter(wc, &cc, radius, true, smoothness_sigma);
    cv::divide(cr, c_smooth, flow_row);
    cv::divide(cc, c_smooth, flow_col);
  }
}

// One pyramid level of a pass, from the coarser level's flow, with the radius weight factor^level: the
// window iterations, then the variational refinement.
void RunLevel(const Pyramids& pyramids, int level, float level_factor, const ScanFlowOptions& options, Pass* pass) {
  const FlowLevel l = PrepareLevel(pyramids, level, level_factor, options);
  ResizeFlowTo(l, pass);
  const int rows = l.rows(), cols = l.cols();
  WindowTerms terms{cv::Mat(rows, cols, CV_32F), cv::Mat(rows, cols, CV_32F), cv::Mat(rows, cols, CV_32F),
                    cv::Mat(rows, cols, CV_32F), cv::Mat(rows, cols, CV_32F), cv::Mat(rows, cols, CV_32F)};
  const int window_iterations = level == 0 && options.finest_level_iterations >= 0 ? options.finest_level_iterations
                                                                                   : options.iterations_per_level;
  const int warps = level == 0 && options.finest_level_variational_warps >= 0 ? options.finest_level_variational_warps
                                                                              : options.variational_warps;
  for (int iteration = 0; iteration < window_iterations; ++iteration) {
    pass->final_cost = WindowDataTerms(l, *pass, options, &terms);
    WindowStep(options, &terms, pass);
    SmoothWindowFlow(level, options, pass);
  }
  ScanFlowOptions level_options = options;
  if (level <= options.fine_smoothness_levels && options.fine_variational_smoothness > 0) {
    level_options.variational_smoothness = options.fine_variational_smoothness;
  }
  if (warps > 0) {
    VariationalRefine(l.ref, l.tgt, l.ref_grad, l.tgt_grad, level_options, warps, &pass->flow_row, &pass->flow_col,
                      &pass->confidence);
  }
  if (level == 0) pass->final_cost = MeanCost(l.ref, l.tgt, pass->flow_row, pass->flow_col);
}

// The coarse levels (first_level .. 1) of a pass from `initial`.
Pass RunCoarseLevels(const Pyramids& pyramids, int first_level, float level_factor, const ScanFlowOptions& options,
                     const Pass& initial) {
  Pass pass = initial.Clone();  // cv::Mat copies share data
  for (int level = first_level; level >= 1; --level) RunLevel(pyramids, level, level_factor, options, &pass);
  return pass;
}

// Which coarse pass the finest level continues.
struct CoarseChoice {
  Pass pass;
  float factor = 0;
  double coarse_cost = 0, alternative_coarse_cost = 0;  // 0 when only one pass ran
};

// The coarse levels with the options' factor and, where asked, once more with the alternative factor; the
// finest level continues the pass whose eq. (4) cost at level 1, with the finest level's weights, is lower
// (the alternative only when below alternative_cost_ratio times the other's).
CoarseChoice ChooseCoarsePass(const Pyramids& pyramids, int first_level, const ScanFlowOptions& options,
                              const Pass& initial) {
  CoarseChoice choice;
  choice.factor = options.radius_weight_level_factor;
  choice.pass = RunCoarseLevels(pyramids, first_level, choice.factor, options, initial);
  const float alternative = options.alternative_radius_weight_level_factor;
  if (!(alternative > 0 && alternative != choice.factor && first_level >= 1)) return choice;
  Pass other = RunCoarseLevels(pyramids, first_level, alternative, options, initial);
  const Level ref = BandPassLevel(pyramids.ref[1], options);
  const Level tgt = BandPassLevel(pyramids.tgt[1], options);
  choice.coarse_cost = MeanCost(ref, tgt, choice.pass.flow_row, choice.pass.flow_col);
  choice.alternative_coarse_cost = MeanCost(ref, tgt, other.flow_row, other.flow_col);
  if (choice.alternative_coarse_cost < options.alternative_cost_ratio * choice.coarse_cost) {
    choice.pass = std::move(other);
    choice.factor = alternative;
  }
  return choice;
}

}  // namespace

ScanFlow ComputeScanFlow(const CylindricalScan& reference, const CylindricalScan& target,
                         const ScanFlowOptions& options, ScanFlowStats* stats, const ScanFlow* initial) {
  const auto start = std::chrono::steady_clock::now();
  CheckFlowInputs(reference, target, options, initial);
  const Pyramids pyramids = BuildPyramids(reference, target, options);
  int first_level = pyramids.levels() - 1;
  if (initial != nullptr && options.initial_flow_level >= 0) {
    first_level = std::min(first_level, options.initial_flow_level);
  }
  CoarseChoice choice = ChooseCoarsePass(pyramids, first_level, options, InitialPass(pyramids, first_level, initial));
  Pass& pass = choice.pass;
  RunLevel(pyramids, 0, choice.factor, options, &pass);

  ScanFlow flow;
  flow.height = reference.height;
  flow.width = reference.width;
  flow.d_row.assign(pass.flow_row.begin<float>(), pass.flow_row.end<float>());
  flow.d_col.assign(pass.flow_col.begin<float>(), pass.flow_col.end<float>());
  flow.confidence.assign(pass.confidence.begin<float>(), pass.confidence.end<float>());
  if (stats != nullptr) {
    stats->levels = pyramids.levels();
    stats->final_cost = pass.final_cost;
    stats->radius_weight_level_factor = choice.factor;
    stats->coarse_cost = choice.coarse_cost;
    stats->alternative_coarse_cost = choice.alternative_coarse_cost;
    stats->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  return flow;
}

}  // namespace mm
