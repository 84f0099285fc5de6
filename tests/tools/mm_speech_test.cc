// mm-speech as a user runs it: text to speech writes a WAV with the phonemes and visemes; aligning that WAV
// to its text finds the same phonemes; a TextGrid turns into viseme keys; bad input is one line with the
// exit code of its kind.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "formats/phonemes.h"
#include "formats/wav.h"
#include "tests/tools/tool_run.h"

namespace mm {
namespace {

using testing::Lines;
using testing::Slurp;
using testing::ToolRun;

class MmSpeechTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::string(MM_BINARY_DIR) + "/test-scratch/mm-speech-" + std::to_string(::getpid());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  ToolRun Run(const std::string& args) { return testing::RunTool("mm-speech " + args, dir_ + "/run"); }
  std::string dir_;
};

TEST_F(MmSpeechTest, TextThenAlignmentThenVisemes) {
  const std::string wav = dir_ + "/speech.wav", phonemes = dir_ + "/p.tsv", visemes = dir_ + "/v.tsv";
  ToolRun r = Run("--text 'Hello world, this is a test.' -o " + wav + " --phonemes-out " + phonemes +
                  " --visemes-out " + visemes);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  EXPECT_EQ(Lines(r.out), 1);
  EXPECT_EQ(r.out.rfind("mm-speech: 22 phonemes, 1.6", 0), 0u) << r.out;  // 1.66 s
  const Audio audio = ReadWav(wav);
  EXPECT_EQ(audio.sample_rate_hz, 22050);
  const std::vector<TimedPhoneme> spoken = ReadPhonemes(phonemes);
  EXPECT_EQ(spoken.front().phoneme, "h");
  EXPECT_NEAR(spoken.back().end_ms, audio.duration_ms(), 1e-6);
  EXPECT_EQ(Slurp(visemes).rfind("key_ms\tstart_ms\tend_ms\tviseme\tphoneme\n", 0), 0u);

  std::ofstream(dir_ + "/t.txt") << "Hello world, this is a test.\n";
  const std::string aligned = dir_ + "/a.tsv", words = dir_ + "/w.tsv", json = dir_ + "/v.json";
  r = Run("--audio " + wav + " --transcript " + dir_ + "/t.txt --phonemes-out " + aligned + " --words-out " + words +
          " --visemes-out " + json);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  EXPECT_NE(r.out.find("6 words aligned over 1.6"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(", confidence 0."), std::string::npos) << r.out;
  const std::vector<TimedPhoneme> a = ReadPhonemes(aligned);
  EXPECT_EQ(a.front().phoneme, "HH");
  EXPECT_EQ(ReadPhonemes(words).size(), 6u);
  EXPECT_NE(Slurp(json).find("\"format\": \"mm-visemes\""), std::string::npos);

  r = Run("--phonemes " + std::string(MM_SOURCE_ROOT) + "/data-samples/phonemes/hello.TextGrid --visemes-out " +
          visemes);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("21 phonemes over 1.66 s"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("23 viseme keys"), std::string::npos) << r.out;
}

TEST_F(MmSpeechTest, WrongTranscriptAndBadInputsAreOneLine) {
  const std::string wav = dir_ + "/speech.wav";
  ASSERT_EQ(Run("--text 'Please call Stella and ask her to bring these things.' -o " + wav).exit_code, 0);
  std::ofstream(dir_ + "/wrong.txt") << "I would like a cup of coffee with milk.";
  ToolRun r = Run("--audio " + wav + " --transcript " + dir_ + "/wrong.txt --phonemes-out " + dir_ + "/x.tsv");
  // Rejected, or aligned with a warning.
  if (r.exit_code == 0) {
    EXPECT_NE(r.err.find("mm-speech: warning: low confidence"), std::string::npos) << r.err;
  } else {
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_NE(r.err.find("the transcript does not match the audio"), std::string::npos) << r.err;
  }
  EXPECT_EQ(Lines(r.err), 1) << r.err;

  struct Case {
    std::string args;
    int exit_code;
    std::string message;
  };
  std::ofstream(dir_ + "/text.txt") << "not audio";
  std::ofstream(dir_ + "/bad.tsv") << "start_ms\tend_ms\tphoneme\n0\t100\tQ!\n";
  const Case cases[] = {
      {"", 2, "give --text, --audio or --phonemes"},
      {"--text hi", 2, "--text: no --output given"},
      {"--text hi -o x.wav --phonemes p.tsv", 2, "give only one of"},
      {"--audio " + wav, 2, "--audio: no --transcript given"},
      {"--text hi -o " + dir_ + "/y.wav --voice zz-zz", 2, "TextToSpeechOptions.voice = \"zz-zz\""},
      {"--text hi -o " + dir_ + "/y.wav --phoneme-set sampa", 2, "--phoneme-set: phoneme set \"sampa\""},
      {"--text '...' -o " + dir_ + "/y.wav", 1, "--text: text \"...\": nothing to speak"},
      {"--audio " + dir_ + "/text.txt --transcript " + dir_ + "/text.txt --phonemes-out " + dir_ + "/x.tsv", 1,
       "text.txt: header: expected a RIFF/WAVE audio file"},
      {"--phonemes " + dir_ + "/bad.tsv --visemes-out " + dir_ + "/x.tsv", 1,
       "bad.tsv: phonemes: expected labels of one phoneme set, found phoneme \"Q!\""},
  };
  for (const Case& c : cases) {
    r = Run(c.args);
    EXPECT_EQ(r.exit_code, c.exit_code) << c.args << ": " << r.err;
    EXPECT_EQ(Lines(r.err), 1) << c.args << ": " << r.err;
    EXPECT_EQ(r.err.rfind("mm-speech: ", 0), 0u) << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << c.args << ": " << r.err;
    EXPECT_EQ(r.out, "") << c.args;
  }
}

}  // namespace
}  // namespace mm
