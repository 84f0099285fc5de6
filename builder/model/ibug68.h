// The 68 feature points of the iBUG / 300-W markup on the model (the feature points of seed paper
// section 3.1, eq. (7), that the fitter matches to image points): the ids and descriptions under which the
// model file stores them (/metadata/landmarks/json, schemas/model.md), and the mapping of a hand annotation
// of the reference scan (formats/landmarks.h, in the scan's texture pixels) onto the reference mesh.
//
// "Right" and "left" are the subject's: iBUG point 36, the right eye's outer corner, appears on the image
// left of a frontal photograph (and at the smaller column of a cylindrical scan).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "formats/landmarks.h"
#include "formats/scan.h"

namespace mm {

inline constexpr int kIbug68Points = 68;

// The model file's landmark id of iBUG point `index` (0..67): "ibug68.00" .. "ibug68.67".
std::string Ibug68LandmarkId(int index);
// What the point is, e.g. "iBUG-68 point 36: right eye, outer corner".
std::string Ibug68Description(int index);

// One annotated point on the mesh.
struct AnnotatedVertex {
  int ibug_id = -1;         // 0..67
  int vertex = -1;          // index into the candidate vertices; -1: none within the distance limit
  double distance_mm = 0;   // from the annotated surface point to that vertex (cylinder distance, see below)
  bool on_surface = false;  // the annotation's own surface point was known (data near the annotated pixel)
};

// Maps every point of `landmarks` (pixels of `scan`'s texture image: x = column, y = row) to the nearest
// vertex of the reference mesh: `vertex_pixel` (2 by #N, (row, col) of the vertices, on pixels with data)
// where `allowed` (#N) is 1. The annotated point lies on the surface the scan shows there: the radius of
// the nearest pixels with data (ScanPointNear, mouth.h) where `surface_mask` (#height*#width; empty = all)
// is 1, and the nearest vertex is taken in 3D. Where no such pixel lies within 2 pixels of the annotation
// (a point clicked in missing data), the nearest by distance on the cylinder: height and arc length at the
// vertex's radius. A point farther than `max_distance_mm` from every allowed vertex gets vertex -1.
// Throws FormatError ("SOURCE: points[i]: ...") for a point outside the scan's image.
std::vector<AnnotatedVertex> MapAnnotationToVertices(const Landmarks2D& landmarks, const std::string& source,
                                                     const CylindricalScan& scan, const Eigen::Matrix2Xf& vertex_pixel,
                                                     const std::vector<std::uint8_t>& allowed,
                                                     const std::vector<std::uint8_t>& surface_mask,
                                                     double max_distance_mm);

}  // namespace mm
