// VideoReader on movies of known content (made with MovieWriter), on files that are not videos, and on
// the real clip (tools/fetch-real-inputs.sh) against ffprobe's decoded frame count.
#include "runtime/video/video_reader.h"

#include <gtest/gtest.h>

#include <cstdio>

#include "formats/error.h"
#include "runtime/video/media_probe.h"
#include "runtime/video/movie_writer.h"
#include "tests/runtime/landmarks/real_inputs.h"
#include "tests/runtime/video/video_test_util.h"

namespace mm {
namespace {

using testing::TempDir;

TEST(VideoReader, ReadsEveryFrameInOrderWithItsTime) {
  TempDir dir;
  const std::string out = dir.File("ramp.mp4");
  MovieOptions options;
  options.fps = 30;
  MovieWriter writer(out, 80, 60, options);
  for (int i = 0; i < 45; ++i) writer.AddFrame(cv::Mat(60, 80, CV_8UC3, cv::Scalar::all(5 * i)));
  writer.Finish("");

  VideoReader reader(out);
  EXPECT_EQ(reader.width(), 80);
  EXPECT_EQ(reader.height(), 60);
  EXPECT_NEAR(reader.fps(), 30, 1e-6);
  EXPECT_EQ(reader.frame_count(), 45);  // MP4 stores the count
  cv::Mat frame;
  while (reader.Read(&frame)) {
    const int i = reader.frames_read() - 1;
    ASSERT_EQ(frame.type(), CV_8UC3);
    ASSERT_EQ(frame.size(), cv::Size(80, 60));
    EXPECT_NEAR(cv::mean(frame)[1], 5 * i, 3) << "frame " << i;
    EXPECT_NEAR(reader.position_ms(), 1000.0 * i / 30, 0.5) << "frame " << i;
  }
  EXPECT_EQ(reader.frames_read(), 45);
  EXPECT_FALSE(reader.Read(&frame));  // stays at the end
}

TEST(VideoReader, NotAVideoIsOneLineFormatError) {
  TempDir dir;
  testing::WriteText(dir.File("notes.mp4"), "these are notes, not a video\n");
  testing::MakeClickWav(dir.File("sound.wav"), 0.5, 0.1, 22050);
  testing::WriteText(dir.File("empty.mp4"), "");
  for (const char* name : {"notes.mp4", "sound.wav", "empty.mp4", "missing.mp4"}) {
    ::testing::internal::CaptureStderr();
    try {
      VideoReader reader(dir.File(name));
      ADD_FAILURE() << name << ": no error";
    } catch (const FormatError& e) {
      EXPECT_EQ(e.file(), dir.File(name));
      EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();
      std::printf("[ message  ] %s\n", e.what());
    }
    const std::string printed = ::testing::internal::GetCapturedStderr();
    EXPECT_EQ(printed, "") << name << ": OpenCV or FFmpeg printed on stderr";
  }
}

TEST(VideoReader, RealClipFrameCountMatchesFfprobe) {
  const std::string path = testing::RealInputPath("movie.avi");
  if (path.empty()) GTEST_SKIP() << testing::RealInputMissing("movie.avi");
  const MediaInfo info = ProbeMedia(path);
  VideoReader reader(path);
  EXPECT_EQ(reader.width(), info.width);
  EXPECT_EQ(reader.height(), info.height);
  EXPECT_NEAR(reader.fps(), info.fps, 1e-3);
  cv::Mat frame;
  int non_blank = 0;
  while (reader.Read(&frame)) {
    ASSERT_EQ(frame.size(), cv::Size(info.width, info.height));
    cv::Scalar mean;
    cv::Scalar stddev;
    cv::meanStdDev(frame, mean, stddev);
    if (stddev[1] > 5) ++non_blank;  // a picture, not a flat frame
  }
  std::printf(
      "[ measured ] %s: %d x %d, %.3f fps, %s; frames read %d, ffprobe counted %d, the reader's "
      "estimate %d\n",
      path.c_str(), info.width, info.height, info.fps, info.video_codec.c_str(), reader.frames_read(),
      info.video_frames, reader.frame_count());
  EXPECT_GT(info.video_frames, 0);
  EXPECT_EQ(reader.frames_read(), info.video_frames);
  EXPECT_EQ(non_blank, reader.frames_read());
  // The container's estimate, documented as such: within 2 frames for this clip.
  EXPECT_NEAR(reader.frame_count(), info.video_frames, 2);
}

}  // namespace
}  // namespace mm
