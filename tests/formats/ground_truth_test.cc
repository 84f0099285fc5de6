// The synthetic scanner's ground-truth file (schemas/ground-truth.md): round trip and every bad input.
#include "formats/ground_truth.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "tests/formats/test_util.h"

namespace mm {
namespace {

ScanGroundTruth Make(int h, int w) {
  ScanGroundTruth t;
  t.height = h;
  t.width = w;
  const size_t n = static_cast<size_t>(h) * w;
  for (size_t k = 0; k < n; ++k) {
    t.part.push_back(static_cast<std::uint8_t>(k % 7));
    t.u.push_back(0.01f * static_cast<float>(k) - 1.f);
    t.v.push_back(-35.f + static_cast<float>(k));
    t.radius_mm.push_back(80.f + 0.5f * static_cast<float>(k));
  }
  return t;
}

TEST(GroundTruth, RoundTripsEveryValueAndHasTheDocumentedLayout) {
  const std::string path = testing::TempPath("truth.mmgt");
  const ScanGroundTruth t = Make(3, 5);
  WriteGroundTruth(t, path);
  const ScanGroundTruth back = ReadGroundTruth(path);
  EXPECT_EQ(back.height, 3);
  EXPECT_EQ(back.width, 5);
  EXPECT_EQ(back.part, t.part);
  EXPECT_EQ(back.u, t.u);
  EXPECT_EQ(back.v, t.v);
  EXPECT_EQ(back.radius_mm, t.radius_mm);
  // The layout of schemas/ground-truth.md: 16-byte header, then part, u, v, radius (n = 15).
  const std::string bytes = ReadFileBytes(path);
  ASSERT_EQ(bytes.size(), 16u + 13u * 15u);
  EXPECT_EQ(bytes.substr(0, 4), "MMGT");
  float v0 = 0, r14 = 0;
  std::memcpy(&v0, bytes.data() + 16 + 15 * 5, 4);
  std::memcpy(&r14, bytes.data() + 16 + 15 * 9 + 4 * 14, 4);
  EXPECT_EQ(v0, -35.f);
  EXPECT_EQ(r14, 87.f);
  EXPECT_EQ(SummarizeGroundTruth(back).at("pixels_per_part").at("skin").get<int>(), 2);  // k = 1, 8
}

TEST(GroundTruth, RejectsEveryKindOfBadFile) {
  const std::string dir = testing::TempDir("truth-bad");
  const std::string good = dir + "/good.mmgt";
  WriteGroundTruth(Make(4, 4), good);
  const std::string bytes = ReadFileBytes(good);
  auto write = [&](const std::string& name, const std::string& content) {
    const std::string p = dir + "/" + name;
    WriteFileAtomically(p, content);
    return p;
  };
  std::string p = write("truncated.mmgt", bytes.substr(0, bytes.size() - 3));
  testing::ExpectFormatError([&] { ReadGroundTruth(p); }, p, "file size");
  p = write("short.mmgt", bytes.substr(0, 10));
  testing::ExpectFormatError([&] { ReadGroundTruth(p); }, p, "header");
  p = write("random.mmgt", std::string(300, '\x3c'));
  testing::ExpectFormatError([&] { ReadGroundTruth(p); }, p, "magic");
  std::string newer = bytes;
  newer[4] = 2;
  p = write("newer.mmgt", newer);
  testing::ExpectFormatError([&] { ReadGroundTruth(p); }, p, "version", "2");
  std::string huge = bytes;
  const std::int32_t big = 100000;
  std::memcpy(huge.data() + 8, &big, 4);
  p = write("huge.mmgt", huge);
  testing::ExpectFormatError([&] { ReadGroundTruth(p); }, p, "height", "100000");
  std::string nan = bytes;
  const float bad = std::nanf("");
  std::memcpy(nan.data() + 16 + 16 + 4 * 3, &bad, 4);  // u[3]
  p = write("nan.mmgt", nan);
  testing::ExpectFormatError([&] { ReadGroundTruth(p); }, p, "u[3]");
  std::string part = bytes;
  part[16 + 2] = 9;
  p = write("part.mmgt", part);
  testing::ExpectFormatError([&] { ReadGroundTruth(p); }, p, "part[2]", "9");
  p = write("empty.mmgt", "");
  testing::ExpectFormatError([&] { ReadGroundTruth(p); }, p, "file", "empty");
  testing::ExpectFormatError([&] { ReadGroundTruth(dir); }, dir, "file", "directory");
  ScanGroundTruth wrong = Make(2, 2);
  wrong.u.pop_back();
  const std::string out = dir + "/wrong.mmgt";
  testing::ExpectFormatError([&] { WriteGroundTruth(wrong, out); }, out, "channels");
  EXPECT_FALSE(std::filesystem::exists(out));
}

}  // namespace
}  // namespace mm
