// The header of a WAV file (RIFF WAVE): enough to know the audio's duration before it is muxed
// (movie_writer.h holds the last frame until the video is as long as the audio).
#pragma once

#include <cstdint>
#include <string>

namespace mm {

struct WavInfo {
  int format_tag = 0;  // 1 integer PCM, 3 float (the sub-format's tag for WAVE_FORMAT_EXTENSIBLE)
  int channels = 0;
  int sample_rate_hz = 0;
  int bits_per_sample = 0;
  std::int64_t sample_frames = 0;  // samples per channel

  double duration_s() const { return sample_rate_hz > 0 ? static_cast<double>(sample_frames) / sample_rate_hz : 0; }
};

// Reads the "fmt " and "data" chunks' headers. A "data" size of 0 or 0xFFFFFFFF (written by a streaming
// writer that could not seek back) or beyond the file's end counts as "to the end of the file". Throws
// FormatError (one line) for a missing, unreadable or empty file, one that is not RIFF WAVE (RF64
// included), or a header with zero channels, rate or block size.
WavInfo ReadWavInfo(const std::string& path);

}  // namespace mm
