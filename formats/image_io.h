// Images (PNG, JPEG and what else OpenCV decodes) read and written with our rules: one-line errors naming
// the file, a size limit checked in the file's header before anything is decoded, no message of OpenCV or
// libpng on stderr, and atomic writes (formats/atomic_file.h). Shared by the builder (textures, previews)
// and the runtime (photographs, renders).
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>

namespace mm {

// Largest image read: 100 megapixels (a 10,000 x 10,000 photograph; 300 MB as 8-bit RGB) and 65,535
// pixels a side.
inline constexpr std::int64_t kMaxImagePixels = 100'000'000;
inline constexpr int kMaxImageSidePx = 65535;

// Reads an image file with cv::imdecode's `imread_flags` (cv::IMREAD_COLOR, cv::IMREAD_UNCHANGED, ...).
// Throws FormatError for a missing or special file, a PNG or JPEG header beyond the limits above, or data
// OpenCV cannot decode. libpng's warnings (e.g. "iCCP: known incorrect sRGB profile") are not printed.
cv::Mat ReadImage(const std::string& path, int imread_flags);

// Width and height from a PNG's or a baseline/progressive JPEG's header; false for other formats.
bool ImageHeaderSize(const std::string& bytes, std::int64_t* width_px, std::int64_t* height_px);

// Encodes a PNG in memory (zlib level `compression`, 0..9) and writes it atomically to `path` ("-":
// standard output). Throws FormatError, also for OpenCV's errors (one line).
void WritePng(const std::string& path, const cv::Mat& image, int compression = 3);

}  // namespace mm
