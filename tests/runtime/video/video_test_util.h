// Helpers of the video tests: a temporary folder, test audio made by the ffmpeg command line (lavfi's
// aevalsrc, so the click's time is exact by construction), decoding a movie's audio back, and finding
// the onset of a sound.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "runtime/video/subprocess.h"

namespace mm::testing {

// A fresh folder under the system's temporary folder, removed with everything in it.
class TempDir {
 public:
  TempDir() {
    std::string pattern = (std::filesystem::temp_directory_path() / "mm-video-test-XXXXXX").string();
    std::vector<char> buffer(pattern.begin(), pattern.end());
    buffer.push_back('\0');
    if (::mkdtemp(buffer.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = buffer.data();
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::string& path() const { return path_; }
  std::string File(const std::string& name) const { return path_ + "/" + name; }
  // The names of the files in the folder, sorted.
  std::vector<std::string> Names() const {
    std::vector<std::string> names;
    for (const auto& entry : std::filesystem::directory_iterator(path_)) names.push_back(entry.path().filename());
    std::sort(names.begin(), names.end());
    return names;
  }

 private:
  std::string path_;
};

inline std::string Join(const std::vector<std::string>& names) {
  std::string text;
  for (const std::string& n : names) text += (text.empty() ? "" : ", ") + n;
  return text;
}

// Runs ffmpeg with `args` (after "-hide_banner -loglevel error -nostdin -y"), failing the test on error.
inline ProcessResult Ffmpeg(const std::vector<std::string>& args) {
  std::vector<std::string> argv = {"ffmpeg", "-hide_banner", "-loglevel", "error", "-nostdin", "-y"};
  argv.insert(argv.end(), args.begin(), args.end());
  ProcessResult result = RunProcess(argv, "test ffmpeg");
  EXPECT_TRUE(result.ok()) << "ffmpeg " << result.Describe();
  return result;
}

// A mono 16-bit WAV of duration_s: silence, except a 1 kHz tone burst of 0.8 full scale from exactly
// onset_s for burst_s (aevalsrc evaluates t = n / rate, so the burst starts at sample onset_s * rate).
inline std::string MakeClickWav(const std::string& path, double duration_s, double onset_s, int rate_hz,
                                double burst_s = 0.05) {
  char expr[256];
  std::snprintf(expr, sizeof expr,
                "aevalsrc=if(gte(t\\,%.6f)*lt(t\\,%.6f)\\,0.8*sin(2*PI*1000*(t-%.6f))\\,0):s=%d:d=%.6f", onset_s,
                onset_s + burst_s, onset_s, rate_hz, duration_s);
  Ffmpeg({"-f", "lavfi", "-i", expr, "-c:a", "pcm_s16le", "file:" + path});
  return path;
}

// A movie's (or any file's) first audio stream decoded by ffmpeg to mono 16-bit at rate_hz.
inline std::vector<std::int16_t> DecodeAudio(const std::string& path, int rate_hz) {
  const ProcessResult r =
      Ffmpeg({"-i", "file:" + path, "-map", "0:a:0", "-f", "s16le", "-ac", "1", "-ar", std::to_string(rate_hz), "-"});
  std::vector<std::int16_t> samples(r.output.size() / 2);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const auto lo = static_cast<unsigned char>(r.output[2 * i]);
    const auto hi = static_cast<unsigned char>(r.output[2 * i + 1]);
    samples[i] = static_cast<std::int16_t>(static_cast<std::uint16_t>(lo | hi << 8));
  }
  return samples;
}

inline int Peak(const std::vector<std::int16_t>& samples) {
  int peak = 0;
  for (std::int16_t s : samples) peak = std::max(peak, std::abs(static_cast<int>(s)));
  return peak;
}

// The time of the first sample whose magnitude reaches `fraction` of the peak; -1 when silent.
inline double OnsetSeconds(const std::vector<std::int16_t>& samples, int rate_hz, double fraction) {
  const int peak = Peak(samples);
  if (peak == 0) return -1;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (std::abs(static_cast<int>(samples[i])) >= fraction * peak) return static_cast<double>(i) / rate_hz;
  }
  return -1;
}

// The peak magnitude of samples [from_s, to_s).
inline int PeakBetween(const std::vector<std::int16_t>& samples, int rate_hz, double from_s, double to_s) {
  const auto from = static_cast<std::size_t>(std::max(0.0, from_s * rate_hz));
  const auto to = std::min(samples.size(), static_cast<std::size_t>(std::max(0.0, to_s * rate_hz)));
  int peak = 0;
  for (std::size_t i = from; i < to; ++i) peak = std::max(peak, std::abs(static_cast<int>(samples[i])));
  return peak;
}

// The delay of `signal` against `reference` (same rate) that maximises their cross-correlation, searched
// over +-max_lag_s: a sync measurement that codec noise before a transient (AAC's pre-echo) cannot bias.
inline double DelaySeconds(const std::vector<std::int16_t>& reference, const std::vector<std::int16_t>& signal,
                           int rate_hz, double max_lag_s) {
  const int max_lag = static_cast<int>(std::lround(max_lag_s * rate_hz));
  const auto n = static_cast<int>(std::min(reference.size(), signal.size()));
  double best = -1;
  int best_lag = 0;
  for (int lag = -max_lag; lag <= max_lag; ++lag) {
    double sum = 0;
    for (int i = std::max(0, -lag); i < n && i + lag < n; ++i)
      sum += static_cast<double>(reference[i]) * signal[i + lag];
    if (sum > best) {
      best = sum;
      best_lag = lag;
    }
  }
  return static_cast<double>(best_lag) / rate_hz;
}

inline void WriteText(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

}  // namespace mm::testing
