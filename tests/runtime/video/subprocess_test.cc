// The child-process helpers and the WAV header reader the movie writer relies on.
#include "runtime/video/subprocess.h"

#include <gtest/gtest.h>

#include <fstream>

#include "formats/error.h"
#include "runtime/video/wav_info.h"
#include "tests/runtime/video/video_test_util.h"

namespace mm {
namespace {

using testing::TempDir;

TEST(Subprocess, RunProcessCapturesOutputErrorsAndStatus) {
  const ProcessResult r = RunProcess({"sh", "-c", "echo out; echo err >&2; exit 3"}, "test");
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_EQ(r.output, "out\n");
  EXPECT_EQ(r.errors, "err\n");
  EXPECT_EQ(r.Describe(), "exit status 3: \"err\"");
  const ProcessResult killed = RunProcess({"sh", "-c", "kill -9 $$"}, "test");
  EXPECT_EQ(killed.exit_code, -1);
  EXPECT_EQ(killed.signal, 9);
  EXPECT_EQ(killed.Describe(), "killed by signal 9");
}

TEST(Subprocess, ProgramNotFoundIsOneLineOptionsError) {
  try {
    RunProcess({"mm-no-such-program"}, "Opts.tool");
    FAIL() << "no error";
  } catch (const OptionsError& e) {
    EXPECT_EQ(std::string(e.what()),
              "Opts.tool = mm-no-such-program: not found on PATH (install the Debian package ffmpeg, or set "
              "Opts.tool to the program's path)");
  }
  EXPECT_THROW(RunProcess({"/etc/passwd"}, "Opts.tool"), OptionsError);  // not executable
  EXPECT_THROW(RunProcess({""}, "Opts.tool"), OptionsError);
}

TEST(Subprocess, LastMeaningfulLineSkipsBlanksAndGenericEndings) {
  EXPECT_EQ(LastMeaningfulLine(""), "");
  EXPECT_EQ(LastMeaningfulLine("\n \n"), "");
  EXPECT_EQ(LastMeaningfulLine("first\n  second  \n\nConversion failed!\n"), "second");
  EXPECT_EQ(LastMeaningfulLine("[libx264 @ 0x55d0c0ffee00] broken\r\n"), "[libx264] broken");
}

TEST(Subprocess, PipedProcessDeliversEverythingAndSurvivesAnEarlyExit) {
  TempDir dir;
  const std::string sink = dir.File("sink");
  PipedProcess cat({"sh", "-c", "cat > '" + sink + "'"}, "test");
  const std::string block(1 << 20, 'x');
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(cat.Write(block.data(), block.size()));
  EXPECT_TRUE(cat.Wait().ok());
  std::ifstream in(sink, std::ios::binary | std::ios::ate);
  EXPECT_EQ(static_cast<std::size_t>(in.tellg()), 5 * block.size());

  PipedProcess quitter({"sh", "-c", "echo bye >&2; exit 4"}, "test");
  bool refused = false;
  for (int i = 0; i < 8 && !refused; ++i) refused = !quitter.Write(block.data(), block.size());
  EXPECT_TRUE(refused);  // and no SIGPIPE killed the test
  const ProcessResult r = quitter.Wait();
  EXPECT_EQ(r.exit_code, 4);
  EXPECT_EQ(r.errors, "bye\n");

  {
    PipedProcess abandoned({"sleep", "30"}, "test");  // the destructor kills it at once
  }
}

TEST(WavInfo, ReadsWhatFfmpegWrote) {
  TempDir dir;
  const std::string wav = testing::MakeClickWav(dir.File("a.wav"), 2.0, 1.0, 22050);
  const WavInfo info = ReadWavInfo(wav);
  EXPECT_EQ(info.format_tag, 1);
  EXPECT_EQ(info.channels, 1);
  EXPECT_EQ(info.sample_rate_hz, 22050);
  EXPECT_EQ(info.bits_per_sample, 16);
  EXPECT_EQ(info.sample_frames, 44100);
  EXPECT_DOUBLE_EQ(info.duration_s(), 2.0);
  // Stereo float at 48 kHz, 0.5 s.
  testing::Ffmpeg(
      {"-f", "lavfi", "-i", "sine=f=440:r=48000:d=0.5", "-ac", "2", "-c:a", "pcm_f32le", dir.File("f.wav")});
  const WavInfo f = ReadWavInfo(dir.File("f.wav"));
  EXPECT_EQ(f.format_tag, 3);
  EXPECT_EQ(f.channels, 2);
  EXPECT_EQ(f.sample_frames, 24000);
}

// A 16-bit mono 8 kHz WAV header whose "data" chunk declares `declared` bytes, followed by data_bytes.
std::string Header(std::uint32_t data_bytes, std::uint32_t declared) {
  std::string h;
  const auto put = [&](std::uint32_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) h += static_cast<char>((v >> (8 * i)) & 0xFF);
  };
  h += "RIFF";
  put(36 + data_bytes, 4);
  h += "WAVEfmt ";
  put(16, 4);
  put(1, 2);      // PCM
  put(1, 2);      // mono
  put(8000, 4);   // Hz
  put(16000, 4);  // bytes per second
  put(2, 2);      // block
  put(16, 2);     // bits
  h += "data";
  put(declared, 4);
  return h + std::string(data_bytes, '\0');
}

TEST(WavInfo, StreamedSizesCountToTheEndOfTheFile) {
  TempDir dir;
  testing::WriteText(dir.File("streamed.wav"), Header(8000, 0xFFFFFFFFU));
  EXPECT_EQ(ReadWavInfo(dir.File("streamed.wav")).sample_frames, 4000);
  testing::WriteText(dir.File("zero.wav"), Header(8000, 0));
  EXPECT_EQ(ReadWavInfo(dir.File("zero.wav")).sample_frames, 4000);
  testing::WriteText(dir.File("short.wav"), Header(8000, 1000));  // a shorter data chunk is believed
  EXPECT_EQ(ReadWavInfo(dir.File("short.wav")).sample_frames, 500);
}

TEST(WavInfo, NotAWavIsOneLineFormatError) {
  TempDir dir;
  testing::WriteText(dir.File("text.wav"), "hello, this is text and not RIFF");
  testing::WriteText(dir.File("tiny.wav"), "RIFF");
  testing::WriteText(dir.File("nodata.wav"), Header(0, 0).substr(0, 36));
  for (const char* name : {"text.wav", "tiny.wav", "nodata.wav", "missing.wav"}) {
    try {
      ReadWavInfo(dir.File(name));
      ADD_FAILURE() << name << ": no error";
    } catch (const FormatError& e) {
      EXPECT_EQ(e.file(), dir.File(name));
      std::printf("[ message  ] %s\n", e.what());
    }
  }
}

}  // namespace
}  // namespace mm
