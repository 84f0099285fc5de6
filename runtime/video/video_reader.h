// Videos read frame by frame (for tracking a face through a clip), with OpenCV's FFmpeg backend.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <string>

namespace mm {

class VideoReader {
 public:
  // Opens `path`. FormatError (one line) for a missing, empty or unreadable file and for one that holds
  // no video FFmpeg can decode. FFmpeg's own messages are silenced (OPENCV_FFMPEG_LOGLEVEL=-8 unless set
  // already: it only takes effect before the process opens its first OpenCV video).
  explicit VideoReader(const std::string& path);

  const std::string& path() const { return path_; }
  int width() const { return width_px_; }    // px, after the rotation the file asks for
  int height() const { return height_px_; }  // px
  double fps() const { return fps_; }        // the container's frame rate (average rate for variable-rate files)
  // The container's frame count: an estimate for many formats (FFmpeg derives it from the duration and
  // the frame rate when the container stores none); -1 when unknown. ProbeMedia(path).video_frames
  // counts by decoding.
  int frame_count() const { return frame_count_; }

  // The next frame as CV_8UC3 BGR of width() x height(); false at the end of the video (or when a frame
  // cannot be decoded: FFmpeg stops there).
  bool Read(cv::Mat* bgr8);
  int frames_read() const { return frames_read_; }  // = the index of the next frame Read returns
  // The presentation time of the frame last read, in ms from the video's start (for the last frames of a
  // stream with B-frames, which FFmpeg returns without a time while it drains, the previous frame's time
  // plus 1000 / fps()).
  double position_ms() const { return position_ms_; }

 private:
  std::string path_;
  cv::VideoCapture capture_;
  int width_px_ = 0;
  int height_px_ = 0;
  double fps_ = 0;
  int frame_count_ = -1;
  int frames_read_ = 0;
  double position_ms_ = 0;
};

}  // namespace mm
