// Movie encoding speed: 640 x 480 frames through MovieWriter (raw BGR piped into ffmpeg, libx264,
// yuv420p) in output frames per second of wall time, per x264 preset and CRF, with and without the audio
// mux; and the decoding speed of VideoReader. Run pinned to one core (ffmpeg inherits the affinity, so
// our process and the encoder share it, as they will in the pipeline):
//   taskset -c 0 build/bin/mm_video_bench
// The content is photo-like and moving, not a constant colour (which x264 encodes almost for free): a
// blurred-noise texture with a gradient, rotating and zooming slowly, with fine grain, a moving dark
// ellipse (a mouth) and a bright disc; 50 distinct frames made before the clock starts, played forwards
// and backwards so consecutive frames always differ a little.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "runtime/video/movie_writer.h"
#include "runtime/video/subprocess.h"
#include "runtime/video/video_reader.h"

namespace {

constexpr int kWidth = 640;
constexpr int kHeight = 480;
constexpr int kDistinct = 50;
constexpr int kFramesPerMovie = 100;  // 4 s at 25 fps

const std::vector<cv::Mat>& Frames() {
  static const std::vector<cv::Mat> frames = [] {
    cv::RNG rng(7);
    const int margin = 64;
    const cv::Size size(kWidth + 2 * margin, kHeight + 2 * margin);
    // Noise blurred at a scale, rescaled to a standard deviation (grey levels); `channels` 1 (light and
    // shade, the same in B, G, R) or 3 (colour).
    const auto blotches = [&](double blur_px, double stddev, int channels) {
      cv::Mat noise(size, CV_32FC(channels));
      rng.fill(noise, cv::RNG::NORMAL, 0, 1);
      cv::Mat blurred;
      cv::GaussianBlur(noise, blurred, cv::Size(0, 0), blur_px);
      cv::Scalar mean;
      cv::Scalar dev;
      cv::meanStdDev(blurred, mean, dev);
      blurred *= stddev / dev[0];
      if (channels == 1) cv::merge(std::vector<cv::Mat>{blurred, blurred, blurred}, blurred);
      return blurred;
    };
    // Shapes of tens of px (objects, folds), texture of a few px (skin, cloth, paint), a little colour
    // and grain, on a gradient (light across a scene).
    cv::Mat texture = blotches(12, 35, 1) + blotches(2.5, 15, 1) + blotches(6, 10, 3) + blotches(0.6, 3, 3);
    for (int y = 0; y < texture.rows; ++y) {
      for (int x = 0; x < texture.cols; ++x) {
        texture.at<cv::Vec3f>(y, x) += cv::Vec3f(70 + 0.1f * x, 100 + 0.1f * y, 150 - 0.05f * x + 0.05f * y);
      }
    }
    cv::Mat base;
    texture.convertTo(base, CV_8UC3);
    std::vector<cv::Mat> out;
    for (int i = 0; i < kDistinct; ++i) {
      const double t = static_cast<double>(i) / kDistinct;
      const cv::Point2f centre(static_cast<float>(base.cols / 2 + 10 * std::sin(6.28 * t)),
                               static_cast<float>(base.rows / 2));
      const cv::Mat warp = cv::getRotationMatrix2D(centre, 3.0 * std::sin(6.28 * t), 1.0 + 0.03 * t);
      cv::Mat moved;
      cv::warpAffine(base, moved, warp, base.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
      cv::Mat frame = moved(cv::Rect(margin, margin, kWidth, kHeight)).clone();
      const int open_px = static_cast<int>(8 + 20 * std::abs(std::sin(12.56 * t)));
      cv::ellipse(frame, cv::Point(kWidth / 2, 330), cv::Size(60, open_px), 0, 0, 360, cv::Scalar(40, 30, 90), -1,
                  cv::LINE_AA);
      cv::circle(frame, cv::Point(100 + static_cast<int>(400 * t), 120), 30, cv::Scalar(230, 240, 250), -1,
                 cv::LINE_AA);
      out.push_back(frame);
    }
    return out;
  }();
  return frames;
}

const cv::Mat& FrameAt(int i) {
  const int period = 2 * kDistinct - 2;
  const int k = i % period;
  return Frames()[k < kDistinct ? k : period - k];
}

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("mm-video-bench-" + name)).string();
}

// A WAV of the movie's length (a 200 Hz tone) for the mux benchmark.
const std::string& AudioPath() {
  static const std::string path = [] {
    std::string p = TempPath("audio.wav");
    const mm::ProcessResult r =
        mm::RunProcess({"ffmpeg", "-hide_banner", "-loglevel", "error", "-nostdin", "-y", "-f", "lavfi", "-i",
                        "sine=f=200:r=22050:d=" + std::to_string(kFramesPerMovie / 25.0), "-c:a", "pcm_s16le", p},
                       "bench ffmpeg");
    if (!r.ok()) std::fprintf(stderr, "video_bench: cannot make %s: %s\n", p.c_str(), r.Describe().c_str());
    return p;
  }();
  return path;
}

void Encode(benchmark::State& state, const std::string& preset, int crf, bool audio) {
  mm::MovieOptions options;
  options.preset = preset;
  options.crf = crf;
  const std::string out = TempPath(preset + ".mp4");
  Frames();
  if (audio) AudioPath();
  for (auto _ : state) {
    mm::MovieWriter writer(out, kWidth, kHeight, options);
    for (int i = 0; i < kFramesPerMovie; ++i) writer.AddFrame(FrameAt(i));
    writer.Finish(audio ? AudioPath() : "");
  }
  state.counters["fps"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * kFramesPerMovie, benchmark::Counter::kIsRate);
  state.counters["kB_per_s_of_video"] =
      static_cast<double>(std::filesystem::file_size(out)) / 1000.0 / (kFramesPerMovie / options.fps);
  std::filesystem::remove(out);
}

void BM_Decode(benchmark::State& state) {
  const std::string movie = TempPath("decode.mp4");
  {
    mm::MovieWriter writer(movie, kWidth, kHeight);
    for (int i = 0; i < kFramesPerMovie; ++i) writer.AddFrame(FrameAt(i));
    writer.Finish("");
  }
  cv::Mat frame;
  int frames = 0;
  for (auto _ : state) {
    mm::VideoReader reader(movie);
    while (reader.Read(&frame)) ++frames;
  }
  state.counters["fps"] = benchmark::Counter(frames, benchmark::Counter::kIsRate);
  std::filesystem::remove(movie);
}

}  // namespace

// Wall time: the work happens in the ffmpeg child, which our CPU time does not see.
#define MM_ENCODE(name, preset, crf, audio)                                 \
  void name(benchmark::State& state) { Encode(state, preset, crf, audio); } \
  BENCHMARK(name)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3)

MM_ENCODE(BM_Encode_ultrafast_crf18, "ultrafast", 18, false);
MM_ENCODE(BM_Encode_superfast_crf18, "superfast", 18, false);
MM_ENCODE(BM_Encode_veryfast_crf18, "veryfast", 18, false);
MM_ENCODE(BM_Encode_veryfast_crf23, "veryfast", 23, false);
MM_ENCODE(BM_Encode_faster_crf18, "faster", 18, false);
MM_ENCODE(BM_Encode_medium_crf18, "medium", 18, false);
MM_ENCODE(BM_Encode_veryfast_crf18_with_audio, "veryfast", 18, true);
BENCHMARK(BM_Decode)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2);

BENCHMARK_MAIN();
