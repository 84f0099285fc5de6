// Mesh ingest: resamples a real scan mesh into a cylindrical scan (formats/scan.h) by casting, for each of
// the rows x columns steps, the radial ray from a vertical axis against the mesh (CGAL AABB tree) and keeping
// the outermost hit, as the laser of section 2.1 would see it. The axis is chosen from the head's shape
// unless given.
#pragma once

#include <optional>
#include <string>

#include "builder/mesh.h"
#include "formats/scan.h"

namespace mm {

struct IngestOptions {
  std::string units = "auto";         // unit of the mesh coordinates: mm, cm, m or auto (from the mesh size)
  std::string up = "y";               // the axis that points up in the mesh: y or z
  std::optional<double> axis_x_mm;    // axis position (after unit conversion); default: from the head shape
  std::optional<double> axis_z_mm;
  std::optional<double> origin_y_mm;  // height of h = 0 on the axis; default: centres the head in the range
  int rows = 512, columns = 512;      // >= 8
  float mm_per_h_step = 0.615f;       // > 0
  double min_incidence_cos = 0.05;    // hits more grazing than this are reported missing, 0..1
  std::string subject_id, expression_label = "neutral";
  void Check() const;  // throws OptionsError
};

struct IngestReport {
  double scale_to_mm = 1;             // applied to the mesh coordinates
  std::string units;                  // as resolved
  Eigen::Vector3d axis_origin_mm = Eigen::Vector3d::Zero();
  int pixels = 0, hits = 0, valid = 0, grazing = 0;
  // Front region: pixels within +-75 degrees of the face direction, between the lowest and highest row hit
  // there; missing = no valid data in it.
  int front_pixels = 0, front_missing = 0;
  std::string Summary() const;  // several lines, for the tool
};

// `mesh` in its own units; the result's positions are in mm in a frame where the axis is x = z = 0 offset by
// axis_origin_mm (formats/scan.h).
CylindricalScan IngestMesh(const TriMesh& mesh, const IngestOptions& options, IngestReport* report = nullptr);

// The scale from the mesh's units to mm ("auto": head-sized meshes in m, cm or mm by their height).
double UnitScale(const TriMesh& mesh, const std::string& units, std::string* resolved = nullptr);

}  // namespace mm
