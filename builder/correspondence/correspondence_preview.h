// A picture of one correspondence (issue: dense correspondence): the reference's mesh lines carried onto
// the scan by the match, next to the error of every vertex against the ground truth as a heat map.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "builder/correspondence/correspondence.h"

namespace mm {

struct CorrespondencePreviewOptions {
  int line_every_px = 12;     // a mesh line every this many reference rows / columns
  float max_error_mm = 3.0f;  // the top of the heat map's scale
  int scale = 2;              // output pixels per scan pixel
};

// Left: the scan's colour around the face (the middle half of the azimuth range) with the mesh lines;
// right: per-vertex error (mm; NaN = not evaluated) at the scan position each vertex maps to, with a colour
// bar. `error_mm` may be empty (no ground truth): the right panel is then left out.
cv::Mat RenderCorrespondencePreview(const CylindricalScan& scan, const ReferenceMesh& mesh, const ScanMatch& match,
                                    const std::vector<float>& error_mm,
                                    const CorrespondencePreviewOptions& options = {});

}  // namespace mm
