// The synthetic scanner's ground truth of one scan (schemas/ground-truth.md, format mm-ground-truth 1.0):
// for each pixel, the generator surface point (part, u, v) the scanner's ray hits and its noise-free radius.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace mm {

// The part of the head a generator surface point lies on (the synthetic head of builder/synth/head_model.h).
enum class SurfacePart : std::uint8_t {
  kNone = 0,
  kSkin = 1,
  kMouthInterior = 2,
  kEyeLeft = 3,  // the subject's left eye (at +x)
  kEyeRight = 4,
  kTeethUpper = 5,
  kTeethLower = 6,
};
const char* SurfacePartName(SurfacePart part);

inline constexpr const char* kGroundTruthFormat = "mm-ground-truth";
inline constexpr int kGroundTruthMajor = 1;

// Per pixel: which generator surface point the scanner sees (builder/synth/head_model.h SurfacePart and (u, v)).
// Filled for every pixel with a hit, also where the scan reports missing data.
struct ScanGroundTruth {
  int height = 0, width = 0;
  std::vector<std::uint8_t> part;  // SurfacePart, 0 = the ray hits nothing
  std::vector<float> u, v;         // generator surface coordinates
  std::vector<float> radius_mm;    // noise-free radius of the hit
};

ScanGroundTruth ReadGroundTruth(const std::string& path);                      // validates; throws FormatError
void WriteGroundTruth(const ScanGroundTruth& truth, const std::string& path);  // atomic; throws FormatError
bool HasGroundTruthMagic(const std::string& path);
nlohmann::json SummarizeGroundTruth(const ScanGroundTruth& truth);

}  // namespace mm
