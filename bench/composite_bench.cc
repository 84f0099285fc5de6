// Compositing speed at 640 x 480 with a face-sized ellipse (200 x 250 px): the background continuation of
// section 3.3 (once per still) with both distance methods, and the per-frame coverage ramp and blend.
// Run pinned to one core:
//   taskset -c 0 build/bin/mm_composite_bench
#include <benchmark/benchmark.h>

#include <cmath>
#include <opencv2/core.hpp>

#include "runtime/composite/background_continuation.h"
#include "runtime/composite/composite.h"

namespace {

constexpr int kWidth = 640, kHeight = 480;

// A textured photograph stand-in and the fit's face mask: an ellipse of semi-axes 100 x 125 px.
struct Frame {
  cv::Mat image;      // CV_8UC3
  cv::Mat mask;       // CV_8UC1
  cv::Mat face_rgb;   // CV_32FC3, the rendered face's colour (r, g, b)
  cv::Mat face_bgr8;  // CV_8UC3
};

const Frame& TheFrame() {
  static const Frame frame = [] {
    Frame f;
    f.image.create(kHeight, kWidth, CV_8UC3);
    f.mask.create(kHeight, kWidth, CV_8UC1);
    f.face_rgb.create(kHeight, kWidth, CV_32FC3);
    for (int y = 0; y < kHeight; ++y) {
      for (int x = 0; x < kWidth; ++x) {
        const double v = 128 + 60 * std::sin(x / 5.0 + y / 17.0) + 40 * std::cos(y / 7.0);
        const uchar g = cv::saturate_cast<uchar>(v);
        f.image.at<cv::Vec3b>(y, x) = cv::Vec3b(g, static_cast<uchar>(g / 2 + 60), 255 - g);
        const bool inside = std::pow((x - 320) / 100.0, 2) + std::pow((y - 240) / 125.0, 2) < 1;
        f.mask.at<uchar>(y, x) = inside ? 255 : 0;
        f.face_rgb.at<cv::Vec3f>(y, x) = inside ? cv::Vec3f(0.8f, 0.6f, 0.5f) : cv::Vec3f(0, 0, 0);
      }
    }
    f.face_rgb.convertTo(f.face_bgr8, CV_8UC3, 255);
    return f;
  }();
  return frame;
}

void ContinueWith(benchmark::State& state, mm::DistanceMethod method) {
  const Frame& f = TheFrame();
  mm::BackgroundContinuationOptions options;
  options.stripe_width_px = mm::StripeWidthPx(15, 800, 600);  // 20 px: 15 mm at 600 mm, f = 800 px
  options.method = method;
  for (auto _ : state) {
    mm::ContinuedBackground c = mm::ContinueBackground(f.image, f.mask, options);
    benchmark::DoNotOptimize(c.image.data);
  }
}

void BM_ContinueBackgroundExact(benchmark::State& state) { ContinueWith(state, mm::DistanceMethod::kExact); }
void BM_ContinueBackgroundIterative(benchmark::State& state) { ContinueWith(state, mm::DistanceMethod::kIterative); }
BENCHMARK(BM_ContinueBackgroundExact)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ContinueBackgroundIterative)->Unit(benchmark::kMillisecond);

void BM_CoverageFromMask(benchmark::State& state) {
  const Frame& f = TheFrame();
  for (auto _ : state) {
    cv::Mat alpha = mm::CoverageFromMask(f.mask);
    benchmark::DoNotOptimize(alpha.data);
  }
}
BENCHMARK(BM_CoverageFromMask)->Unit(benchmark::kMicrosecond);

void CompositeWith(benchmark::State& state, const cv::Mat& face) {
  const Frame& f = TheFrame();
  const cv::Mat alpha = mm::CoverageFromMask(f.mask);
  cv::Mat image = f.image.clone();
  for (auto _ : state) {
    mm::CompositeOver(face, alpha, &image);
    benchmark::DoNotOptimize(image.data);
  }
}
void BM_CompositeOverFloatFace(benchmark::State& state) { CompositeWith(state, TheFrame().face_rgb); }
void BM_CompositeOverByteFace(benchmark::State& state) { CompositeWith(state, TheFrame().face_bgr8); }
BENCHMARK(BM_CompositeOverFloatFace)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CompositeOverByteFace)->Unit(benchmark::kMicrosecond);

// One frame's whole compositing: the ramp from the render mask, then the blend.
void BM_CoverageAndComposite(benchmark::State& state) {
  const Frame& f = TheFrame();
  cv::Mat image = f.image.clone();
  for (auto _ : state) {
    const cv::Mat alpha = mm::CoverageFromMask(f.mask);
    mm::CompositeOver(f.face_rgb, alpha, &image);
    benchmark::DoNotOptimize(image.data);
  }
}
BENCHMARK(BM_CoverageAndComposite)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
