// The mouth of a cylindrical scan, found by colour and shape: the lips (red lipstick on the vermilion,
// seed paper section 2.1: "Red lipstick increased the contrast at the edge of the lips"), the mouth opening
// they enclose, and the three landmarks of section 2.5 (the corners of the mouth and the centre of the
// lip line), which place the same teeth behind every identity's closed lips.
//
// Pixels are (row, col) of the scan grid (formats/scan.h: row 0 at the top, col width/2 looks at the face).
// The face is searched in the frontal half of the scan (|phi| < 90 degrees).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "formats/scan.h"

namespace mm {

struct MouthSegmentationOptions {
  // Lipstick: a valid pixel whose linear red is at least min_lip_red and whose green and blue, relative to
  // its red, are at most these ratios. Lipstick is almost pure red (green/red ~ 0.01); skin has
  // green/red ~ 0.7, the wet inner lip and the gums ~ 0.3, so 0.2 keeps pixels that are mostly lipstick.
  float min_lip_red = 0.06f;         // linear 0..1, range (0, 1)
  float max_lip_green_ratio = 0.2f;  // green / red, range (0, 1)
  float max_lip_blue_ratio = 0.3f;   // blue / red, range (0, 1)
  // The border of the lipstick, used at the corners where it tapers to a point over a few blended pixels:
  // where green/red has gone this share of the way from the lipstick's (median over the lips) to the skin's
  // around the mouth (median over a ring around the lips). 0.5 = half lipstick, half skin. Range (0, 1).
  float lip_border_blend = 0.5f;
  // Lips smaller than this are no lips (the scan shows no lipstick): FormatError. Pixels, >= 1.
  int min_lip_area_px = 200;
  // Lip pieces (upper and lower lip, when they do not touch) are kept when at least this share of the
  // largest piece and within max_lip_gap_px rows of it. Range [0, 1] and >= 0.
  double min_lip_piece_fraction = 0.1;
  int max_lip_gap_px = 60;
  // Closing radius applied to the lipstick mask before the enclosure test, so that the fine lip lines and
  // single dark pixels do not leak. Pixels, 0..5.
  int lip_closing_px = 1;
  // An opening smaller than this is reported empty (closed lips; isolated missing pixels). Pixels, >= 0.
  int min_opening_area_px = 12;
  // Missing data connected to the opening is part of it up to this distance from the enclosed part (the
  // corners of the opening, where the scanner does not see in). Pixels, 0..20.
  int opening_growth_px = 4;
  // Columns at each mouth corner over which the borders of the lips are fitted to find where they meet.
  // Pixels, 3..30.
  int corner_fit_columns = 6;
  // Columns on either side of the midline over which the lip line is measured (median). Pixels, 0..20.
  int midline_half_width_px = 3;
  // Throws OptionsError ("MouthSegmentationOptions.FIELD = VALUE: RULE", formats/options.h).
  void Check() const;
};

struct MouthRegions {
  int height = 0, width = 0;          // the scan's grid
  std::vector<std::uint8_t> lips;     // #height*#width, row-major; 1 = lipstick of the selected lips
  std::vector<std::uint8_t> opening;  // #height*#width; 1 = enclosed by the lips (interior, teeth, tongue,
                                      // missing data inside the mouth); all 0 when the lips are closed
  int opening_area_px = 0;
  bool closed = true;  // no opening of at least min_opening_area_px

  // Landmarks (row, col), sub-pixel. "Left" is the subject's left (+x, larger column).
  Eigen::Vector2f left_corner_px = Eigen::Vector2f::Zero();
  Eigen::Vector2f right_corner_px = Eigen::Vector2f::Zero();
  // The centre of the line between the lips at the midline (the stomion). With the lips apart it is the
  // midpoint of the two inner lip edges below.
  Eigen::Vector2f lip_line_centre_px = Eigen::Vector2f::Zero();
  // The inner edge of the upper lip and of the lower lip at the midline (stomion superius / inferius);
  // both equal lip_line_centre_px when the lips are closed.
  Eigen::Vector2f upper_lip_centre_px = Eigen::Vector2f::Zero();
  Eigen::Vector2f lower_lip_centre_px = Eigen::Vector2f::Zero();

  // The same landmarks in the scan frame (mm), on the lip surface (radius from the nearby lip pixels).
  Eigen::Vector3f left_corner_mm = Eigen::Vector3f::Zero();
  Eigen::Vector3f right_corner_mm = Eigen::Vector3f::Zero();
  Eigen::Vector3f lip_line_centre_mm = Eigen::Vector3f::Zero();
  Eigen::Vector3f upper_lip_centre_mm = Eigen::Vector3f::Zero();
  Eigen::Vector3f lower_lip_centre_mm = Eigen::Vector3f::Zero();

  // The border of the opening, ordered around it (row, col of the border pixels' centres); empty when closed.
  std::vector<Eigen::Vector2f> inner_lip_contour;

  std::size_t index(int row, int col) const { return static_cast<std::size_t>(row) * width + col; }
};

// Throws OptionsError for bad options, FormatError (naming the scan by subject and label) when the scan
// shows no lips.
MouthRegions SegmentMouth(const CylindricalScan& scan, const MouthSegmentationOptions& options = {});

// The 3D point (scan frame, mm) of a sub-pixel position, with the radius taken from the valid pixels of
// `mask` (or of the whole scan when `mask` is empty) nearest to it: the median over a small window, so that
// a landmark on the border between lips and opening lies on the lip.
Eigen::Vector3f ScanPointNear(const CylindricalScan& scan, const Eigen::Vector2f& pixel,
                              const std::vector<std::uint8_t>& mask = {}, int window_px = 2);

// "scan SUBJECT/LABEL", for error messages.
std::string ScanName(const CylindricalScan& scan);

}  // namespace mm
