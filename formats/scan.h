// The cylindrical scan (OpenEXR) of seed paper section 2.1: radius r(h, phi) and color R, G, B, in 512
// steps of height h and azimuth phi, plus a validity mask for missing data.
// Layout: schemas/scan.md; machine-readable: schemas/scan.schema.json. Needs OpenEXR: builder side only
// (target mm_formats_exr).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace mm {

inline constexpr const char* kScanFormat = "mm-cylindrical-scan";
inline constexpr int kScanMajor = 1;
inline constexpr int kScanMinor = 0;

// Pixel (row i, column j) sees the surface point, in the scanner frame (mm, y up, face towards +z):
//   h = (height/2 - i) * mm_per_h_step,  phi = (j - width/2) * radians_per_phi_step,
//   p = axis_origin_mm + (r sin(phi), h, r cos(phi)).
// Row 0 is the top; phi = 0 (the centre column) looks at the front of the face; columns wrap around
// (periodic in phi).
// Storage is row-major: index i * width + j.
struct CylindricalScan {
  int height = 0;                       // number of h steps (rows)
  int width = 0;                        // number of phi steps (columns), periodic
  std::vector<float> radius_mm;         // #height*#width, distance from the axis
  std::vector<float> red, green, blue;  // linear, 0..1
  std::vector<std::uint8_t> valid;      // 1 = measured, 0 = missing (radius and color undefined there)
  float mm_per_h_step = 0.615f;
  float radians_per_phi_step = 0.0122718f;                   // 2*pi/512
  Eigen::Vector3f axis_origin_mm = Eigen::Vector3f::Zero();  // world position of (h=0) on the axis
  std::string subject_id;
  std::string expression_label;  // viseme name, series step, or "neutral"

  std::size_t index(int row, int col) const { return static_cast<std::size_t>(row) * width + col; }
  // Allocates all channels for height x width, all invalid.
  void Resize(int rows, int cols);
};

// Reads and validates (channels, attributes and pixel values against schemas/scan.schema.json); throws
// FormatError "FILE: ITEM: expected X, found Y". OpenEXR's own exceptions (damaged files) are converted.
// Radius and colour at invalid pixels read as 0 (writers store 0 there).
CylindricalScan ReadScan(const std::string& path);
void ValidateScan(const std::string& path);

// Checks an in-memory scan: extents 1..4096 (max_extent), every channel #height*#width, valid in {0, 1},
// at valid pixels a finite radius >= 0 and colours in [0, 1], positive finite steps, finite axis origin.
// `source` names the file in the FormatError.
void ValidateScan(const CylindricalScan& scan, const std::string& source);

// Validates, then writes atomically (ZIP compression, FLOAT channels). Radius and colour are stored as 0 at
// invalid pixels. Deterministic: identical scans give byte-identical files (nothing time-dependent is
// written).
void WriteScan(const CylindricalScan& scan, const std::string& path);

// For mm-inspect: size, valid fraction, radius range and colour means over valid pixels, steps, labels.
nlohmann::json SummarizeScan(const CylindricalScan& scan);

}  // namespace mm
