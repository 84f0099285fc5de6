// The teeth of seed paper section 2.4, extracted from the two teeth scans automatically instead of by hand:
// "We therefore recorded two scans where most of the teeth are visible (Figure 3), and manually extracted
// the polygons of the teeth". Teeth are picked by colour (bright, white-ish, low saturation) and shape
// (inside the mouth opening enclosed by the lips, builder/model/mouth.h; the upper jaw's above the occlusal gap,
// the lower jaw's below it; the largest connected pieces), cleaned morphologically, and triangulated on the
// scan grid, dropping spikes (radius outliers) and stretched triangles across depth steps.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "builder/model/mouth.h"
#include "formats/scan.h"

namespace mm {

enum class Jaw { kUpper, kLower };
const char* JawName(Jaw jaw);  // "upper", "lower"

struct TeethExtractionOptions {
  MouthSegmentationOptions mouth;
  // Tooth colour (linear RGB of the scan): max channel at least min_brightness, saturation
  // (max - min) / max at most max_saturation. Enamel is ~0.8 bright with saturation ~0.3; gums, tongue and
  // lipstick have saturation >= 0.6, the dark inside of the mouth is < 0.25 bright.
  float min_brightness = 0.35f;  // 0..1
  float max_saturation = 0.45f;  // 0..1
  // Morphological opening radius of the tooth mask (removes isolated bright pixels). Pixels, 0..3.
  int opening_px = 0;
  // Pieces of one jaw's teeth smaller than this share of its largest piece are dropped; pieces smaller
  // than min_piece_px always. Range [0, 1], >= 1.
  double min_piece_fraction = 0.05;
  int min_piece_px = 6;
  // Columns of the median filter that smooths the occlusal line between the jaws. Pixels, odd, 1..41.
  int occlusal_median_px = 9;
  // A vertex whose radius differs from the median of its teeth neighbours (5 x 5) by more than this is a
  // spike and dropped. mm, > 0.
  float max_radius_deviation_mm = 1.5f;
  // Triangles with an edge longer than this bridge a depth step (between teeth, between jaws) and are
  // dropped. mm, > 0.
  float max_edge_mm = 3.0f;
  // Fewer teeth pixels than this: "no teeth" (FormatError). >= 1.
  int min_teeth_px = 30;
  // Throws OptionsError ("TeethExtractionOptions.FIELD = VALUE: RULE"; the mouth's as
  // "TeethExtractionOptions.mouth: MouthSegmentationOptions...", formats/options.h).
  void Check() const;
};

struct TeethMesh {
  Eigen::Matrix3Xf points_mm;   // 3 by #V, the scan's frame (formats/scan.h), mm
  Eigen::Matrix3Xf color;       // 3 by #V, linear RGB 0..1 (the scan's colour)
  Eigen::Matrix3Xi triangles;   // 3 by #F, vertex indices, counter-clockwise seen from outside (the front)
  Eigen::Matrix2Xf scan_pixel;  // 2 by #V, (row, col) of each vertex in the scan
  int pixels_selected = 0;      // tooth pixels of this jaw before the spike filter
};

// Throws OptionsError for bad options; FormatError naming the scan when it shows no lips or no teeth of
// that jaw.
TeethMesh ExtractTeeth(const CylindricalScan& teeth_scan, Jaw jaw, const TeethExtractionOptions& options = {});

// For people: the mouth region of the scan's colour image, enlarged `scale` times, with the lips (outlined
// in yellow), the opening (outlined in cyan), the landmarks (corners and lip-line centre, green crosses;
// upper and lower lip centres, small marks) and the vertices of the given teeth (upper jaw blue, lower jaw
// magenta). CV_8UC3, BGR.
struct MouthPreviewOptions {
  int scale = 4;       // 1..16
  int margin_px = 14;  // scan pixels around the mouth, 0..100
  // Further points to mark (row, col), as white circles: e.g. ground-truth landmarks in tests.
  std::vector<Eigen::Vector2f> extra_marks_px;
};
cv::Mat RenderMouthPreview(const CylindricalScan& scan, const MouthRegions& mouth,
                           const std::vector<std::pair<Jaw, const TeethMesh*>>& teeth = {},
                           const MouthPreviewOptions& options = {});
// The same, written as PNG atomically.
void WriteMouthPreview(const std::string& png_path, const CylindricalScan& scan, const MouthRegions& mouth,
                       const std::vector<std::pair<Jaw, const TeethMesh*>>& teeth = {},
                       const MouthPreviewOptions& options = {});

}  // namespace mm
