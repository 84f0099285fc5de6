#include "runtime/video/movie_writer.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/options.h"
#include "runtime/video/subprocess.h"
#include "runtime/video/wav_info.h"

namespace mm {

namespace {

constexpr int kMaxSidePx = 16384;

const std::array<const char*, 10> kPresets = {"ultrafast", "superfast", "veryfast", "faster",   "fast",
                                              "medium",    "slow",      "slower",   "veryslow", "placebo"};

std::string Number(double value) {
  std::ostringstream out;
  out.precision(17);
  out << value;
  return out.str();
}

std::string SizeText(const cv::Mat& m) {
  return std::to_string(m.cols) + " x " + std::to_string(m.rows) + " " + cv::typeToString(m.type());
}

// The common head of every ffmpeg command line: errors only, no banner or progress, overwrite the
// temporary output ffmpeg is given.
std::vector<std::string> FfmpegHead(const MovieOptions& options) {
  return {options.ffmpeg, "-hide_banner", "-nostats", "-loglevel", "error", "-y"};
}

}  // namespace

std::string FileUrl(const std::string& path) { return "file:" + path; }

void MovieOptions::Check() const {
  const OptionChecker check("MovieOptions");
  check.Require(std::isfinite(fps) && fps > 0 && fps <= 240, "fps", fps, "must be in (0, 240]");
  check.Require(crf >= 0 && crf <= 51, "crf", crf, "must be in 0..51");
  check.Require(
      std::find_if(kPresets.begin(), kPresets.end(), [&](const char* p) { return preset == p; }) != kPresets.end(),
      "preset", preset, "must be an x264 preset (ultrafast, superfast, veryfast, ..., placebo)");
  check.Require(audio_bitrate_kbps >= 16 && audio_bitrate_kbps <= 512, "audio_bitrate_kbps", audio_bitrate_kbps,
                "must be in 16..512");
  check.Require(threads >= 0 && threads <= 64, "threads", threads, "must be in 0..64");
  check.Require(!ffmpeg.empty(), "ffmpeg", "\"\"", "must name the ffmpeg program (a name on PATH or a path)");
}

int FramesCovering(double duration_s, double fps) {
  const double frames = duration_s * fps;
  const double nearest = std::round(frames);
  if (std::abs(frames - nearest) < 1e-6) return static_cast<int>(nearest);
  return static_cast<int>(std::ceil(frames));
}

MovieWriter::MovieWriter(std::string path, int width_px, int height_px, const MovieOptions& options)
    : path_(std::move(path)),
      width_px_(width_px),
      height_px_(height_px),
      encoded_width_px_(width_px + (width_px & 1)),
      encoded_height_px_(height_px + (height_px & 1)),
      options_(options) {
  options_.Check();
  const OptionChecker check("MovieWriter");
  check.Require(width_px >= 1 && width_px <= kMaxSidePx, "width_px", width_px, "must be in 1..16384");
  check.Require(height_px >= 1 && height_px <= kMaxSidePx, "height_px", height_px, "must be in 1..16384");
  // The output's folder is checked here, before any frame is made: the temporary file is created in it.
  // Committed as it is for a silent movie; with audio, the muxed movie is another temporary file.
  video_file_ = std::make_unique<AtomicFile>(path_);
  std::vector<std::string> argv = FfmpegHead(options_);
  const std::vector<std::string> encode = {
      "-f", "rawvideo", "-pix_fmt", "bgr24", "-video_size",
      std::to_string(encoded_width_px_) + "x" + std::to_string(encoded_height_px_), "-framerate", Number(options_.fps),
      "-i", "pipe:0", "-c:v", "libx264", "-preset", options_.preset, "-crf", std::to_string(options_.crf),
      // Limited-range BT.601 (swscale's matrix for RGB -> YUV), and said so in the stream: what players
      // assume for untagged SD video too, and what OpenCV's reader converts back with. accurate_rnd: the
      // default fast path is 2 to 5 levels off on grey (docs/VIDEO.md).
      "-sws_flags", "area+accurate_rnd", "-pix_fmt", "yuv420p", "-colorspace", "smpte170m", "-color_primaries", "bt709",
      "-color_trc", "bt709", "-color_range", "tv"};
  argv.insert(argv.end(), encode.begin(), encode.end());
  if (options_.threads > 0) {
    argv.push_back("-threads");
    argv.push_back(std::to_string(options_.threads));
  }
  const std::vector<std::string> tail = {"-movflags", "+faststart", "-f", "mp4", FileUrl(video_file_->temp_path())};
  argv.insert(argv.end(), tail.begin(), tail.end());
  encoder_ = std::make_unique<PipedProcess>(argv, "MovieOptions.ffmpeg");
}

MovieWriter::~MovieWriter() = default;  // encoder_ kills ffmpeg, video_file_ removes its temporary file

void MovieWriter::FailWithEncoder(const std::string& stage) {
  state_ = State::kFailed;
  const ProcessResult result = encoder_->Wait();
  throw FormatError(path_, "ffmpeg (" + stage + ")", "a successful encode", result.Describe());
}

void MovieWriter::WriteEncoded(const cv::Mat& frame) {
  if (!encoder_->Write(frame.data, frame.total() * frame.elemSize())) {
    FailWithEncoder("encoding frame " + std::to_string(frames_encoded_));
  }
  ++frames_encoded_;
}

void MovieWriter::AddFrame(const cv::Mat& bgr8) {
  if (state_ != State::kOpen) {
    throw std::logic_error("MovieWriter::AddFrame: " + path_ + " is already " +
                           (state_ == State::kFinished ? "finished" : "failed"));
  }
  if (bgr8.type() != CV_8UC3 || bgr8.cols != width_px_ || bgr8.rows != height_px_) {
    throw OptionsError("MovieWriter::AddFrame: frame " + std::to_string(frames_added_) + " of " + path_ + " is " +
                       SizeText(bgr8) + ": must be " + std::to_string(width_px_) + " x " + std::to_string(height_px_) +
                       " CV_8UC3 (BGR)");
  }
  if (encoded_width_px_ != width_px_ || encoded_height_px_ != height_px_) {
    cv::copyMakeBorder(bgr8, last_frame_, 0, encoded_height_px_ - height_px_, 0, encoded_width_px_ - width_px_,
                       cv::BORDER_REPLICATE);
  } else {
    bgr8.copyTo(last_frame_);  // continuous, and kept for holding it
  }
  ++frames_added_;
  WriteEncoded(last_frame_);
}

void MovieWriter::Finish(const std::string& audio_wav_path) {
  if (state_ != State::kOpen) {
    throw std::logic_error("MovieWriter::Finish: " + path_ + " is already " +
                           (state_ == State::kFinished ? "finished" : "failed"));
  }
  if (frames_added_ == 0) throw OptionsError("MovieWriter::Finish: " + path_ + ": no frame was added");
  // The audio is checked before anything changes, so that a wrong path can be corrected.
  WavInfo audio;
  if (!audio_wav_path.empty()) {
    audio = ReadWavInfo(audio_wav_path);
    if (audio.sample_frames == 0) throw FormatError(audio_wav_path, "\"data\" chunk", "audio samples", "none");
  }
  state_ = State::kFailed;  // until the end: whatever throws from here on ends the writer
  const int covering = audio_wav_path.empty() ? 0 : FramesCovering(audio.duration_s(), options_.fps);
  while (frames_encoded_ < covering) WriteEncoded(last_frame_);  // hold the last frame
  last_frame_.release();
  const ProcessResult encoded = encoder_->Wait();
  if (!encoded.ok()) {
    throw FormatError(path_, "ffmpeg (encoding the video)", "a successful encode", encoded.Describe());
  }
  if (audio_wav_path.empty()) {
    video_file_->Commit();
  } else {
    AtomicFile output(path_);
    const double video_s = frames_encoded_ / options_.fps;
    char whole_dur[64];
    std::snprintf(whole_dur, sizeof whole_dur, "apad=whole_dur=%.6f", video_s);
    std::vector<std::string> argv = FfmpegHead(options_);
    // A shorter audio ends in silence at the video's end (apad).
    const std::vector<std::string> mux = {"-nostdin",
                                          "-i",
                                          FileUrl(video_file_->temp_path()),
                                          "-i",
                                          FileUrl(audio_wav_path),
                                          "-map",
                                          "0:v:0",
                                          "-map",
                                          "1:a:0",
                                          "-c:v",
                                          "copy",
                                          "-af",
                                          whole_dur,
                                          "-c:a",
                                          "aac",
                                          "-b:a",
                                          std::to_string(options_.audio_bitrate_kbps) + "k",
                                          "-movflags",
                                          "+faststart",
                                          "-f",
                                          "mp4",
                                          FileUrl(output.temp_path())};
    argv.insert(argv.end(), mux.begin(), mux.end());
    const ProcessResult muxed = RunProcess(argv, "MovieOptions.ffmpeg");
    if (!muxed.ok()) {
      throw FormatError(path_, "ffmpeg (muxing the audio " + audio_wav_path + ")", "a successful mux",
                        muxed.Describe());
    }
    output.Commit();
  }
  encoder_.reset();
  video_file_.reset();  // removes the silent video's temporary file unless it was committed
  state_ = State::kFinished;
}

}  // namespace mm
