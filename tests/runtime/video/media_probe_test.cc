// ProbeMedia on files whose content is known by construction (ffmpeg-made WAVs, our movies), on files
// that are not media, and with a missing ffprobe.
#include "runtime/video/media_probe.h"

#include <gtest/gtest.h>

#include "formats/error.h"
#include "runtime/video/movie_writer.h"
#include "tests/runtime/video/video_test_util.h"

namespace mm {
namespace {

using testing::TempDir;

TEST(ProbeMedia, WavHasOnlyAudio) {
  TempDir dir;
  const std::string wav = testing::MakeClickWav(dir.File("a.wav"), 1.25, 0.5, 22050);
  const MediaInfo info = ProbeMedia(wav);
  EXPECT_FALSE(info.has_video());
  EXPECT_TRUE(info.has_audio());
  EXPECT_EQ(info.audio_codec, "pcm_s16le");
  EXPECT_EQ(info.audio_sample_rate_hz, 22050);
  EXPECT_EQ(info.audio_channels, 1);
  // 1.25 s is 27562.5 samples: ffmpeg writes 27563.
  EXPECT_NEAR(info.audio_duration_s, 27563 / 22050.0, 1e-6);
  EXPECT_NEAR(info.duration_s, 27563 / 22050.0, 1e-6);
  EXPECT_EQ(info.video_frames, 0);
}

TEST(ProbeMedia, CountsTheFramesOfAMovie) {
  TempDir dir;
  const std::string out = dir.File("m.mp4");
  MovieOptions options;
  options.fps = 24;
  MovieWriter writer(out, 100, 50, options);
  for (int i = 0; i < 37; ++i) writer.AddFrame(cv::Mat(50, 100, CV_8UC3, cv::Scalar(i, 2 * i, 3 * i)));
  writer.Finish(testing::MakeClickWav(dir.File("a.wav"), 37 / 24.0, 0.5, 48000));
  const MediaInfo counted = ProbeMedia(out);
  EXPECT_EQ(counted.video_frames, 37);
  EXPECT_NEAR(counted.fps, 24, 1e-9);
  EXPECT_EQ(counted.width, 100);
  EXPECT_EQ(counted.height, 50);
  EXPECT_EQ(counted.audio_sample_rate_hz, 48000);
  EXPECT_EQ(counted.audio_channels, 1);
  EXPECT_NEAR(counted.video_duration_s, 37 / 24.0, 1e-3);
  const MediaInfo listed = ProbeMedia(out, "ffprobe", /*count_frames=*/false);
  EXPECT_EQ(listed.video_frames, 37);  // the MP4's sample table
}

TEST(ProbeMedia, NotAMediaFileQuotesFfprobeOnOneLine) {
  TempDir dir;
  testing::WriteText(dir.File("notes.mp4"), "not a movie\n");
  try {
    ProbeMedia(dir.File("notes.mp4"));
    FAIL() << "no error";
  } catch (const FormatError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("Invalid data found when processing input"), std::string::npos) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
  }
  EXPECT_THROW(ProbeMedia(dir.File("missing.mp4")), FormatError);
}

TEST(ProbeMedia, MissingFfprobeNamesTheArgument) {
  TempDir dir;
  const std::string wav = testing::MakeClickWav(dir.File("a.wav"), 0.5, 0.1, 22050);
  try {
    ProbeMedia(wav, "mm-no-such-ffprobe");
    FAIL() << "no error";
  } catch (const OptionsError& e) {
    EXPECT_NE(std::string(e.what()).find("ProbeMedia.ffprobe = mm-no-such-ffprobe: not found on PATH"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace mm
