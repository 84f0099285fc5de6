// Previews of cylindrical scans: the radius as shaded relief and the colour, both unwrapped (h, phi) and as
// a frontal orthographic view of the scan surface (the scan grid rendered as a mesh), and contact sheets.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "formats/scan.h"

namespace mm {

// Unwrapped relief (left) and colour (right), height x 2*width, CV_8UC3 (BGR, sRGB). Missing data is shown
// in dark violet.
cv::Mat RenderUnwrapped(const CylindricalScan& scan);

// Frontal orthographic view of the face (looking along -z) at `pixels_per_mm`; `relief` true gives grey
// shaded relief of the geometry, false the colour lightly shaded. Covers x in [-half_width, half_width],
// y in [y_min, y_max] (scanner frame, mm).
struct FrontalView {
  double half_width_mm = 95, y_min_mm = -130, y_max_mm = 150, pixels_per_mm = 1.6;
};
cv::Mat RenderFrontal(const CylindricalScan& scan, bool relief, const FrontalView& view = FrontalView());

// A per-scan preview: unwrapped relief and colour, then the frontal relief and colour, same height.
cv::Mat RenderPreview(const CylindricalScan& scan);

// Contact sheet: one tile per scan (frontal relief and colour side by side, captioned), `columns` tiles a row.
cv::Mat RenderContactTile(const CylindricalScan& scan, const std::string& caption, const FrontalView& view);
cv::Mat RenderContactSheet(const std::vector<cv::Mat>& tiles, int columns);  // tiles of equal size

// cv::imwrite to a temporary name ending in .png, then rename: no partial PNG under `path`. Throws on failure.
// `compression`: PNG level 0..9 (9 is smallest and slowest).
void WritePngAtomically(const std::string& path, const cv::Mat& image, int compression = 4);

}  // namespace mm
