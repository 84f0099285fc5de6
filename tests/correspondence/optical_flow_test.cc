// Multi-channel optical flow on cylindrical scans, against scans with a known displacement field.
#include "builder/optical_flow.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "formats/error.h"

namespace mm {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A smooth, periodic-in-phi, textured "scan" f(row, col) with radius in mm and colours in 0..1.
struct Texture {
  struct Wave {
    double amp, fr, fc, phase;
  };
  std::vector<Wave> waves[4];
  int rows, cols;
  Texture(int rows_in, int cols_in, unsigned seed) : rows(rows_in), cols(cols_in) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0, 1);
    for (int c = 0; c < 4; ++c) {
      for (int k = 0; k < 12; ++k) {
        // Integer cycles around the cylinder keep the texture periodic in phi.
        const double cycles_col = std::floor(2 + 14 * u(rng));
        waves[c].push_back({c == 0 ? 0.8 + 1.5 * u(rng) : 0.03 + 0.05 * u(rng), (1 + 9 * u(rng)) / rows,
                            cycles_col / cols, 2 * kPi * u(rng)});
      }
    }
  }
  double Value(int c, double row, double col) const {
    double v = c == 0 ? 90.0 : 0.5;
    for (const Wave& w : waves[c]) v += w.amp * std::sin(2 * kPi * (w.fr * row + w.fc * col) + w.phase);
    return v;
  }
};

CylindricalScan MakeScan(int rows, int cols) {
  CylindricalScan scan;
  scan.height = rows;
  scan.width = cols;
  const std::size_t n = static_cast<std::size_t>(rows) * cols;
  scan.radius_mm.assign(n, 0);
  scan.red.assign(n, 0);
  scan.green.assign(n, 0);
  scan.blue.assign(n, 0);
  scan.valid.assign(n, 1);
  return scan;
}

// Target pixel q shows the reference's point q + d(q).
struct Warp {
  double amp_col, amp_row, shift_col, shift_row;
  int rows, cols;
  void D(double row, double col, double* dr, double* dc) const {
    *dc = shift_col + amp_col * std::sin(2 * kPi * row / rows + 0.4) * std::cos(2 * kPi * col / cols);
    *dr = shift_row + amp_row * std::cos(2 * kPi * col / cols * 2 + 0.2);
  }
  // Forward flow at reference pixel p: q - p where q + d(q) = p (fixed-point iteration).
  void Forward(double row, double col, double* fr, double* fc) const {
    double qr = row, qc = col;
    for (int k = 0; k < 100; ++k) {
      double dr, dc;
      D(qr, qc, &dr, &dc);
      qr = row - dr;
      qc = col - dc;
    }
    *fr = qr - row;
    *fc = qc - col;
  }
};

void Render(const Texture& tex, const Warp* warp, CylindricalScan* scan) {
  for (int i = 0; i < scan->height; ++i) {
    for (int j = 0; j < scan->width; ++j) {
      double r = i, c = j;
      if (warp != nullptr) {
        double dr, dc;
        warp->D(i, j, &dr, &dc);
        r += dr;
        c += dc;
      }
      const std::size_t k = scan->index(i, j);
      scan->radius_mm[k] = static_cast<float>(tex.Value(0, r, c));
      scan->red[k] = static_cast<float>(tex.Value(1, r, c));
      scan->green[k] = static_cast<float>(tex.Value(2, r, c));
      scan->blue[k] = static_cast<float>(tex.Value(3, r, c));
    }
  }
}

struct Errors {
  double mean = 0, p95 = 0;
};

// Endpoint errors (pixels) over reference pixels selected by `use`, away from the top and bottom rows.
template <typename Use>
Errors FlowErrors(const ScanFlow& flow, const Warp& warp, Use use) {
  std::vector<double> errors;
  for (int i = 8; i < flow.height - 8; ++i) {
    for (int j = 0; j < flow.width; ++j) {
      if (!use(i, j)) continue;
      double fr, fc;
      warp.Forward(i, j, &fr, &fc);
      const std::size_t k = static_cast<std::size_t>(i) * flow.width + j;
      errors.push_back(std::hypot(flow.d_row[k] - fr, flow.d_col[k] - fc));
    }
  }
  Errors e;
  for (double v : errors) e.mean += v;
  e.mean /= std::max<std::size_t>(1, errors.size());
  std::sort(errors.begin(), errors.end());
  e.p95 = errors.empty() ? 0 : errors[errors.size() * 95 / 100];
  return e;
}

TEST(ScanFlow, RecoversASmoothDeformationToATenthOfAPixel) {
  const int rows = 128, cols = 256;
  const Texture tex(rows, cols, 7);
  const Warp warp{3.0, 2.0, 1.5, -1.0, rows, cols};
  CylindricalScan reference = MakeScan(rows, cols), target = MakeScan(rows, cols);
  Render(tex, nullptr, &reference);
  Render(tex, &warp, &target);
  ScanFlowStats stats;
  const ScanFlow flow = ComputeScanFlow(reference, target, {}, &stats);
  const Errors e = FlowErrors(flow, warp, [](int, int) { return true; });
  std::printf("endpoint error: mean %.4f px, p95 %.4f px (%d levels, %.3f s)\n", e.mean, e.p95, stats.levels,
              stats.seconds);
  EXPECT_LT(e.mean, 0.1) << "p95 " << e.p95 << " levels " << stats.levels;
  EXPECT_LT(e.p95, 0.3);
  // Without any flow the error would be the displacement itself (several pixels): the test can fail.
  const Errors none = FlowErrors(ScanFlow{rows, cols, std::vector<float>(rows * cols, 0.f),
                                          std::vector<float>(rows * cols, 0.f), {}},
                                 warp, [](int, int) { return true; });
  EXPECT_GT(none.mean, 1.0);
}

TEST(ScanFlow, FollowsAShiftAcrossThePhiSeam) {
  const int rows = 96, cols = 192;
  const Texture tex(rows, cols, 11);
  const Warp warp{0.0, 0.0, 6.0, 0.0, rows, cols};  // 6 px in phi everywhere, also across column 0
  CylindricalScan reference = MakeScan(rows, cols), target = MakeScan(rows, cols);
  Render(tex, nullptr, &reference);
  Render(tex, &warp, &target);
  const ScanFlow flow = ComputeScanFlow(reference, target);
  const Errors seam = FlowErrors(flow, warp, [&](int, int j) { return j < 6 || j >= cols - 6; });
  std::printf("at the seam: mean %.4f px\n", seam.mean);
  EXPECT_LT(seam.mean, 0.1);
}

TEST(ScanFlow, HolesNeitherAttractNorBlockTheFlow) {
  const int rows = 128, cols = 256;
  const Texture tex(rows, cols, 3);
  const Warp warp{2.5, 1.5, 1.0, 0.5, rows, cols};
  CylindricalScan reference = MakeScan(rows, cols), target = MakeScan(rows, cols);
  Render(tex, nullptr, &reference);
  Render(tex, &warp, &target);
  // Missing data: a disc in the target (a mouth, say) and a band in the reference; values there are junk.
  auto in_disc = [&](int i, int j) { return std::hypot(i - 64.0, j - 128.0) < 12; };
  auto in_band = [&](int i, int j) { return i >= 20 && i < 26 && j >= 30 && j < 90; };
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      if (in_disc(i, j)) {
        target.valid[target.index(i, j)] = 0;
        target.radius_mm[target.index(i, j)] = 1e4f;
      }
      if (in_band(i, j)) {
        reference.valid[reference.index(i, j)] = 0;
        reference.red[reference.index(i, j)] = -50.f;
      }
    }
  }
  const ScanFlow flow = ComputeScanFlow(reference, target);
  auto near_hole = [&](int i, int j) { return std::hypot(i - 64.0, j - 128.0) < 20 || (i >= 14 && i < 32 && j >= 24 && j < 96); };
  const Errors outside = FlowErrors(flow, warp, [&](int i, int j) { return !near_hole(i, j); });
  const Errors around = FlowErrors(flow, warp, [&](int i, int j) { return near_hole(i, j); });
  std::printf("away from holes: mean %.4f px; around: mean %.4f px, p95 %.4f px\n", outside.mean, around.mean,
              around.p95);
  EXPECT_LT(outside.mean, 0.1);
  // In and around the holes the flow is carried over from the neighbourhood: still close to the truth.
  EXPECT_LT(around.mean, 0.5) << "p95 " << around.p95;
  EXPECT_LT(around.p95, 1.5);
}

TEST(ScanFlow, RejectsBadOptionsAndMismatchedScans) {
  ScanFlowOptions options;
  std::string error;
  EXPECT_TRUE(options.Check(&error));
  options.radius_weight = -1;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_NE(error.find("radius_weight"), std::string::npos);
  const CylindricalScan a = MakeScan(32, 64), b = MakeScan(32, 32);
  EXPECT_THROW(ComputeScanFlow(a, b), OptionsError);
  EXPECT_THROW(ComputeScanFlow(a, a, options), OptionsError);
}

}  // namespace
}  // namespace mm
