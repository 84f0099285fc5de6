// Mesh ingest: resamples a real scan mesh into a cylindrical scan (formats/scan.h) by casting, for each of
// the rows x columns steps, the radial ray from a vertical axis against the mesh (CGAL AABB tree) and keeping
// the outermost hit, as the laser of section 2.1 would see it. The axis is chosen from the head's shape
// unless given.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "builder/core/mesh.h"
#include "formats/scan.h"

namespace mm {

struct IngestOptions {
  std::string units = "auto";       // unit of the mesh coordinates: mm, cm, m or auto (from the mesh size)
  std::string up = "y";             // the axis that points up in the mesh: y or z
  std::optional<double> axis_x_mm;  // axis position (after unit conversion); default: from the head shape
  std::optional<double> axis_z_mm;
  std::optional<double> origin_y_mm;  // height of h = 0 on the axis; default: centres the head in the range
  int rows = 512, columns = 512;      // >= 8
  float mm_per_h_step = 0.615f;       // > 0
  double min_incidence_cos = 0.05;    // hits more grazing than this are reported missing, 0..1
  std::string subject_id, expression_label = "neutral";
  void Check() const;  // throws OptionsError
};

struct IngestReport {
  double scale_to_mm = 1;  // applied to the mesh coordinates
  std::string units;       // as resolved
  Eigen::Vector3d axis_origin_mm = Eigen::Vector3d::Zero();
  int pixels = 0, hits = 0, valid = 0, grazing = 0;
  // Front region: pixels within +-75 degrees of the face direction, between the lowest and highest row hit
  // there; missing = no valid data in it.
  int front_pixels = 0, front_missing = 0;
  std::string Summary() const;  // several lines, for the tool
};

// Which mesh point each scan pixel sees: the ground truth of an ingested scan. For meshes that share one
// topology (ICT-FaceKit: vertex i is the same anatomical point in every file), the same triangle and
// barycentric coordinates on another mesh give the true corresponding point there (seed paper section 2.3
// asks for correspondence; this is how it is measured on real face shapes).
struct IngestHits {
  int rows = 0, columns = 0;
  // #rows*#columns (scan index): index into the input mesh's `triangles`, -1 where the scan has no valid
  // sample (no hit, a grazing hit, or beyond the axis).
  std::vector<std::int32_t> triangle;
  // #rows*#columns: barycentric weights of the triangle's corners 1 and 2 (corner 0 has 1 - b1 - b2), 0..1.
  std::vector<float> b1, b2;
  // The transform the ingest applied to the mesh coordinates: mm = scale_to_mm * p, then (x, z, -y) when
  // the mesh had z up. Kept here so that PointMm maps any mesh of the same topology into the same frame.
  double scale_to_mm = 1;
  bool z_up = false;

  // The point of `mesh` (same topology as the ingested one, its own units) at the hit of scan pixel
  // `index`, in the scan frame (mm, y up). False where the pixel has no hit or the triangle index is out of
  // `mesh`'s range.
  bool PointMm(const TriMesh& mesh, std::size_t index, Eigen::Vector3d* point_mm) const;
};

// `mesh` in its own units; the result's positions are in mm in a frame where the axis is x = z = 0 offset by
// axis_origin_mm (formats/scan.h). `hits` (optional) receives the triangle and barycentric coordinates seen
// at every pixel.
CylindricalScan IngestMesh(const TriMesh& mesh, const IngestOptions& options, IngestReport* report = nullptr,
                           IngestHits* hits = nullptr);

// The scale from the mesh's units to mm ("auto": head-sized meshes in m, cm or mm by their height).
double UnitScale(const TriMesh& mesh, const std::string& units, std::string* resolved = nullptr);

}  // namespace mm
