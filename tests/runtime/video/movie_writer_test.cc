// The movie writer measured on its own output: ffprobe's view of the streams, the frames decoded back with
// VideoReader and the audio decoded back by ffmpeg. The sync test is a real measurement: a white flash at
// exactly 1.000 s in the frames and a tone burst at exactly 1.000 s in the WAV must come back at the same
// time from the MP4, within one frame. At 22050 Hz (espeak-ng's rate) AAC's encoder delay of 1024 samples
// is 46 ms, more than a 25 fps frame, so an MP4 without the edit list that hides it fails the test.
#include "runtime/video/movie_writer.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "formats/error.h"
#include "formats/options.h"
#include "runtime/video/media_probe.h"
#include "runtime/video/video_reader.h"
#include "runtime/video/wav_info.h"
#include "tests/runtime/video/video_test_util.h"

namespace mm {
namespace {

using testing::DecodeAudio;
using testing::MakeClickWav;
using testing::OnsetSeconds;
using testing::TempDir;

constexpr int kDecodeRateHz = 16000;
// The onset is where the decoded audio first reaches half its peak. AAC spreads quantisation noise over
// the transform block before a transient (pre-echo: up to ~15 % of the peak, 12 ms ahead at 16 kHz), so a
// lower threshold would measure the codec's noise, not the timing.
constexpr double kOnsetFraction = 0.5;

cv::Mat Grey(int width, int height, int level) { return cv::Mat(height, width, CV_8UC3, cv::Scalar::all(level)); }

bool OneLine(const std::string& text) { return text.find('\n') == std::string::npos; }

// The indices of the decoded frames brighter than mid-grey, and the number of frames.
std::vector<int> BrightFrames(const std::string& path, int* frame_count, std::vector<double>* times_ms = nullptr) {
  VideoReader reader(path);
  std::vector<int> bright;
  cv::Mat frame;
  while (reader.Read(&frame)) {
    if (cv::mean(frame)[0] > 128) {
      bright.push_back(reader.frames_read() - 1);
      if (times_ms != nullptr) times_ms->push_back(reader.position_ms());
    }
  }
  *frame_count = reader.frames_read();
  return bright;
}

TEST(FramesCovering, IsTheCeilingUpToRoundingNoise) {
  EXPECT_EQ(FramesCovering(2.0, 25), 50);
  EXPECT_EQ(FramesCovering(2.01, 25), 51);
  EXPECT_EQ(FramesCovering(0.1, 30), 3);  // 0.1 * 30 = 3.0000000000000004
  EXPECT_EQ(FramesCovering(1.0, 30000.0 / 1001), 30);
  EXPECT_EQ(FramesCovering(0.0, 25), 0);
}

TEST(MovieOptions, CheckNamesTheFieldAndTheRule) {
  EXPECT_EQ(OptionsProblem(MovieOptions()), "");
  MovieOptions o;
  o.fps = 0;
  EXPECT_EQ(OptionsProblem(o), "MovieOptions.fps = 0: must be in (0, 240]");
  o.fps = 241;
  EXPECT_EQ(OptionsProblem(o), "MovieOptions.fps = 241: must be in (0, 240]");
  o.fps = std::nan("");
  EXPECT_NE(OptionsProblem(o), "");
  o = MovieOptions();
  o.crf = 52;
  EXPECT_EQ(OptionsProblem(o), "MovieOptions.crf = 52: must be in 0..51");
  o = MovieOptions();
  o.preset = "fastest";
  EXPECT_NE(OptionsProblem(o).find("MovieOptions.preset = fastest: must be an x264 preset"), std::string::npos);
  o = MovieOptions();
  o.threads = -1;
  EXPECT_NE(OptionsProblem(o), "");
  o = MovieOptions();
  o.audio_bitrate_kbps = 8;
  EXPECT_NE(OptionsProblem(o), "");
  o = MovieOptions();
  o.ffmpeg.clear();
  EXPECT_NE(OptionsProblem(o), "");
}

struct SyncCase {
  double fps;
  int audio_rate_hz;
};

class MovieSync : public ::testing::TestWithParam<SyncCase> {};

TEST_P(MovieSync, FlashFrameAndClickComeBackAtOneSecond) {
  const auto [fps, rate_hz] = GetParam();
  TempDir dir;
  const std::string wav = MakeClickWav(dir.File("click.wav"), 2.0, 1.0, rate_hz);
  const int frames = FramesCovering(2.0, fps);  // 50 at 25 fps, 60 at 30 fps
  const int flash = FramesCovering(1.0, fps);   // shown from 1.000 s
  MovieOptions options;
  options.fps = fps;
  const std::string out = dir.File("sync.mp4");
  {
    MovieWriter writer(out, 160, 120, options);
    for (int i = 0; i < frames; ++i) writer.AddFrame(Grey(160, 120, i == flash ? 255 : 0));
    writer.Finish(wav);
    EXPECT_TRUE(writer.finished());
    EXPECT_EQ(writer.frames_encoded(), frames);  // the audio lasts exactly the frames: none held
  }
  EXPECT_EQ(dir.Names(), (std::vector<std::string>{"click.wav", "sync.mp4"}));  // no temporary file left

  const double frame_s = 1.0 / fps;
  const MediaInfo info = ProbeMedia(out);
  EXPECT_EQ(info.video_codec, "h264");
  EXPECT_EQ(info.pixel_format, "yuv420p");
  EXPECT_EQ(info.audio_codec, "aac");
  EXPECT_EQ(info.audio_sample_rate_hz, rate_hz);
  EXPECT_EQ(info.width, 160);
  EXPECT_EQ(info.height, 120);
  EXPECT_NEAR(info.fps, fps, 1e-6);
  EXPECT_EQ(info.video_frames, frames);
  EXPECT_NEAR(info.video_duration_s, 2.0, 1e-3);
  EXPECT_NEAR(info.audio_duration_s, info.video_duration_s, frame_s);
  // Both streams start at 0: the video's B-frame delay and the audio's encoder delay are both hidden by
  // edit lists.
  EXPECT_NEAR(info.video_start_s, 0, 1e-3);
  EXPECT_NEAR(info.audio_start_s, 0, 1e-3);

  int decoded = 0;
  std::vector<double> flash_ms;
  EXPECT_EQ(BrightFrames(out, &decoded, &flash_ms), std::vector<int>{flash});
  EXPECT_EQ(decoded, frames);
  ASSERT_EQ(flash_ms.size(), 1U);
  EXPECT_NEAR(flash_ms[0], 1000.0, 1e-3 * 1000);  // its presentation time as OpenCV reports it

  // The click, decoded the same way from the WAV and from the MP4: its onset, and the delay of the whole
  // track against the WAV by cross-correlation.
  const std::vector<std::int16_t> wav_audio = DecodeAudio(wav, kDecodeRateHz);
  const std::vector<std::int16_t> movie_audio = DecodeAudio(out, kDecodeRateHz);
  const double wav_onset_s = OnsetSeconds(wav_audio, kDecodeRateHz, kOnsetFraction);
  const double movie_onset_s = OnsetSeconds(movie_audio, kDecodeRateHz, kOnsetFraction);
  const double delay_s = testing::DelaySeconds(wav_audio, movie_audio, kDecodeRateHz, 0.1);
  std::printf(
      "[ measured ] %.0f fps, %d Hz: click onset %.4f s in the WAV, %.4f s in the MP4 (%+.2f ms), "
      "cross-correlation delay %+.2f ms; flash frame %d shown at %.1f ms; audio decodes to %.4f s, "
      "ffprobe: video %.4f s, audio %.4f s\n",
      fps, rate_hz, wav_onset_s, movie_onset_s, (movie_onset_s - 1.0) * 1000, delay_s * 1000, flash, flash_ms[0],
      static_cast<double>(movie_audio.size()) / kDecodeRateHz, info.video_duration_s, info.audio_duration_s);
  EXPECT_NEAR(wav_onset_s, 1.0, 1e-3);  // the measurement itself
  EXPECT_NEAR(movie_onset_s, 1.0, frame_s);
  EXPECT_NEAR(delay_s, 0.0, frame_s);
}

INSTANTIATE_TEST_SUITE_P(Rates, MovieSync,
                         ::testing::Values(SyncCase{25, 22050}, SyncCase{30, 48000}, SyncCase{30, 16000}),
                         [](const ::testing::TestParamInfo<SyncCase>& p) {
                           return std::to_string(static_cast<int>(p.param.fps)) + "fps_" +
                                  std::to_string(p.param.audio_rate_hz) + "Hz";
                         });

TEST(MovieWriter, AudioLongerThanTheFramesHoldsTheLastFrame) {
  TempDir dir;
  // 2.01 s of audio covers ceil(50.25) = 51 frames at 25 fps; the caller renders 40.
  const std::string wav = MakeClickWav(dir.File("long.wav"), 2.01, 1.0, 22050);
  const std::string out = dir.File("long.mp4");
  MovieWriter writer(out, 96, 64);
  for (int i = 0; i < 40; ++i) writer.AddFrame(Grey(96, 64, 5 * i));  // the last is 195
  writer.Finish(wav);
  EXPECT_EQ(writer.frames_added(), 40);
  EXPECT_EQ(writer.frames_encoded(), 51);

  const MediaInfo info = ProbeMedia(out);
  EXPECT_EQ(info.video_frames, 51);
  EXPECT_NEAR(info.video_duration_s, 51 / 25.0, 1e-3);
  EXPECT_NEAR(info.audio_duration_s, info.video_duration_s, 1 / 25.0);
  EXPECT_GE(info.audio_duration_s, 2.01 - 1e-3);  // no speech cut
  VideoReader reader(out);
  cv::Mat frame;
  while (reader.Read(&frame)) {
    const int i = reader.frames_read() - 1;
    EXPECT_NEAR(cv::mean(frame)[0], 5 * std::min(i, 39), 3) << "frame " << i;
  }
  EXPECT_EQ(reader.frames_read(), 51);
  EXPECT_NEAR(OnsetSeconds(DecodeAudio(out, kDecodeRateHz), kDecodeRateHz, kOnsetFraction), 1.0, 1 / 25.0);
}

TEST(MovieWriter, AudioShorterThanTheFramesEndsInSilence) {
  TempDir dir;
  const std::string wav = MakeClickWav(dir.File("short.wav"), 1.5, 1.0, 22050);
  const std::string out = dir.File("short.mp4");
  MovieWriter writer(out, 96, 64);
  for (int i = 0; i < 50; ++i) writer.AddFrame(Grey(96, 64, 100));
  writer.Finish(wav);
  EXPECT_EQ(writer.frames_encoded(), 50);

  const MediaInfo info = ProbeMedia(out);
  EXPECT_EQ(info.video_frames, 50);
  EXPECT_NEAR(info.video_duration_s, 2.0, 1e-3);
  EXPECT_NEAR(info.audio_duration_s, info.video_duration_s, 1 / 25.0);  // padded, not 1.5 s
  const std::vector<std::int16_t> audio = DecodeAudio(out, kDecodeRateHz);
  EXPECT_NEAR(OnsetSeconds(audio, kDecodeRateHz, kOnsetFraction), 1.0, 1 / 25.0);
  EXPECT_LT(testing::PeakBetween(audio, kDecodeRateHz, 1.2, 2.0), testing::Peak(audio) / 100);
}

TEST(MovieWriter, SilentMovieHasOnlyVideo) {
  TempDir dir;
  const std::string out = dir.File("silent.mp4");
  MovieWriter writer(out, 64, 48);
  for (int i = 0; i < 10; ++i) writer.AddFrame(Grey(64, 48, 20 * i));
  writer.Finish("");
  const MediaInfo info = ProbeMedia(out);
  EXPECT_TRUE(info.has_video());
  EXPECT_FALSE(info.has_audio());
  EXPECT_EQ(info.video_frames, 10);
  EXPECT_NEAR(info.video_duration_s, 10 / 25.0, 1e-3);
  EXPECT_EQ(dir.Names(), std::vector<std::string>{"silent.mp4"});
}

// 29.97 fps (30000/1001, NTSC) is passed to ffmpeg as a decimal it turns back into the exact ratio.
TEST(MovieWriter, NtscRateIsKeptExactly) {
  TempDir dir;
  const std::string out = dir.File("ntsc.mp4");
  MovieOptions options;
  options.fps = 30000.0 / 1001;
  MovieWriter writer(out, 64, 48, options);
  for (int i = 0; i < 30; ++i) writer.AddFrame(Grey(64, 48, 8 * i));
  writer.Finish("");
  const MediaInfo info = ProbeMedia(out);
  EXPECT_NEAR(info.fps, 30000.0 / 1001, 1e-9);
  EXPECT_EQ(info.video_frames, 30);
  EXPECT_NEAR(info.video_duration_s, 30 * 1001 / 30000.0, 1e-3);
}

// yuv420p needs even sizes: 63 x 47 is encoded as 64 x 48 whose last column and row repeat the ones
// before (black padding would differ by up to 250 levels there).
TEST(MovieWriter, OddSizeIsPaddedByRepeatingTheLastColumnAndRow) {
  TempDir dir;
  const std::string out = dir.File("odd.mp4");
  cv::Mat frame(47, 63, CV_8UC3);
  for (int y = 0; y < frame.rows; ++y) {
    for (int x = 0; x < frame.cols; ++x) frame.at<cv::Vec3b>(y, x) = cv::Vec3b(4 * x, 5 * y, 128);
  }
  MovieWriter writer(out, 63, 47);
  EXPECT_EQ(writer.encoded_width_px(), 64);
  EXPECT_EQ(writer.encoded_height_px(), 48);
  for (int i = 0; i < 5; ++i) writer.AddFrame(frame);
  writer.Finish("");
  const MediaInfo info = ProbeMedia(out);
  EXPECT_EQ(info.width, 64);
  EXPECT_EQ(info.height, 48);
  VideoReader reader(out);
  cv::Mat decoded;
  ASSERT_TRUE(reader.Read(&decoded));
  ASSERT_EQ(decoded.size(), cv::Size(64, 48));
  cv::Mat diff;
  cv::absdiff(decoded(cv::Rect(0, 0, 63, 47)), frame, diff);
  EXPECT_LT(cv::mean(diff)[0] + cv::mean(diff)[1] + cv::mean(diff)[2], 3 * 3.0);  // the frame itself
  cv::absdiff(decoded.col(63), decoded.col(62), diff);
  EXPECT_LT(cv::mean(diff)[0], 3.0);  // B = 4x: black padding would be 248 off
  cv::absdiff(decoded.row(47), decoded.row(46), diff);
  EXPECT_LT(cv::mean(diff)[1], 3.0);  // G = 5y: 230 off
}

// Colours come back through OpenCV's reader: the encoder's RGB -> YUV matrix (BT.601) is the one the
// stream is tagged with and the one decoders use. With BT.709 on one side, the saturated patches would be
// off by 8 to 34 levels (green: G 234 for 200); swscale's default fast path alone is 2 to 5 levels off
// on grey, hence accurate_rnd.
TEST(MovieWriter, ColoursRoundTripThroughTheReader) {
  TempDir dir;
  const std::string out = dir.File("colours.mp4");
  const std::vector<cv::Vec3b> colours = {{120, 150, 200}, {0, 0, 220}, {0, 200, 0}, {210, 30, 30}, {128, 128, 128}};
  cv::Mat frame(64, 64 * static_cast<int>(colours.size()), CV_8UC3);
  for (std::size_t i = 0; i < colours.size(); ++i) {
    frame(cv::Rect(64 * static_cast<int>(i), 0, 64, 64)).setTo(cv::Scalar(colours[i][0], colours[i][1], colours[i][2]));
  }
  MovieWriter writer(out, frame.cols, frame.rows);
  for (int i = 0; i < 3; ++i) writer.AddFrame(frame);
  writer.Finish("");
  VideoReader reader(out);
  cv::Mat decoded;
  ASSERT_TRUE(reader.Read(&decoded));
  double worst = 0;
  for (std::size_t i = 0; i < colours.size(); ++i) {
    const cv::Scalar mean = cv::mean(decoded(cv::Rect(64 * static_cast<int>(i) + 16, 16, 32, 32)));
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(mean[c], colours[i][c], 4.0) << "colour " << i << " channel " << c;
      worst = std::max(worst, std::abs(mean[c] - colours[i][c]));
    }
  }
  std::printf("[ measured ] worst patch error %.2f levels\n", worst);
}

TEST(MovieWriter, ReplacesAnExistingFileOnlyOnSuccess) {
  TempDir dir;
  const std::string out = dir.File("movie.mp4");
  testing::WriteText(out, "old");
  {
    MovieWriter abandoned(out, 64, 48);
    abandoned.AddFrame(Grey(64, 48, 0));
  }
  EXPECT_EQ(ReadFileBytes(out), "old");
  MovieWriter writer(out, 64, 48);
  writer.AddFrame(Grey(64, 48, 0));
  writer.Finish("");
  EXPECT_TRUE(ProbeMedia(out).has_video());
  EXPECT_EQ(dir.Names(), std::vector<std::string>{"movie.mp4"});
}

// ffmpeg reads a relative "x:y" as protocol x unless told it is a file.
TEST(MovieWriter, PathsWithColonsAreFiles) {
  TempDir dir;
  const std::filesystem::path cwd = std::filesystem::current_path();
  std::filesystem::current_path(dir.path());
  MediaInfo info;
  try {
    const std::string wav = MakeClickWav("take:2.wav", 0.4, 0.2, 22050);
    MovieWriter writer("take:2.mp4", 64, 48);
    for (int i = 0; i < 10; ++i) writer.AddFrame(Grey(64, 48, 0));
    writer.Finish(wav);
    info = ProbeMedia("take:2.mp4");
  } catch (const std::exception& e) {
    ADD_FAILURE() << e.what();
  }
  std::filesystem::current_path(cwd);
  EXPECT_EQ(info.video_frames, 10);
  EXPECT_TRUE(info.has_audio());
}

TEST(MovieWriterErrors, WrongFrameIsOneLineAndTheWriterStaysUsable) {
  TempDir dir;
  MovieWriter writer(dir.File("m.mp4"), 64, 48);
  try {
    writer.AddFrame(Grey(64, 50, 0));
    FAIL() << "no error";
  } catch (const OptionsError& e) {
    EXPECT_NE(std::string(e.what()).find("frame 0 of " + dir.File("m.mp4") +
                                         " is 64 x 50 CV_8UC3: must be 64 x 48 "
                                         "CV_8UC3"),
              std::string::npos)
        << e.what();
    EXPECT_TRUE(OneLine(e.what()));
  }
  EXPECT_THROW(writer.AddFrame(cv::Mat(48, 64, CV_8UC1, cv::Scalar(0))), OptionsError);
  EXPECT_THROW(writer.AddFrame(cv::Mat(48, 64, CV_32FC3, cv::Scalar::all(0))), OptionsError);
  EXPECT_THROW(writer.AddFrame(cv::Mat()), OptionsError);
  writer.AddFrame(Grey(64, 48, 0));
  writer.Finish("");
  EXPECT_EQ(ProbeMedia(dir.File("m.mp4")).video_frames, 1);
  EXPECT_THROW(writer.AddFrame(Grey(64, 48, 0)), std::logic_error);
  EXPECT_THROW(writer.Finish(""), std::logic_error);
}

TEST(MovieWriterErrors, FinishWithoutFramesIsAnError) {
  TempDir dir;
  MovieWriter writer(dir.File("m.mp4"), 64, 48);
  EXPECT_THROW(writer.Finish(""), OptionsError);
}

TEST(MovieWriterErrors, BadSizesAndOptionsAreRejectedBeforeAnyFile) {
  TempDir dir;
  EXPECT_THROW(MovieWriter(dir.File("m.mp4"), 0, 48), OptionsError);
  EXPECT_THROW(MovieWriter(dir.File("m.mp4"), 64, 20000), OptionsError);
  MovieOptions options;
  options.fps = -1;
  EXPECT_THROW(MovieWriter(dir.File("m.mp4"), 64, 48, options), OptionsError);
  EXPECT_TRUE(dir.Names().empty()) << testing::Join(dir.Names());
}

TEST(MovieWriterErrors, OutputFolderMissingOrNotAFolderFailsInTheConstructor) {
  TempDir dir;
  testing::WriteText(dir.File("file"), "x");
  for (const std::string& path : {dir.File("missing/m.mp4"), dir.File("file/m.mp4")}) {
    try {
      MovieWriter writer(path, 64, 48);
      FAIL() << path << ": no error";
    } catch (const FormatError& e) {
      EXPECT_NE(std::string(e.what()).find("expected a writable directory"), std::string::npos) << e.what();
      EXPECT_TRUE(OneLine(e.what()));
    }
  }
  // A folder without write permission (not testable as root, who may write anywhere).
  if (::geteuid() != 0) {
    const std::string locked = dir.File("locked");
    ASSERT_EQ(::mkdir(locked.c_str(), 0555), 0);
    EXPECT_THROW(MovieWriter(locked + "/m.mp4", 64, 48), FormatError);
  }
  EXPECT_EQ(testing::Join(dir.Names()), "file");
}

TEST(MovieWriterErrors, FfmpegNotFoundNamesTheOption) {
  TempDir dir;
  MovieOptions options;
  options.ffmpeg = "mm-no-such-ffmpeg";
  try {
    MovieWriter writer(dir.File("m.mp4"), 64, 48, options);
    FAIL() << "no error";
  } catch (const OptionsError& e) {
    EXPECT_NE(std::string(e.what()).find("MovieOptions.ffmpeg = mm-no-such-ffmpeg: not found on PATH"),
              std::string::npos)
        << e.what();
  }
  options.ffmpeg = dir.File("not-there/ffmpeg");
  EXPECT_THROW(MovieWriter(dir.File("m.mp4"), 64, 48, options), OptionsError);
  EXPECT_TRUE(dir.Names().empty()) << testing::Join(dir.Names());
}

TEST(MovieWriterErrors, MissingOrNonWavAudioLeavesTheWriterUsable) {
  TempDir dir;
  const std::string out = dir.File("m.mp4");
  testing::WriteText(dir.File("text.wav"), "this is not a WAV file\n");
  MovieWriter writer(out, 64, 48);
  for (int i = 0; i < 25; ++i) writer.AddFrame(Grey(64, 48, 0));
  try {
    writer.Finish(dir.File("none.wav"));
    FAIL() << "no error";
  } catch (const FormatError& e) {
    EXPECT_EQ(e.file(), dir.File("none.wav"));
    EXPECT_TRUE(OneLine(e.what()));
  }
  try {
    writer.Finish(dir.File("text.wav"));
    FAIL() << "no error";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("expected a RIFF WAVE file"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(out));
  writer.Finish(MakeClickWav(dir.File("click.wav"), 1.0, 0.5, 22050));
  EXPECT_TRUE(ProbeMedia(out).has_audio());
}

TEST(MovieWriterErrors, AbandonedWriterLeavesNoFile) {
  TempDir dir;
  {
    MovieWriter writer(dir.File("m.mp4"), 64, 48);
    for (int i = 0; i < 30; ++i) writer.AddFrame(Grey(64, 48, i));
    EXPECT_EQ(dir.Names().size(), 1U);  // the encoder's temporary file, next to the output
  }
  EXPECT_TRUE(dir.Names().empty()) << testing::Join(dir.Names());
}

// An encoder that exits at once: the write into its closed pipe must be an error, not our SIGPIPE death.
TEST(MovieWriterErrors, EncoderThatExitsEarlyIsAnErrorNotASignal) {
  TempDir dir;
  MovieOptions options;
  options.ffmpeg = "false";
  bool failed = false;
  try {
    MovieWriter writer(dir.File("m.mp4"), 640, 480, options);
    for (int i = 0; i < 50; ++i) writer.AddFrame(Grey(640, 480, 0));  // more than the pipe holds
    writer.Finish("");
  } catch (const FormatError& e) {
    failed = true;
    EXPECT_NE(std::string(e.what()).find("exit status 1"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(failed);
  EXPECT_TRUE(dir.Names().empty()) << testing::Join(dir.Names());
}

// ffmpeg failing: one line quoting its last meaningful stderr line; nothing on our stderr; no file left.
TEST(MovieWriterErrors, FfmpegFailureQuotesItsLastLineOnOneLine) {
  TempDir tools;
  const std::string fake = tools.File("fake-ffmpeg");
  testing::WriteText(fake,
                     "#!/bin/sh\ncat >/dev/null\necho '[libx264 @ 0x55d0c0ffee00] detail' >&2\n"
                     "echo '[libx264 @ 0x55d0c0ffee00] the real reason' >&2\necho >&2\necho 'Conversion failed!' >&2\n"
                     "exit 1\n");
  ASSERT_EQ(::chmod(fake.c_str(), 0755), 0);
  TempDir dir;
  MovieOptions options;
  options.ffmpeg = fake;
  ::testing::internal::CaptureStderr();
  std::string message;
  {
    MovieWriter writer(dir.File("m.mp4"), 64, 48, options);
    for (int i = 0; i < 3; ++i) writer.AddFrame(Grey(64, 48, 0));
    try {
      writer.Finish("");
    } catch (const FormatError& e) {
      message = e.what();
    }
  }
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  EXPECT_NE(message.find("exit status 1: \"[libx264] the real reason\""), std::string::npos) << message;
  EXPECT_TRUE(OneLine(message));
  EXPECT_TRUE(dir.Names().empty()) << testing::Join(dir.Names());
}

// The real ffmpeg failing in the mux: a WAV whose codec it does not know.
TEST(MovieWriterErrors, AudioFfmpegCannotDecodeIsOneLine) {
  TempDir dir;
  // A RIFF WAVE header with format tag 0x1234 and a second of data.
  std::string wav = "RIFF____WAVEfmt ";
  const auto put32 = [&](std::uint32_t v) {
    for (int i = 0; i < 4; ++i) wav += static_cast<char>((v >> (8 * i)) & 0xFF);
  };
  const auto put16 = [&](std::uint16_t v) {
    wav += static_cast<char>(v & 0xFF);
    wav += static_cast<char>(v >> 8);
  };
  put32(16);
  put16(0x1234);
  put16(1);
  put32(8000);
  put32(16000);
  put16(2);
  put16(16);
  wav += "data";
  put32(16000);
  wav += std::string(16000, '\x01');
  testing::WriteText(dir.File("odd.wav"), wav);
  ASSERT_NEAR(ReadWavInfo(dir.File("odd.wav")).duration_s(), 1.0, 1e-9);
  MovieWriter writer(dir.File("m.mp4"), 64, 48);
  writer.AddFrame(Grey(64, 48, 0));
  ::testing::internal::CaptureStderr();
  try {
    writer.Finish(dir.File("odd.wav"));
    FAIL() << "no error";
  } catch (const FormatError& e) {
    std::printf("[ message  ] %s\n", e.what());
    EXPECT_NE(std::string(e.what()).find("ffmpeg (muxing the audio"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("exit status"), std::string::npos) << e.what();
    EXPECT_TRUE(OneLine(e.what()));
  }
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  EXPECT_FALSE(std::filesystem::exists(dir.File("m.mp4")));
}

}  // namespace
}  // namespace mm
