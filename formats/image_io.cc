#include "formats/image_io.h"

#include <fcntl.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <mutex>
#include <opencv2/core/utils/logger.hpp>
#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "formats/atomic_file.h"
#include "formats/error.h"

namespace mm {

namespace {

std::uint32_t BigEndian32(const std::string& b, std::size_t at) {
  return (static_cast<std::uint32_t>(static_cast<unsigned char>(b[at])) << 24) |
         (static_cast<std::uint32_t>(static_cast<unsigned char>(b[at + 1])) << 16) |
         (static_cast<std::uint32_t>(static_cast<unsigned char>(b[at + 2])) << 8) |
         static_cast<std::uint32_t>(static_cast<unsigned char>(b[at + 3]));
}

std::uint32_t BigEndian16(const std::string& b, std::size_t at) {
  return (static_cast<std::uint32_t>(static_cast<unsigned char>(b[at])) << 8) |
         static_cast<std::uint32_t>(static_cast<unsigned char>(b[at + 1]));
}

// OpenCV's own log lines (e.g. "imread_(...): can't read header") are never what our user should see.
void SilenceOpenCv() {
  static std::once_flag once;
  std::call_once(once, [] { cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT); });
}

// Sends stderr (file descriptor 2) to /dev/null while it lives: libpng prints its warnings there itself.
// Process-wide: another thread's message in this short window is lost.
class QuietStderr {
 public:
  QuietStderr() {
    std::fflush(stderr);
    saved_ = ::dup(STDERR_FILENO);
    const int null = ::open("/dev/null", O_WRONLY);
    if (saved_ >= 0 && null >= 0) ::dup2(null, STDERR_FILENO);
    if (null >= 0) ::close(null);
  }
  ~QuietStderr() {
    if (saved_ < 0) return;
    ::dup2(saved_, STDERR_FILENO);
    ::close(saved_);
  }
  QuietStderr(const QuietStderr&) = delete;
  QuietStderr& operator=(const QuietStderr&) = delete;

 private:
  int saved_ = -1;
};

std::mutex& DecodeMutex() {
  static std::mutex mutex;
  return mutex;
}

}  // namespace

bool ImageHeaderSize(const std::string& b, std::int64_t* width_px, std::int64_t* height_px) {
  static const char kPng[8] = {'\x89', 'P', 'N', 'G', '\r', '\n', '\x1a', '\n'};
  if (b.size() >= 24 && b.compare(0, 8, std::string(kPng, 8)) == 0 && b.compare(12, 4, "IHDR") == 0) {
    *width_px = BigEndian32(b, 16);
    *height_px = BigEndian32(b, 20);
    return true;
  }
  if (b.size() < 4 || static_cast<unsigned char>(b[0]) != 0xFF || static_cast<unsigned char>(b[1]) != 0xD8) {
    return false;
  }
  // JPEG: walk the marker segments to the first start-of-frame (SOF0..SOF15 but DHT, JPG, DAC).
  std::size_t at = 2;
  while (at + 4 <= b.size()) {
    if (static_cast<unsigned char>(b[at]) != 0xFF) return false;
    const unsigned marker = static_cast<unsigned char>(b[at + 1]);
    if (marker == 0xFF) {  // fill byte
      ++at;
      continue;
    }
    if (marker == 0xD8 || marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) {  // no length
      at += 2;
      continue;
    }
    const std::uint32_t length = BigEndian16(b, at + 2);
    if (length < 2) return false;
    const bool sof = marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
    if (sof) {
      if (at + 9 > b.size()) return false;
      *height_px = BigEndian16(b, at + 5);
      *width_px = BigEndian16(b, at + 7);
      return true;
    }
    if (marker == 0xDA || marker == 0xD9) return false;  // scan data before any frame header
    at += 2 + length;
  }
  return false;
}

cv::Mat ReadImage(const std::string& path, int imread_flags) {
  CheckReadableFile(path);
  const std::string bytes = ReadFileBytes(path);
  if (bytes.size() > static_cast<std::size_t>(INT32_MAX)) {
    throw FormatError(path, "image", "a file of at most 2 GiB", std::to_string(bytes.size()) + " bytes");
  }
  std::int64_t width = 0, height = 0;
  if (ImageHeaderSize(bytes, &width, &height)) {
    if (width < 1 || height < 1 || width > kMaxImageSidePx || height > kMaxImageSidePx ||
        width * height > kMaxImagePixels) {
      throw FormatError(path, "image header",
                        "at most " + std::to_string(kMaxImagePixels / 1'000'000) + " megapixels and " +
                            std::to_string(kMaxImageSidePx) + " pixels a side",
                        std::to_string(width) + " x " + std::to_string(height) + " pixels");
    }
  }
  SilenceOpenCv();
  cv::Mat image;
  std::string error;
  {
    const std::lock_guard<std::mutex> lock(DecodeMutex());
    const QuietStderr quiet;
    try {
      const cv::Mat raw(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
      image = cv::imdecode(raw, imread_flags);
    } catch (const cv::Exception& e) {
      error = e.err;
      image.release();
    }
  }
  if (image.empty()) {
    throw FormatError(path, "image", "an image OpenCV can decode (PNG, JPEG, ...)",
                      error.empty() ? "undecodable data" : error);
  }
  return image;
}

void WritePng(const std::string& path, const cv::Mat& image, int compression) {
  std::vector<std::uint8_t> encoded;
  bool ok = false;
  SilenceOpenCv();
  try {
    ok = cv::imencode(".png", image, encoded, {cv::IMWRITE_PNG_COMPRESSION, compression});
  } catch (const cv::Exception& e) {
    throw FormatError(path, "PNG", "an image OpenCV can encode", e.err);
  }
  if (!ok) throw FormatError(path, "PNG", "an image OpenCV can encode", "cv::imencode failed");
  WriteFileAtomically(path, std::string(encoded.begin(), encoded.end()));
}

}  // namespace mm
