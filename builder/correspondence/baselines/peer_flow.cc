#include "builder/correspondence/baselines/peer_flow.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <sstream>
#include <vector>

#include "formats/error.h"
#include "formats/options.h"

namespace mm {

// How the defaults were found. A throwaway program ran each setting on reference "expressions/open-2" against
// targets sil, aa, PP, open-4, width-1, ou, E and ranked by the mean over the targets of the mean 3D error
// (mm, face skin, as tests/builder/correspondence/synthetic_scans_test.cc). One change at a time from OpenCV's
// defaults, then combinations of the helpful ones. Differences below ~0.02 mm are within the spread between
// settings that should be equivalent; aa (the widest mouth) dominates the averages.
//
// DIS, starting from PRESET_MEDIUM at finest scale 0 on luminance (0.469 mm mean of means, p95 1.45 mm):
//   variational refinement: 0 iterations 0.625, 10: 0.434, 20: 0.441; alpha 5: 0.564, 10: 0.504, 40: 0.527;
//   delta 1: 0.436, 10: 0.474; gamma 0: 0.437 (20: 0.484); patch size 6: 0.497, 12: 0.439 (3x slower),
//   16: 0.567; stride 2: 0.470, 4: 0.503; gradient descent 50/100 iterations: 0.480; no mean normalisation:
//   0.802; no spatial propagation: 0.544; finest scale 1: 0.497; presets 0/1 (overridden): no change;
//   image pre-blur 0.7 px: 0.526, 1.5 px: 0.665; no contrast stretch clipping: 0.564.
//   Band-passed radius added to the luminance hurt at 3 px (0.02/mm: 0.493 ... 0.2/mm: 0.739) and helped a
//   little at 6 px (0.005-0.01/mm). Best combination (the defaults): stride 2, 10 variational iterations,
//   gamma 0, radius 0.005/mm band-passed at 6 px, 1 % stretch: 0.377 mm mean of means, p95 1.11 mm.
//
// Farneback, starting from pyr_scale 0.5, 5 levels, winsize 15, 5 iterations, poly_n 7, sigma 1.5, Gaussian:
//   4.50 mm -- worse than no flow: the flow stayed at 0 on the skin. The solve adds 1e-3 to a determinant
//   that is quartic in the image scale, and smooth skin at 0..255 has too little curvature to exceed it.
//   farneback_gain 10: 1.71, 100: 1.16 (4 targets), 1000: same as 100. With gain 100 (7 targets 1.02):
//   winsize 7: 1.30, 9: 1.02, 11: 0.905, 13: 0.867, 21: 1.68, 31: 1.78; iterations 3: 0.98, 10: 1.13;
//   poly_n 5 / sigma 1.1: 1.39; sigma 1.2: 1.46, 2.0: 1.06; box window: 1.71; levels 3: 1.32, 4: 1.21,
//   6: same as 5; pyr_scale 0.7 with 8 levels: 1.10; pre-blur 1 px: 1.71; band-passed radius 0.005-0.05/mm:
//   0.96-2.2 (worse). Best (the defaults): gain 100, winsize 13, 2 iterations: 0.851 mm, p95 3.18 mm.
//
// These figures are from the synthetic scanner as it was when tuning; its generator kept changing in the
// working tree meanwhile, and the rankings held on the regenerated scans (see the side-by-side test).

PeerFlowOptions PeerFlowOptions::Dis() {
  PeerFlowOptions options;
  options.method = PeerFlowMethod::kDis;
  return options;
}

PeerFlowOptions PeerFlowOptions::Farneback() {
  PeerFlowOptions options;
  options.method = PeerFlowMethod::kFarneback;
  options.radius_weight_per_mm = 0;  // luminance only: the band-passed radius made Farneback worse
  return options;
}

void PeerFlowOptions::Check() const {
  const OptionChecker check("PeerFlowOptions");
  check.Require(method == PeerFlowMethod::kDis || method == PeerFlowMethod::kFarneback, "method",
                static_cast<int>(method), "must be kDis or kFarneback");
  check.Require(std::isfinite(luminance_weight) && luminance_weight >= 0, "luminance_weight", luminance_weight,
                "must be finite and >= 0");
  check.Require(std::isfinite(radius_weight_per_mm) && radius_weight_per_mm >= 0, "radius_weight_per_mm",
                radius_weight_per_mm, "must be finite and >= 0");
  check.Require(luminance_weight + radius_weight_per_mm > 0, "luminance_weight + radius_weight_per_mm",
                luminance_weight + radius_weight_per_mm, "must be > 0 (the image would be constant)");
  check.Require(std::isfinite(radius_highpass_sigma_px) && radius_highpass_sigma_px > 0, "radius_highpass_sigma_px",
                radius_highpass_sigma_px, "must be finite and > 0");
  check.Require(image_blur_sigma_px >= 0 && image_blur_sigma_px <= 10, "image_blur_sigma_px", image_blur_sigma_px,
                "must be in [0, 10]");
  check.Require(stretch_percentile >= 0 && stretch_percentile < 25, "stretch_percentile", stretch_percentile,
                "must be in [0, 25)");
  check.Require(wrap_pad_px >= 0, "wrap_pad_px", wrap_pad_px, "must be >= 0 (and at most the scan width)");
  check.Require(dis_preset >= 0 && dis_preset <= 2, "dis_preset", dis_preset, "must be 0, 1 or 2");
  check.Require(dis_finest_scale >= 0 && dis_finest_scale <= 10, "dis_finest_scale", dis_finest_scale,
                "must be in [0, 10]");
  check.Require(dis_patch_size >= 3 && dis_patch_size <= 64, "dis_patch_size", dis_patch_size, "must be in [3, 64]");
  check.Require(dis_patch_stride >= 1 && dis_patch_stride <= dis_patch_size, "dis_patch_stride", dis_patch_stride,
                "must be in [1, dis_patch_size = " + std::to_string(dis_patch_size) + "]");
  check.Require(dis_gradient_descent_iterations >= 1 && dis_gradient_descent_iterations <= 1000,
                "dis_gradient_descent_iterations", dis_gradient_descent_iterations, "must be in [1, 1000]");
  check.Require(dis_variational_iterations >= 0 && dis_variational_iterations <= 1000, "dis_variational_iterations",
                dis_variational_iterations, "must be in [0, 1000]");
  check.Require(std::isfinite(dis_variational_alpha) && dis_variational_alpha >= 0, "dis_variational_alpha",
                dis_variational_alpha, "must be finite and >= 0");
  check.Require(std::isfinite(dis_variational_delta) && dis_variational_delta >= 0, "dis_variational_delta",
                dis_variational_delta, "must be finite and >= 0");
  check.Require(std::isfinite(dis_variational_gamma) && dis_variational_gamma >= 0, "dis_variational_gamma",
                dis_variational_gamma, "must be finite and >= 0");
  check.Require(farneback_pyr_scale > 0 && farneback_pyr_scale < 1, "farneback_pyr_scale", farneback_pyr_scale,
                "must be in (0, 1)");
  check.Require(farneback_levels >= 1 && farneback_levels <= 12, "farneback_levels", farneback_levels,
                "must be in [1, 12]");
  check.Require(farneback_winsize >= 3 && farneback_winsize <= 101 && farneback_winsize % 2 == 1, "farneback_winsize",
                farneback_winsize, "must be odd and in [3, 101]");
  check.Require(farneback_iterations >= 1 && farneback_iterations <= 100, "farneback_iterations", farneback_iterations,
                "must be in [1, 100]");
  check.Require(farneback_poly_n == 5 || farneback_poly_n == 7, "farneback_poly_n", farneback_poly_n, "must be 5 or 7");
  check.Require(farneback_gain > 0 && farneback_gain <= 1e6, "farneback_gain", farneback_gain, "must be in (0, 1e6]");
  check.Require(farneback_poly_sigma > 0 && farneback_poly_sigma <= 5, "farneback_poly_sigma", farneback_poly_sigma,
                "must be in (0, 5]");
}

namespace {

// Gaussian blur of a column-padded image: the padding carries the wrap-around, rows reflect.
cv::Mat Blur(const cv::Mat& image, double sigma) {
  cv::Mat out;
  const int radius = std::max(1, static_cast<int>(std::ceil(3 * sigma)));
  cv::GaussianBlur(image, out, cv::Size(2 * radius + 1, 2 * radius + 1), sigma, sigma, cv::BORDER_REFLECT);
  return out;
}

// Push-pull interpolation: pixels with mask 0 get the mask-weighted average of ever coarser neighbourhoods,
// blended level by level, so a hole is filled with a smooth surface that meets its border without an edge.
// Pixels with mask 1 keep their value.
cv::Mat FillHoles(const cv::Mat& image, const cv::Mat& mask) {
  std::vector<cv::Mat> sums{image.mul(mask)}, weights{mask.clone()};
  while (sums.back().rows > 1 || sums.back().cols > 1) {
    double min_weight;
    cv::minMaxLoc(weights.back(), &min_weight);
    if (min_weight > 0) break;
    const cv::Size half((sums.back().cols + 1) / 2, (sums.back().rows + 1) / 2);
    cv::Mat s, w;
    cv::resize(sums.back(), s, half, 0, 0, cv::INTER_AREA);
    cv::resize(weights.back(), w, half, 0, 0, cv::INTER_AREA);
    sums.push_back(s);
    weights.push_back(w);
  }
  // Coarsest: the weighted mean where there is weight, else the global mean.
  const double total_weight = cv::sum(mask)[0];
  const float global = total_weight > 0 ? static_cast<float>(cv::sum(sums[0])[0] / total_weight) : 0.f;
  cv::Mat value(sums.back().size(), CV_32F);
  for (int i = 0; i < value.rows; ++i) {
    for (int j = 0; j < value.cols; ++j) {
      const float w = weights.back().at<float>(i, j);
      value.at<float>(i, j) = w > 1e-6f ? sums.back().at<float>(i, j) / w : global;
    }
  }
  for (int level = static_cast<int>(sums.size()) - 2; level >= 0; --level) {
    cv::Mat up;
    cv::resize(value, up, sums[static_cast<size_t>(level)].size(), 0, 0, cv::INTER_LINEAR);
    const cv::Mat& s = sums[static_cast<size_t>(level)];
    const cv::Mat& w = weights[static_cast<size_t>(level)];
    value = cv::Mat(s.size(), CV_32F);
    for (int i = 0; i < value.rows; ++i) {
      for (int j = 0; j < value.cols; ++j) {
        // s is the average of premultiplied values, w the valid fraction of the block: complete the block
        // with the coarser estimate for its missing part.
        const float wij = std::min(1.f, w.at<float>(i, j));
        const float own = wij > 1e-6f ? s.at<float>(i, j) / w.at<float>(i, j) : 0.f;
        value.at<float>(i, j) = wij * own + (1 - wij) * up.at<float>(i, j);
      }
    }
  }
  return value;
}

cv::Mat PadColumns(const cv::Mat& image, int pad) {
  if (pad == 0) return image.clone();
  cv::Mat padded;
  cv::copyMakeBorder(image, padded, 0, 0, pad, pad, cv::BORDER_WRAP);
  return padded;
}

// The unstretched single-channel image of `scan`, column-padded, holes filled; `mask` (padded) 1 = valid.
cv::Mat RawImage(const CylindricalScan& scan, const PeerFlowOptions& options, int pad, cv::Mat* mask) {
  cv::Mat luminance(scan.height, scan.width, CV_32F), radius(scan.height, scan.width, CV_32F),
      valid(scan.height, scan.width, CV_32F);
  for (int i = 0; i < scan.height; ++i) {
    for (int j = 0; j < scan.width; ++j) {
      const std::size_t k = scan.index(i, j);
      const bool ok = scan.valid[k] != 0 && std::isfinite(scan.radius_mm[k]);
      valid.at<float>(i, j) = ok ? 1.f : 0.f;
      luminance.at<float>(i, j) = ok ? 0.2126f * scan.red[k] + 0.7152f * scan.green[k] + 0.0722f * scan.blue[k] : 0.f;
      radius.at<float>(i, j) = ok ? scan.radius_mm[k] : 0.f;
    }
  }
  *mask = PadColumns(valid, pad);
  cv::Mat image = PadColumns(luminance, pad) * options.luminance_weight;
  if (options.radius_weight_per_mm > 0) {
    const cv::Mat r = PadColumns(radius, pad);
    const cv::Mat smooth = Blur(r.mul(*mask), options.radius_highpass_sigma_px);
    const cv::Mat weight = Blur(*mask, options.radius_highpass_sigma_px);
    cv::Mat bandpass(r.size(), CV_32F);
    for (int i = 0; i < r.rows; ++i) {
      for (int j = 0; j < r.cols; ++j) {
        const float w = weight.at<float>(i, j);
        bandpass.at<float>(i, j) =
            mask->at<float>(i, j) != 0 && w > 1e-6f ? r.at<float>(i, j) - smooth.at<float>(i, j) / w : 0.f;
      }
    }
    image += bandpass * options.radius_weight_per_mm;
  }
  image = FillHoles(image, *mask);
  if (options.image_blur_sigma_px > 0) image = Blur(image, options.image_blur_sigma_px);
  return image;
}

// The [low, high] range that the contrast stretch maps to [0, 255]: percentiles over the valid pixels of
// both images (the unpadded part).
void StretchRange(const cv::Mat& a, const cv::Mat& mask_a, const cv::Mat& b, const cv::Mat& mask_b, int pad,
                  float percentile, float* low, float* high) {
  std::vector<float> values;
  for (const auto& [image, mask] : {std::make_pair(&a, &mask_a), std::make_pair(&b, &mask_b)}) {
    for (int i = 0; i < image->rows; ++i) {
      for (int j = pad; j < image->cols - pad; ++j) {
        if (mask->at<float>(i, j) != 0) values.push_back(image->at<float>(i, j));
      }
    }
  }
  if (values.empty()) {
    *low = 0;
    *high = 1;
    return;
  }
  auto quantile = [&](double q) {
    const auto n = static_cast<std::ptrdiff_t>(std::llround(q * static_cast<double>(values.size() - 1)));
    std::nth_element(values.begin(), values.begin() + n, values.end());
    return values[static_cast<size_t>(n)];
  };
  *low = quantile(percentile / 100.0);
  *high = quantile(1 - percentile / 100.0);
  if (!(*high > *low)) *high = *low + 1e-6f;
}

cv::Mat Stretch(const cv::Mat& image, float low, float high) {
  cv::Mat out = (image - low) * (255.0 / (high - low));
  cv::min(out, 255.0, out);
  cv::max(out, 0.0, out);
  return out;
}

}  // namespace

ScanFlow ComputePeerFlow(const CylindricalScan& reference, const CylindricalScan& target,
                         const PeerFlowOptions& options, ScanFlowStats* stats) {
  const auto start = std::chrono::steady_clock::now();
  options.Check();
  if (reference.height != target.height || reference.width != target.width) {
    throw OptionsError("ComputePeerFlow: the scans differ in size (" + std::to_string(reference.height) + "x" +
                       std::to_string(reference.width) + " vs " + std::to_string(target.height) + "x" +
                       std::to_string(target.width) + ")");
  }
  if (reference.height < 16 || reference.width < 16) {
    throw OptionsError("ComputePeerFlow: scans of " + std::to_string(reference.height) + "x" +
                       std::to_string(reference.width) + " are smaller than 16x16");
  }
  if (options.wrap_pad_px > reference.width) {
    throw OptionsError("PeerFlowOptions: wrap_pad_px = " + std::to_string(options.wrap_pad_px) +
                       ": must be at most the scan width " + std::to_string(reference.width));
  }
  const int rows = reference.height, cols = reference.width, pad = options.wrap_pad_px;

  cv::Mat ref_mask, tgt_mask;
  cv::Mat ref_image = RawImage(reference, options, pad, &ref_mask);
  cv::Mat tgt_image = RawImage(target, options, pad, &tgt_mask);
  float low, high;
  StretchRange(ref_image, ref_mask, tgt_image, tgt_mask, pad, options.stretch_percentile, &low, &high);
  ref_image = Stretch(ref_image, low, high);
  tgt_image = Stretch(tgt_image, low, high);

  // OpenCV's flow from prev to next satisfies prev(y, x) ~ next(y + flow.y, x + flow.x): the reference is
  // prev, and flow.x, flow.y are d_col, d_row.
  cv::Mat flow;
  int levels = 0;
  if (options.method == PeerFlowMethod::kDis) {
    cv::Mat ref8, tgt8;
    ref_image.convertTo(ref8, CV_8U);  // rounds and saturates
    tgt_image.convertTo(tgt8, CV_8U);
    cv::Ptr<cv::DISOpticalFlow> dis = cv::DISOpticalFlow::create(options.dis_preset);
    dis->setFinestScale(options.dis_finest_scale);
    dis->setPatchSize(options.dis_patch_size);
    dis->setPatchStride(options.dis_patch_stride);
    dis->setGradientDescentIterations(options.dis_gradient_descent_iterations);
    dis->setVariationalRefinementIterations(options.dis_variational_iterations);
    dis->setVariationalRefinementAlpha(options.dis_variational_alpha);
    dis->setVariationalRefinementDelta(options.dis_variational_delta);
    dis->setVariationalRefinementGamma(options.dis_variational_gamma);
    dis->setUseMeanNormalization(options.dis_use_mean_normalization);
    dis->setUseSpatialPropagation(options.dis_use_spatial_propagation);
    dis->calc(ref8, tgt8, flow);
  } else {
    levels = options.farneback_levels;
    cv::calcOpticalFlowFarneback(ref_image * options.farneback_gain, tgt_image * options.farneback_gain, flow,
                                 options.farneback_pyr_scale, options.farneback_levels - 1, options.farneback_winsize,
                                 options.farneback_iterations, options.farneback_poly_n, options.farneback_poly_sigma,
                                 options.farneback_gaussian ? cv::OPTFLOW_FARNEBACK_GAUSSIAN : 0);
  }

  ScanFlow result;
  result.height = rows;
  result.width = cols;
  const std::size_t n = static_cast<std::size_t>(rows) * cols;
  result.d_row.resize(n);
  result.d_col.resize(n);
  result.confidence.resize(n);
  double cost_sum = 0;
  std::size_t cost_count = 0;
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      const cv::Point2f d = flow.at<cv::Point2f>(i, j + pad);
      const std::size_t k = reference.index(i, j);
      result.d_row[k] = d.y;
      result.d_col[k] = d.x;
      result.confidence[k] = reference.valid[k] != 0 ? 1.f : 0.f;
      if (reference.valid[k] == 0) continue;
      // Residual of the peer's own image, target sampled bilinearly (periodic) where its data is complete.
      ScanSample sample;
      const float row = static_cast<float>(i) + d.y, col = static_cast<float>(j) + d.x;
      if (!SampleScan(target, row, col, &sample)) continue;
      float wrapped = std::fmod(col, static_cast<float>(cols));
      if (wrapped < 0) wrapped += static_cast<float>(cols);
      // SampleScan succeeded: row is in [0, rows - 1]; the wrapped column and its right neighbour are in
      // the unpadded part or the right padding when pad >= 1 (else wrap by hand).
      const int r0 = std::min(static_cast<int>(row), rows - 2), c0 = std::min(static_cast<int>(wrapped), cols - 1);
      const int c1 = pad > 0 ? c0 + 1 + pad : (c0 + 1) % cols;
      const float wr = row - static_cast<float>(r0), wc = wrapped - static_cast<float>(c0);
      const float* p0 = tgt_image.ptr<float>(r0);
      const float* p1 = tgt_image.ptr<float>(r0 + 1);
      const float top = p0[c0 + pad] + wc * (p0[c1] - p0[c0 + pad]);
      const float bottom = p1[c0 + pad] + wc * (p1[c1] - p1[c0 + pad]);
      const double e = top + wr * (bottom - top) - ref_image.at<float>(i, j + pad);
      cost_sum += e * e;
      ++cost_count;
    }
  }
  if (stats != nullptr) {
    stats->levels = levels;
    stats->final_cost = cost_count > 0 ? cost_sum / static_cast<double>(cost_count) : 0;
    stats->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  return result;
}

}  // namespace mm
