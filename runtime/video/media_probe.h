// What a media file holds, asked of ffprobe (Debian package ffmpeg): the streams' codecs, sizes, rates,
// start times and durations, and the exact number of video frames.
#pragma once

#include <string>

namespace mm {

struct MediaInfo {
  double duration_s = 0;        // the container's
  double video_duration_s = 0;  // 0 without a video stream
  double video_start_s = 0;     // presentation time of the first frame (0 for our movies)
  double audio_duration_s = 0;  // 0 without an audio stream
  double audio_start_s = 0;     // presentation time of the first audio sample (after the edit list)
  int video_frames = 0;         // counted by decoding when asked to, else the container's count (0: unknown)
  double fps = 0;               // the average frame rate
  int width = 0;                // px
  int height = 0;               // px
  std::string video_codec;      // ffprobe's codec_name ("h264"), "" without a video stream
  std::string pixel_format;     // "yuv420p"
  std::string audio_codec;      // "aac", "" without an audio stream
  int audio_sample_rate_hz = 0;
  int audio_channels = 0;

  bool has_video() const { return !video_codec.empty(); }
  bool has_audio() const { return !audio_codec.empty(); }
};

// Runs `ffprobe -v error -print_format json -show_streams -show_format [-count_frames] PATH` and reads
// the first video stream (cover pictures skipped) and the first audio stream. count_frames decodes the
// whole video for the exact frame count (about as long as playing it back without display).
// FormatError (one line, quoting ffprobe's message) when the file is missing or not a media file;
// OptionsError when ffprobe cannot be started (set `ffprobe` to its path).
MediaInfo ProbeMedia(const std::string& path, const std::string& ffprobe = "ffprobe", bool count_frames = true);

}  // namespace mm
