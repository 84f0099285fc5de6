// The virtual cylindrical laser scanner (docs/SYNTH.md), standing in for the Cyberware 3030PS of seed paper
// section 2.1: 512 steps in height h and azimuth phi; for each step the radius r(h, phi) and colour R, G, B
// of the outermost surface point on the radial ray from the vertical axis (formats/scan.h convention),
// with what a laser scanner really gives: no return where the ray misses or grazes the surface, where the
// surface is too dark, or where the camera, which views the laser stripe from above and from below
// (triangulation), cannot see the lit point (inside the mouth, under the chin, nostrils, behind the ears);
// and radius noise.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "builder/core/cylinder.h"
#include "builder/core/mesh.h"
#include "formats/ground_truth.h"
#include "formats/scan.h"

namespace mm {

struct ScannerOptions {
  int rows = 512;                                            // h steps, >= 8
  int columns = 512;                                         // phi steps over 360 degrees, >= 8
  float mm_per_h_step = 0.615f;                              // > 0
  Eigen::Vector3f axis_origin_mm = Eigen::Vector3f::Zero();  // world position of h = 0 on the axis
  double radius_noise_mm = 0.1;                              // standard deviation of the radius noise, >= 0
  double min_incidence_cos = 0.15;                           // no return below this cosine between ray and normal, 0..1
  double min_signal = 0.006;           // no return below this albedo luminance x incidence cosine, >= 0
  double camera_elevation_deg = 18.0;  // triangulation angle of the two camera views, 0 = no test
  double camera_distance_mm = 350.0;   // camera distance from the axis, > maximum head radius
  double shading = 0.25;               // share of the recorded colour that follows the incidence, 0..1
  std::uint64_t noise_seed = 1;
  // Throws OptionsError naming the field, its value and the rule.
  void Check() const;
};

// ScanGroundTruth (which generator surface point each pixel sees) is a format: formats/ground_truth.h.

struct ScanStatistics {
  int hits = 0;      // pixels whose ray hits the mesh
  int valid = 0;     // pixels with data
  int grazing = 0;   // hits without data because of the incidence angle
  int dark = 0;      // ... because the surface is too dark
  int occluded = 0;  // ... because neither camera view sees the point
};

struct ScanResult {
  CylindricalScan scan;
  ScanGroundTruth truth;  // part/u/v filled only when the mesh has surface_uv and triangle_part
  ScanStatistics stats;
};

// Scans `mesh` (positions in the scanner frame, mm). Deterministic for a given noise_seed.
ScanResult ScanMesh(const TriMesh& mesh, const ScannerOptions& options);

// ScanPoint (the 3D point of a pixel at a radius) is the cylindrical projection: builder/core/cylinder.h.

}  // namespace mm
