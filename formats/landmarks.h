// 2D facial landmarks in an image: the feature points that initialise the fit of seed paper section 3.1
// (eq. (7)). Two forms, recognised by content:
//   - iBUG .pts (the 300-W "version: 1 / n_points: 68 / { x y ... }" text), all 68 points in iBUG order;
//   - our JSON ("format": "mm-landmarks"), any subset of the 68 iBUG ids, plus the image it refers to.
// Layout: schemas/landmarks.md; machine-readable: schemas/landmarks.schema.json (the validator reads the
// header keys, point counts, JSON keys and types from there).
//
// Coordinates in memory and in JSON: pixels, x right, y down, the centre of the top-left pixel at (0, 0).
// The .pts files of 300-W are 1-based (the top-left pixel centre at (1, 1)): the reader subtracts 1 and
// the writer adds 1.
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace mm {

inline constexpr const char* kLandmarksFormat = "mm-landmarks";
inline constexpr int kLandmarksMajor = 1;
inline constexpr int kLandmarksMinor = 0;

struct Landmarks2D {
  std::vector<Eigen::Vector2d> points;  // pixels, x right, y down, (0, 0) = centre of the top-left pixel
  std::vector<int> ids;                 // iBUG 68 index (0-based: 0 = right jaw end .. 67), one per point
  std::string image_path;               // the image the points refer to (JSON only; empty from .pts)
};

// Reads a .pts or JSON file (recognised by content) and checks it. Throws FormatError
// ("FILE: ITEM: expected X, found Y").
Landmarks2D ReadLandmarks(const std::string& path);
void ValidateLandmarks(const std::string& path);

// Checks an in-memory set against the JSON rules of the schema (one id per point, ids unique and within
// the iBUG range, point count within the schema's limits, finite coordinates). `source` names the file.
void ValidateLandmarks(const Landmarks2D& landmarks, const std::string& source);

// Writes iBUG .pts atomically. Needs exactly the schema's point count with ids 0..67 in order (a .pts file
// has no ids). Coordinates are written 1-based, in the shortest form that reads back to the same double;
// a .pts round trip is exact to within floating-point rounding of the +-1 shift.
void WritePts(const Landmarks2D& landmarks, const std::string& path);

// Writes the JSON form atomically (exact round trip).
void WriteLandmarksJson(const Landmarks2D& landmarks, const std::string& path);

// For mm-inspect: count, ids, bounding box, image.
nlohmann::json SummarizeLandmarks(const Landmarks2D& landmarks);

}  // namespace mm
