// WAV files: 16-bit round trips, every encoding the reader accepts against samples of known value, and
// bad files (not RIFF, truncated, sizes claiming more than the file holds) as one-line FormatErrors.
#include "formats/wav.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>

#include "formats/error.h"
#include "tests/formats/test_util.h"

namespace mm {
namespace {

void PutU16(std::string* b, std::uint16_t v) {
  b->push_back(static_cast<char>(v & 0xff));
  b->push_back(static_cast<char>(v >> 8));
}
void PutU32(std::string* b, std::uint32_t v) {
  PutU16(b, static_cast<std::uint16_t>(v & 0xffff));
  PutU16(b, static_cast<std::uint16_t>(v >> 16));
}

// A WAV file of `format` (1 PCM, 3 float, 0xFFFE extensible wrapping `sub_format`) with raw `data` bytes.
std::string MakeWav(std::uint16_t format, int channels, int rate, int bits, const std::string& data,
                    std::uint16_t sub_format = 1, const std::string& extra_chunk = "") {
  std::string fmt;
  PutU16(&fmt, format);
  PutU16(&fmt, static_cast<std::uint16_t>(channels));
  PutU32(&fmt, static_cast<std::uint32_t>(rate));
  PutU32(&fmt, static_cast<std::uint32_t>(rate * channels * bits / 8));
  PutU16(&fmt, static_cast<std::uint16_t>(channels * bits / 8));
  PutU16(&fmt, static_cast<std::uint16_t>(bits));
  if (format == 0xFFFE) {
    PutU16(&fmt, 22);
    PutU16(&fmt, static_cast<std::uint16_t>(bits));
    PutU32(&fmt, 0);
    PutU16(&fmt, sub_format);
    fmt += std::string("\x00\x00\x00\x00\x10\x00\x80\x00\x00\xAA\x00\x38\x9B\x71", 14);
  }
  std::string body = "WAVE";
  body += "fmt ";
  PutU32(&body, static_cast<std::uint32_t>(fmt.size()));
  body += fmt;
  body += extra_chunk;
  body += "data";
  PutU32(&body, static_cast<std::uint32_t>(data.size()));
  body += data;
  if (data.size() % 2) body.push_back('\0');
  std::string file = "RIFF";
  PutU32(&file, static_cast<std::uint32_t>(body.size()));
  return file + body;
}

class WavTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = testing::TempDir("wav"); }
  std::string Write(const std::string& name, const std::string& bytes) {
    std::string path = dir_ + "/" + name;
    std::ofstream(path, std::ios::binary) << bytes;
    return path;
  }
  std::string dir_;
};

TEST_F(WavTest, SixteenBitRoundTripIsExact) {
  Audio a;
  a.sample_rate_hz = 22050;
  for (int i = 0; i < 1000; ++i) a.samples.push_back(static_cast<float>((i * 37 % 65536 - 32768) / 32768.0));
  a.samples.push_back(-1.0f);
  const std::string path = dir_ + "/round.wav";
  WriteWav(a, path);
  const Audio b = ReadWav(path);
  EXPECT_EQ(b.sample_rate_hz, 22050);
  ASSERT_EQ(b.samples.size(), a.samples.size());
  for (std::size_t i = 0; i < a.samples.size(); ++i) ASSERT_EQ(b.samples[i], a.samples[i]) << i;
  EXPECT_NEAR(b.duration_ms(), 1001 / 22.05, 1e-9);
}

TEST_F(WavTest, WriteClipsAndRejectsBadAudio) {
  Audio a{16000, {2.0f, -3.0f, 0.5f}};
  const std::string path = dir_ + "/clip.wav";
  WriteWav(a, path);
  const Audio b = ReadWav(path);
  EXPECT_NEAR(b.samples[0], 32767 / 32768.0, 1e-9);
  EXPECT_EQ(b.samples[1], -1.0f);
  EXPECT_EQ(b.samples[2], 0.5f);
  testing::ExpectFormatError([&] { WriteWav(Audio{0, {0.0f}}, path); }, path, "sample rate", "0");
  testing::ExpectFormatError([&] { WriteWav(Audio{8000, {0.0f, std::nanf("")}}, path); }, path, "sample 1");
}

TEST_F(WavTest, EveryEncodingReadsToKnownValues) {
  // The values -0.5 and +0.25 in each encoding.
  std::string u8 = {static_cast<char>(64), static_cast<char>(160)};
  std::string s16, s24, s32, f32, f64;
  PutU16(&s16, static_cast<std::uint16_t>(-16384));
  PutU16(&s16, 8192);
  for (const std::int32_t v : {-4194304, 2097152}) {
    s24.push_back(static_cast<char>(v & 0xff));
    s24.push_back(static_cast<char>((v >> 8) & 0xff));
    s24.push_back(static_cast<char>((v >> 16) & 0xff));
  }
  PutU32(&s32, static_cast<std::uint32_t>(-1073741824));
  PutU32(&s32, 536870912);
  for (const float v : {-0.5f, 0.25f}) {
    std::uint32_t bits = 0;
    std::memcpy(&bits, &v, 4);
    PutU32(&f32, bits);
  }
  for (const double v : {-0.5, 0.25}) {
    std::uint64_t bits = 0;
    std::memcpy(&bits, &v, 8);
    PutU32(&f64, static_cast<std::uint32_t>(bits));
    PutU32(&f64, static_cast<std::uint32_t>(bits >> 32));
  }
  struct Case {
    const char* name;
    std::string bytes;
  };
  const Case cases[] = {
      {"u8", MakeWav(1, 1, 8000, 8, u8)},
      {"s16", MakeWav(1, 1, 8000, 16, s16)},
      {"s24", MakeWav(1, 1, 8000, 24, s24)},
      {"s32", MakeWav(1, 1, 8000, 32, s32)},
      {"f32", MakeWav(3, 1, 8000, 32, f32)},
      {"f64", MakeWav(3, 1, 8000, 64, f64)},
      {"extensible-s16", MakeWav(0xFFFE, 1, 8000, 16, s16, 1)},
      {"extensible-f32", MakeWav(0xFFFE, 1, 8000, 32, f32, 3)},
      {"with-list-chunk", MakeWav(1, 1, 8000, 16, s16, 1,
                                  std::string("LIST\x03\x00\x00\x00"
                                              "abc\x00",
                                              12))},
  };
  for (const Case& c : cases) {
    const Audio a = ReadWav(Write(std::string(c.name) + ".wav", c.bytes));
    EXPECT_EQ(a.sample_rate_hz, 8000) << c.name;
    ASSERT_EQ(a.samples.size(), 2u) << c.name;
    EXPECT_FLOAT_EQ(a.samples[0], -0.5f) << c.name;
    EXPECT_FLOAT_EQ(a.samples[1], 0.25f) << c.name;
  }
}

TEST_F(WavTest, ChannelsAreAveragedToMono) {
  std::string stereo;
  for (const int v : {16384, -16384, 8192, 8192, -32768, 0}) PutU16(&stereo, static_cast<std::uint16_t>(v));
  const Audio a = ReadWav(Write("stereo.wav", MakeWav(1, 2, 44100, 16, stereo)));
  EXPECT_EQ(a.sample_rate_hz, 44100);
  ASSERT_EQ(a.samples.size(), 3u);
  EXPECT_FLOAT_EQ(a.samples[0], 0.0f);
  EXPECT_FLOAT_EQ(a.samples[1], 0.25f);
  EXPECT_FLOAT_EQ(a.samples[2], -0.5f);
}

TEST_F(WavTest, BadFilesAreOneLineFormatErrors) {
  std::string s16;
  for (int i = 0; i < 100; ++i) PutU16(&s16, static_cast<std::uint16_t>(i));
  const std::string good = MakeWav(1, 1, 16000, 16, s16);

  std::string p = Write("text.wav", "this is not audio at all, just some text\n");
  testing::ExpectFormatError([&] { ReadWav(p); }, p, "header", "\"this\"");
  p = Write("tiny.wav", "RIFF");
  testing::ExpectFormatError([&] { ReadWav(p); }, p, "header", "4 bytes");
  p = dir_ + "/missing.wav";
  testing::ExpectFormatError([&] { ReadWav(p); }, p, "file");

  // Truncated: the RIFF size claims the whole file, half of it is there.
  p = Write("truncated.wav", good.substr(0, good.size() / 2));
  testing::ExpectFormatError([&] { ReadWav(p); }, p, "RIFF size", "truncated");

  // A data chunk claiming 4 GB in a consistent RIFF: checked before any allocation.
  std::string huge = good;
  const std::size_t data_at = huge.find("data");
  for (int k = 0; k < 4; ++k) huge[data_at + 4 + k] = '\xff';
  p = Write("huge.wav", huge);
  testing::ExpectFormatError([&] { ReadWav(p); }, p, "chunk \"data\"", "4294967295");

  // A RIFF size of 4 GB.
  std::string huge_riff = good;
  for (int k = 0; k < 4; ++k) huge_riff[4 + k] = '\xff';
  p = Write("huge-riff.wav", huge_riff);
  testing::ExpectFormatError([&] { ReadWav(p); }, p, "RIFF size", "4294967295");

  p = Write("adpcm.wav", MakeWav(2, 1, 8000, 4, "ab"));
  testing::ExpectFormatError([&] { ReadWav(p); }, p, "format", "2");
  p = Write("bits.wav", MakeWav(1, 1, 8000, 12, "ab"));
  testing::ExpectFormatError([&] { ReadWav(p); }, p, "bits per sample", "12");
  p = Write("odd-data.wav", MakeWav(1, 1, 8000, 16, "abc"));
  testing::ExpectFormatError([&] { ReadWav(p); }, p, "data chunk size", "3");
  p = Write("rate.wav", MakeWav(1, 1, 0, 16, "ab"));
  testing::ExpectFormatError([&] { ReadWav(p); }, p, "sample rate", "0");

  std::string no_data = good.substr(0, good.find("data"));  // RIFF, WAVE and the fmt chunk only
  std::string riff_size;
  PutU32(&riff_size, static_cast<std::uint32_t>(no_data.size() - 8));
  no_data.replace(4, 4, riff_size);
  p = Write("no-data.wav", no_data);
  testing::ExpectFormatError([&] { ReadWav(p); }, p, "data chunk", "none");
}

}  // namespace
}  // namespace mm
