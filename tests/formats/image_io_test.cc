// Images read with our limits (formats/image_io.h): the size in a PNG's or JPEG's header is checked before
// decoding, errors are one line naming the file, and neither OpenCV nor libpng prints anything.
#include "formats/image_io.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <opencv2/imgcodecs.hpp>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "tests/formats/test_util.h"

namespace mm {
namespace {

// A PNG signature and an IHDR chunk claiming `width` x `height` (8-bit RGB), then nothing.
std::string PngHeader(std::uint32_t width, std::uint32_t height) {
  std::string b("\x89PNG\r\n\x1a\n", 8);
  auto be32 = [&](std::uint32_t v) {
    for (int k = 3; k >= 0; --k) b.push_back(static_cast<char>((v >> (8 * k)) & 0xff));
  };
  be32(13);
  b += "IHDR";
  be32(width);
  be32(height);
  b += std::string("\x08\x02\x00\x00\x00", 5);
  be32(0);  // CRC (never checked: the size is refused first)
  return b;
}

// One scratch folder per test process (TempDir empties it on every call).
const std::string& Scratch() {
  static const std::string dir = testing::TempDir("image-io");
  return dir;
}

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// Runs `fn` with stderr (fd 2) captured; returns what was printed.
std::string CapturedStderr(const std::function<void()>& fn) {
  const std::string path = Scratch() + "/stderr.txt";
  std::fflush(stderr);
  const int saved = ::dup(2);
  std::FILE* sink = std::fopen(path.c_str(), "wb");
  ::dup2(::fileno(sink), 2);
  try {
    fn();
  } catch (...) {
    std::fflush(stderr);
    ::dup2(saved, 2);
    ::close(saved);
    std::fclose(sink);
    throw;
  }
  std::fflush(stderr);
  ::dup2(saved, 2);
  ::close(saved);
  std::fclose(sink);
  return Slurp(path);
}

TEST(ImageIoTest, HugeHeaderIsRefusedBeforeDecodingWithOneLineAndNothingOnStderr) {
  const std::string path = Scratch() + "/huge.png";
  WriteFileAtomically(path, PngHeader(100000, 100000));
  const std::string printed = CapturedStderr([&] {
    testing::ExpectFormatError([&] { ReadImage(path, cv::IMREAD_COLOR); }, path, "image header",
                               "100000 x 100000 pixels");
  });
  EXPECT_EQ(printed, "");
}

TEST(ImageIoTest, UndecodableDataIsOneLineAndNothingOnStderr) {
  const std::string path = Scratch() + "/broken.png";
  WriteFileAtomically(path, PngHeader(64, 48) + std::string(100, 'x'));
  const std::string printed = CapturedStderr(
      [&] { testing::ExpectFormatError([&] { ReadImage(path, cv::IMREAD_COLOR); }, path, "image", ""); });
  EXPECT_EQ(printed, "");
  testing::ExpectFormatError([&] { ReadImage(path + ".missing", cv::IMREAD_COLOR); }, path + ".missing", "file");
}

TEST(ImageIoTest, HeaderSizesOfPngAndJpegAndARoundTrip) {
  cv::Mat image(48, 64, CV_8UC3, cv::Scalar(10, 120, 230));
  image(cv::Rect(5, 5, 20, 10)).setTo(cv::Scalar(255, 0, 0));
  const std::string png = Scratch() + "/small.png";
  WritePng(png, image);
  std::int64_t w = 0, h = 0;
  ASSERT_TRUE(ImageHeaderSize(ReadFileBytes(png), &w, &h));
  EXPECT_EQ(w, 64);
  EXPECT_EQ(h, 48);
  const cv::Mat back = ReadImage(png, cv::IMREAD_COLOR);
  ASSERT_EQ(back.size(), image.size());
  EXPECT_EQ(cv::norm(back, image, cv::NORM_INF), 0.0);
  std::vector<std::uint8_t> jpeg;
  ASSERT_TRUE(cv::imencode(".jpg", image, jpeg));
  ASSERT_TRUE(ImageHeaderSize(std::string(jpeg.begin(), jpeg.end()), &w, &h));
  EXPECT_EQ(w, 64);
  EXPECT_EQ(h, 48);
  EXPECT_FALSE(ImageHeaderSize("GIF89a", &w, &h));
}

// A real photograph whose PNG carries an sRGB profile libpng warns about ("iCCP: known incorrect sRGB
// profile"): read without a word on stderr.
TEST(ImageIoTest, LibpngWarningsAreNotPrinted) {
  const std::string path = std::string(MM_SOURCE_ROOT) + "/out/real-inputs/astronaut.png";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " absent (tools/fetch-real-inputs.sh)";
  cv::Mat image;
  const std::string printed = CapturedStderr([&] { image = ReadImage(path, cv::IMREAD_COLOR); });
  EXPECT_FALSE(image.empty());
  EXPECT_EQ(printed, "");
}

TEST(ImageIoTest, PngToAnUnwritablePlaceIsOneLine) {
  const cv::Mat image(8, 8, CV_8UC3, cv::Scalar(1, 2, 3));
  const std::string printed = CapturedStderr(
      [&] { testing::ExpectFormatError([&] { WritePng("/sys/mm-test.png", image); }, "/sys/mm-test.png", "output"); });
  EXPECT_EQ(printed, "");
}

}  // namespace
}  // namespace mm
