// The reanimated frames and the speech audio as one MP4 that every player plays: H.264 (libx264,
// yuv420p) and AAC, in sync (docs/VIDEO.md).
//
// The frames are piped, raw BGR, into an ffmpeg child process that encodes them as they come (nothing is
// kept in memory but the last frame). Finish() then muxes the speech WAV in with a second, fast ffmpeg
// run that copies the video and encodes the audio. Both write temporary files next to the output; the
// output appears, by an atomic rename, only when everything succeeded, so a failed or abandoned movie
// never replaces an existing file with a broken one.
//
// Sizes: yuv420p halves the chroma both ways, so H.264 needs an even width and height. An odd width
// (height) is padded by one column (row) on the right (bottom) that repeats the last one; no pixel of
// the frames is lost. encoded_width_px() / encoded_height_px() give the movie's size.
//
// Sync and durations: frame i is shown from i / fps to (i + 1) / fps. The audio starts at 0 (AAC's
// encoder delay of 1024 samples is hidden by the MP4 edit list ffmpeg writes, which players and ffmpeg
// honour). When the audio is longer than the frames, the last frame is held (repeated) until the video
// lasts ceil(audio_duration_s * fps) frames: no speech is cut, and a caller that rendered exactly that
// many frames gets none added. When the audio is shorter, it is padded with silence to the video's
// length. Either way both streams last frames_encoded() / fps in the container (ffprobe's durations
// agree to 1 ms; ffmpeg 5.1 decodes up to one AAC frame, 1024 samples, more at the end).
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <string>

namespace mm {

class AtomicFile;
class PipedProcess;

struct MovieOptions {
  double fps = 25;  // frames per second, in (0, 240]
  int crf = 18;     // x264 constant rate factor, 0..51: 0 lossless, 18 looks lossless, +6 ~ half the size
  std::string preset = "veryfast";  // x264 preset: ultrafast, superfast, veryfast, faster, fast, medium, slow, ...
  int audio_bitrate_kbps = 128;     // AAC, in 16..512
  int threads = 0;                  // x264's threads, 0..64; 0 = its own choice (1.5 per core)
  std::string ffmpeg = "ffmpeg";    // the ffmpeg program: a name searched on PATH, or a path
  void Check() const;
};

// One movie being written. Not thread-safe; one writer per output file.
class MovieWriter {
 public:
  // Checks the options, the size (1..16384 px each way) and that the output's folder exists and is
  // writable (FormatError), and starts the encoder; OptionsError "MovieOptions.ffmpeg = ...: not found on
  // PATH ..." when ffmpeg cannot be started. Nothing under `path` changes until Finish() succeeds.
  MovieWriter(std::string path, int width_px, int height_px, const MovieOptions& options = MovieOptions());
  // Without a successful Finish(): kills the encoder and removes the temporary files; `path` is untouched.
  ~MovieWriter();
  MovieWriter(const MovieWriter&) = delete;
  MovieWriter& operator=(const MovieWriter&) = delete;

  // Appends one frame: CV_8UC3 BGR of exactly width_px x height_px (else OptionsError, the writer stays
  // usable). FormatError with ffmpeg's last stderr line when the encoder has failed (the writer is then
  // dead: only destruction remains).
  void AddFrame(const cv::Mat& bgr8);

  // Ends the movie: holds the last frame while the audio is longer, closes the encoder, muxes the audio
  // (a WAV file; "" for a silent movie) and renames the result to `path`. OptionsError when no frame was
  // added; FormatError for an unreadable or non-WAV audio file (the writer is left as it was: Finish may
  // be called again) and for ffmpeg failing (one line quoting its last stderr line; the writer is dead).
  void Finish(const std::string& audio_wav_path);

  const std::string& path() const { return path_; }
  int width_px() const { return width_px_; }
  int height_px() const { return height_px_; }
  int encoded_width_px() const { return encoded_width_px_; }    // width_px rounded up to even
  int encoded_height_px() const { return encoded_height_px_; }  // height_px rounded up to even
  int frames_added() const { return frames_added_; }
  int frames_encoded() const { return frames_encoded_; }  // frames_added() + the held frames
  bool finished() const { return state_ == State::kFinished; }

 private:
  enum class State { kOpen, kFinished, kFailed };

  void WriteEncoded(const cv::Mat& frame);  // an encoded-size frame to the encoder
  [[noreturn]] void FailWithEncoder(const std::string& stage);

  std::string path_;
  int width_px_ = 0;
  int height_px_ = 0;
  int encoded_width_px_ = 0;
  int encoded_height_px_ = 0;
  MovieOptions options_;
  std::unique_ptr<AtomicFile> video_file_;  // the encoder's output, without audio
  std::unique_ptr<PipedProcess> encoder_;
  cv::Mat last_frame_;  // encoded size, for holding it
  int frames_added_ = 0;
  int frames_encoded_ = 0;
  State state_ = State::kOpen;
};

// The number of frames that cover `duration_s` at `fps`: ceil(duration_s * fps), a product within 1e-6
// frames of an integer counting as that integer (2.0 s at 25 fps is 50 frames, not 51).
int FramesCovering(double duration_s, double fps);

// `path` as ffmpeg's file URL ("file:PATH"), so that a name with a colon ("take:2.wav") is not read as a
// protocol.
std::string FileUrl(const std::string& path);

}  // namespace mm
