// Multi-channel optical flow on cylindrical scans, against scans with a known displacement field.
#include "builder/correspondence/optical_flow.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <random>

#include "formats/error.h"
#include "formats/options.h"
#include "tests/builder/test_scans.h"

namespace mm {
namespace {

using testing::Errors;
using testing::FlowErrors;
using testing::kPi;
using testing::Texture;
using testing::Warp;

// The texture of these tests is a sum of sine waves with periods of 13 px and more; the default colour
// band-pass (3 px, tuned for the scans' fine skin and lip texture) would remove most of its signal, so the
// tests of the flow's mechanics run the defaults without it.
ScanFlowOptions SmoothTextureOptions() {
  ScanFlowOptions options;
  options.color_highpass_sigma_px = 0;
  return options;
}

TEST(ScanFlow, RecoversASmoothDeformationToATenthOfAPixel) {
  const int rows = 128, cols = 256;
  const Texture tex(rows, cols, 7);
  const Warp warp{3.0, 2.0, 1.5, -1.0, rows, cols};
  CylindricalScan reference = testing::RenderScan(rows, cols, tex, nullptr);
  CylindricalScan target = testing::RenderScan(rows, cols, tex, &warp);
  ScanFlowStats stats;
  const ScanFlow flow = ComputeScanFlow(reference, target, SmoothTextureOptions(), &stats);
  const Errors e = FlowErrors(flow, warp, [](int, int) { return true; });
  std::printf("endpoint error: mean %.4f px, p95 %.4f px (%d levels, %.3f s)\n", e.mean, e.p95, stats.levels,
              stats.seconds);
  EXPECT_LT(e.mean, 0.1) << "p95 " << e.p95 << " levels " << stats.levels;
  EXPECT_LT(e.p95, 0.3);
  // Without any flow the error would be the displacement itself (several pixels): the test can fail.
  const Errors none =
      FlowErrors(ScanFlow{rows, cols, std::vector<float>(rows * cols, 0.f), std::vector<float>(rows * cols, 0.f), {}},
                 warp, [](int, int) { return true; });
  EXPECT_GT(none.mean, 1.0);
}

TEST(ScanFlow, FollowsAShiftAcrossThePhiSeam) {
  const int rows = 96, cols = 192;
  const Texture tex(rows, cols, 11);
  const Warp warp{0.0, 0.0, 6.0, 0.0, rows, cols};  // 6 px in phi everywhere, also across column 0
  CylindricalScan reference = testing::RenderScan(rows, cols, tex, nullptr);
  CylindricalScan target = testing::RenderScan(rows, cols, tex, &warp);
  const ScanFlow flow = ComputeScanFlow(reference, target);
  const Errors seam = FlowErrors(flow, warp, [&](int, int j) { return j < 6 || j >= cols - 6; });
  std::printf("at the seam: mean %.4f px\n", seam.mean);
  EXPECT_LT(seam.mean, 0.1);
}

// Bootstrapping starts the flow from the mapping an approximation gives (ComputeScanFlow's `initial`): a
// displacement far beyond the pyramid's reach from zero is refined to the truth from a start that is off by
// a smooth 1.5 px.
TEST(ScanFlow, RefinesAnInitialFlowFromAGivenLevel) {
  const int rows = 128, cols = 256;
  const Texture tex(rows, cols, 5);
  const Warp warp{2.0, 1.0, 70.0, 9.0, rows, cols};
  const CylindricalScan reference = testing::RenderScan(rows, cols, tex, nullptr);
  const CylindricalScan target = testing::RenderScan(rows, cols, tex, &warp);
  ScanFlow start{rows, cols, std::vector<float>(rows * cols), std::vector<float>(rows * cols), {}};
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      double fr, fc;
      warp.Forward(i, j, &fr, &fc);
      start.d_row[static_cast<std::size_t>(i) * cols + j] = static_cast<float>(fr + 1.5 * std::sin(2 * kPi * j / cols));
      start.d_col[static_cast<std::size_t>(i) * cols + j] = static_cast<float>(fc + 1.5 * std::cos(2 * kPi * i / rows));
    }
  }
  auto all = [](int, int) { return true; };
  const Errors before = FlowErrors(start, warp, all);
  ScanFlowOptions options = SmoothTextureOptions();
  options.initial_flow_level = 1;
  const Errors refined = FlowErrors(ComputeScanFlow(reference, target, options, nullptr, &start), warp, all);
  const Errors from_zero = FlowErrors(ComputeScanFlow(reference, target, SmoothTextureOptions()), warp, all);
  std::printf("endpoint error: start %.3f px, refined from level 1 %.4f px, from zero %.3f px\n", before.mean,
              refined.mean, from_zero.mean);
  EXPECT_GT(before.mean, 1.0);
  EXPECT_LT(refined.mean, 0.1);
  EXPECT_GT(from_zero.mean, 5.0);  // the displacement is out of reach without the start
  ScanFlow wrong_size = start;
  wrong_size.d_row.pop_back();
  EXPECT_THROW(ComputeScanFlow(reference, target, options, nullptr, &wrong_size), OptionsError);
}

// The options' key (part of the model builder's cache key) changes with any field, also the last added.
TEST(ScanFlow, OptionsKeyNamesEveryChange) {
  const ScanFlowOptions defaults;
  EXPECT_EQ(defaults.Key(), ScanFlowOptions().Key());
  ScanFlowOptions a = defaults, b = defaults, c = defaults;
  a.color_weight = 8.0001f;
  b.initial_flow_level = 3;
  c.variational_occlusion = false;
  for (const ScanFlowOptions* changed : {&a, &b, &c}) EXPECT_NE(changed->Key(), defaults.Key());
  EXPECT_NE(ScanFlowOptions::CrossSubject().Key(), defaults.Key());
}

TEST(ScanFlow, HolesNeitherAttractNorBlockTheFlow) {
  const int rows = 128, cols = 256;
  const Texture tex(rows, cols, 3);
  const Warp warp{2.5, 1.5, 1.0, 0.5, rows, cols};
  CylindricalScan reference = testing::RenderScan(rows, cols, tex, nullptr);
  CylindricalScan target = testing::RenderScan(rows, cols, tex, &warp);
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
  const ScanFlow flow = ComputeScanFlow(reference, target, SmoothTextureOptions());
  auto near_hole = [&](int i, int j) {
    return std::hypot(i - 64.0, j - 128.0) < 20 || (i >= 14 && i < 32 && j >= 24 && j < 96);
  };
  const Errors outside = FlowErrors(flow, warp, [&](int i, int j) { return !near_hole(i, j); });
  const Errors around = FlowErrors(flow, warp, [&](int i, int j) { return near_hole(i, j); });
  std::printf("away from holes: mean %.4f px; around: mean %.4f px, p95 %.4f px\n", outside.mean, around.mean,
              around.p95);
  EXPECT_LT(outside.mean, 0.1);
  // In and around the holes the flow is carried over from the neighbourhood: still close to the truth.
  // Measured: 0.106 px mean (0.094 before the mouth-opening channel; with the window model alone it was 0.35 /
  // 0.89 px).
  EXPECT_LT(around.mean, 0.15) << "p95 " << around.p95;
  EXPECT_LT(around.p95, 0.3);
}

TEST(ScanFlow, RejectsBadOptionsAndMismatchedScans) {
  ScanFlowOptions options;
  EXPECT_NO_THROW(options.Check());
  EXPECT_EQ(OptionsProblem(options), "");
  options.radius_weight = -1;
  EXPECT_THROW(options.Check(), OptionsError);
  std::string error = OptionsProblem(options);
  EXPECT_NE(error.find("ScanFlowOptions.radius_weight = -1"), std::string::npos) << error;
  options = {};
  options.variational_sor_omega = 2.0f;
  error = OptionsProblem(options);
  EXPECT_NE(error.find("variational_sor_omega = 2"), std::string::npos) << error;
  options = {};
  options.iterations_per_level = 0;
  options.variational_warps = 0;
  error = OptionsProblem(options);
  EXPECT_NE(error.find("at least one"), std::string::npos) << error;
  // The options added for the initial flow, the second coarse pass and the mouth terms: each rule names its
  // field.
  auto expect_named = [&](const char* field, const std::function<void(ScanFlowOptions*)>& set) {
    ScanFlowOptions bad;
    set(&bad);
    const std::string problem = OptionsProblem(bad);
    EXPECT_FALSE(problem.empty()) << field;
    EXPECT_NE(problem.find(field), std::string::npos) << problem;
  };
  expect_named("initial_flow_level", [](ScanFlowOptions* o) { o->initial_flow_level = -2; });
  expect_named("alternative_cost_ratio", [](ScanFlowOptions* o) { o->alternative_cost_ratio = 0; });
  expect_named("teeth_target_fraction", [](ScanFlowOptions* o) { o->teeth_target_fraction = 1.5f; });
  expect_named("opening_sigma_px", [](ScanFlowOptions* o) { o->opening_sigma_px = 0; });
  expect_named("fine_smoothness_levels", [](ScanFlowOptions* o) { o->fine_smoothness_levels = -2; });
  options = {};
  options.iterations_per_level = 0;  // the variational refinement alone is a complete flow
  EXPECT_EQ(OptionsProblem(options), "");
  options.radius_weight = -1;
  CylindricalScan a, b;
  a.Resize(32, 64);
  b.Resize(32, 32);
  EXPECT_THROW(ComputeScanFlow(a, b), OptionsError);
  EXPECT_THROW(ComputeScanFlow(a, a, options), OptionsError);
}

}  // namespace
}  // namespace mm
