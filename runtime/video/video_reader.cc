#include "runtime/video/video_reader.h"

#include <cmath>
#include <cstdlib>

#include "formats/error.h"

namespace mm {

VideoReader::VideoReader(const std::string& path) : path_(path) {
  CheckReadableFile(path_);
  // FFmpeg's own messages ("moov atom not found", decoding complaints) go to stderr at its "error" level
  // unless OpenCV is told otherwise, through this variable, read when its FFmpeg backend first starts;
  // our one-line FormatError says what went wrong instead. A value the user set is kept.
  ::setenv("OPENCV_FFMPEG_LOGLEVEL", "-8", /*overwrite=*/0);  // -8 = AV_LOG_QUIET
  if (!capture_.open(path_, cv::CAP_FFMPEG)) {
    throw FormatError(path_, "video", "a video FFmpeg can decode", "a file OpenCV's FFmpeg backend cannot open");
  }
  width_px_ = static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_WIDTH));
  height_px_ = static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_HEIGHT));
  if (width_px_ <= 0 || height_px_ <= 0) {
    throw FormatError(path_, "video", "a video stream with a size",
                      std::to_string(width_px_) + " x " + std::to_string(height_px_));
  }
  fps_ = capture_.get(cv::CAP_PROP_FPS);
  if (!std::isfinite(fps_) || fps_ < 0) fps_ = 0;
  const double count = capture_.get(cv::CAP_PROP_FRAME_COUNT);
  frame_count_ = std::isfinite(count) && count > 0 ? static_cast<int>(std::lround(count)) : -1;
}

bool VideoReader::Read(cv::Mat* bgr8) {
  if (!capture_.read(*bgr8) || bgr8->empty()) return false;
  const double position_ms = capture_.get(cv::CAP_PROP_POS_MSEC);
  // While the decoder drains its delayed frames at the end (B-frames), FFmpeg gives OpenCV no time
  // stamp and it reports 0: one frame after the previous one then.
  if (frames_read_ > 0 && !(position_ms > position_ms_) && fps_ > 0) {
    position_ms_ += 1000.0 / fps_;
  } else {
    position_ms_ = position_ms;
  }
  ++frames_read_;
  return true;
}

}  // namespace mm
