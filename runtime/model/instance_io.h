// Files the runtime writes and reads besides model and fit files: coefficient vectors (JSON), instance
// meshes (PLY, OBJ) and rendered images (PNG). All writes are atomic (formats/atomic_file.h).
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "runtime/model/morphable_model.h"

namespace mm {

// JSON: {"format": "mm-coefficients", "shape": [...], "color": [...], "expression": [...]}; a missing array
// means zeros. Throws FormatError (file, item, expected, found).
Coefficients ReadCoefficientsJson(const std::string& path);
void WriteCoefficientsJson(const Coefficients& coefficients, const std::string& path);

// The instance as a mesh with per-vertex colours round(255 * clamp(albedo, 0, 1)): ASCII PLY
// (x y z red green blue, uchar colours) or OBJ ("v x y z r g b" with colours in 0..1, faces 1-based).
// The format follows the extension (.ply or .obj); throws OptionsError for another extension.
void WriteInstanceMesh(const Instance& instance, const Eigen::Matrix3Xi& triangles, const std::string& path);

// An 8-bit image (grey, BGR or BGRA as stored) with cv::imread; throws FormatError naming the file for a
// missing or unreadable file, another bit depth or two channels.
cv::Mat ReadImageFile(const std::string& path);

// Encodes a PNG in memory and writes it with WriteFileAtomically (`path` ends in .png, or is "-" for standard
// output). Throws FormatError (one line, also for OpenCV's own errors).
void WritePngAtomically(const cv::Mat& image, const std::string& path);

}  // namespace mm
