// A small line-plot writer (OpenCV drawing): axes with "nice" 1-2-5 ticks, labels, a title, a legend and
// several series, written as PNG atomically. For the model-quality figures of mm-analyze; pictures people
// would rather look at than tables of numbers.
#pragma once

#include <limits>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace mm {

struct PlotSeries {
  std::string label;                 // shown in the legend (empty: not listed)
  std::vector<double> x, y;          // data coordinates, equal sizes; non-finite points break the line
  cv::Scalar color_bgr{-1, -1, -1};  // BGR 0..255; any negative channel = the palette's next colour
  bool markers = true;               // a small disc at every point (else the line only)
};

struct PlotOptions {
  int width_px = 960, height_px = 600;  // image size. Range [240, 8000] each.
  std::string title, x_label, y_label;
  // Axis ranges in data units; NaN = from the data (widened to the enclosing ticks). Each min < max when set.
  double x_min = std::numeric_limits<double>::quiet_NaN(), x_max = std::numeric_limits<double>::quiet_NaN();
  double y_min = std::numeric_limits<double>::quiet_NaN(), y_max = std::numeric_limits<double>::quiet_NaN();
  bool integer_x_ticks = false;  // x ticks at whole numbers only (component counts)
  void Check() const;            // throws OptionsError (formats/options.h)
};

// Where the data went: the plotting area in pixels and the data range it shows.
struct PlotLayout {
  cv::Rect axes_px;  // inner plotting area
  double x_min = 0, x_max = 1, y_min = 0, y_max = 1;
  std::vector<double> x_ticks, y_ticks;
  // Pixel (column, row, sub-pixel) of a data point.
  cv::Point2d ToPixel(double x, double y) const;
};

// Tick positions at 1, 2 or 5 times a power of ten covering [lo, hi] with about `target` intervals; the first
// tick <= lo and the last >= hi. `integer`: steps of at least 1. lo < hi, finite.
std::vector<double> NiceTicks(double lo, double hi, int target, bool integer = false);

// The plot as a CV_8UC3 (BGR) image; `layout` (optional) receives the data-to-pixel mapping.
// Throws OptionsError for bad options or a series with x and y of different sizes, or no finite point at all.
cv::Mat RenderLinePlot(const std::vector<PlotSeries>& series, const PlotOptions& options, PlotLayout* layout = nullptr);

// RenderLinePlot, PNG-encoded and written atomically (formats/atomic_file.h). Throws FormatError on I/O.
void WriteLinePlot(const std::string& path, const std::vector<PlotSeries>& series, const PlotOptions& options);

}  // namespace mm
