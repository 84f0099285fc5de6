#include "builder/analysis/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/options.h"

namespace mm {

namespace {

// Colour-blind-friendly categorical palette (the common "tab10" hues), BGR.
const cv::Scalar kPalette[] = {{180, 119, 31},  {14, 127, 255}, {44, 160, 44},   {40, 39, 214},
                               {189, 103, 148}, {75, 86, 140},  {194, 119, 227}, {127, 127, 127}};
constexpr int kPaletteSize = sizeof(kPalette) / sizeof(kPalette[0]);
const cv::Scalar kBlack(0, 0, 0), kWhite(255, 255, 255), kGrid(225, 225, 225), kDark(60, 60, 60);
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

std::string Num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

// A tick label with as many decimals as the step needs (step 0.05 -> "0.35", step 20 -> "140").
std::string TickLabel(double value, double step) {
  const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, std::abs(value) < 1e-12 * step ? 0.0 : value);
  return buf;
}

double TickStep(const std::vector<double>& ticks) { return ticks.size() >= 2 ? ticks[1] - ticks[0] : 1.0; }

cv::Size TextSize(const std::string& text, double scale, int thickness, int* baseline = nullptr) {
  int b = 0;
  const cv::Size s = cv::getTextSize(text, kFont, scale, thickness, &b);
  if (baseline) *baseline = b;
  return s;
}

void PutText(cv::Mat* image, const std::string& text, cv::Point origin, double scale, const cv::Scalar& color,
             int thickness = 1) {
  cv::putText(*image, text, origin, kFont, scale, color, thickness, cv::LINE_AA);
}

// Ticks of a range the caller fixed: the nice ticks that fall inside it.
std::vector<double> TicksInside(double lo, double hi, int target, bool integer) {
  std::vector<double> all = NiceTicks(lo, hi, target, integer), inside;
  const double eps = 1e-9 * (hi - lo);
  for (double t : all) {
    if (t >= lo - eps && t <= hi + eps) inside.push_back(t);
  }
  return inside;
}

}  // namespace

void PlotOptions::Check() const {
  const OptionChecker check("PlotOptions");
  check.Require(width_px >= 240 && width_px <= 8000, "width_px", width_px, "must be in [240, 8000]");
  check.Require(height_px >= 240 && height_px <= 8000, "height_px", height_px, "must be in [240, 8000]");
  for (const auto& [name, value] :
       {std::pair<const char*, double>{"x_min", x_min}, {"x_max", x_max}, {"y_min", y_min}, {"y_max", y_max}}) {
    check.Require(!std::isinf(value), name, Num(value), "must be finite or NaN (automatic)");
  }
  check.Require(std::isnan(x_min) || std::isnan(x_max) || x_min < x_max, "x_min", Num(x_min),
                "must be < x_max = " + Num(x_max));
  check.Require(std::isnan(y_min) || std::isnan(y_max) || y_min < y_max, "y_min", Num(y_min),
                "must be < y_max = " + Num(y_max));
}

cv::Point2d PlotLayout::ToPixel(double x, double y) const {
  return {axes_px.x + (x - x_min) / (x_max - x_min) * (axes_px.width - 1),
          axes_px.y + (y_max - y) / (y_max - y_min) * (axes_px.height - 1)};
}

std::vector<double> NiceTicks(double lo, double hi, int target, bool integer) {
  if (!(std::isfinite(lo) && std::isfinite(hi) && lo < hi)) {
    throw OptionsError("NiceTicks: range [" + Num(lo) + ", " + Num(hi) + "] must be finite with lo < hi");
  }
  target = std::max(1, target);
  const double raw = (hi - lo) / target;
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  const double normalised = raw / magnitude;
  double step = (normalised < 1.5 ? 1 : normalised < 3.5 ? 2 : normalised < 7.5 ? 5 : 10) * magnitude;
  if (integer) step = std::max(1.0, std::round(step));
  const double first = std::floor(lo / step + 1e-9), last = std::ceil(hi / step - 1e-9);
  std::vector<double> ticks;
  for (double i = first; i <= last + 0.5; i += 1) ticks.push_back(i * step == 0 ? 0.0 : i * step);
  return ticks;
}

namespace {

// The data's extent after the fixed option ranges and widening: what the axes must show.
struct DataRange {
  double x_lo = INFINITY, x_hi = -INFINITY, y_lo = INFINITY, y_hi = -INFINITY;
};

// The state of one RenderLinePlot that its drawing steps share: the layout and the text and line sizes.
struct PlotFrame {
  PlotLayout layout;
  double scale = 1, tick_font = 0.5, label_font = 0.6, title_font = 0.7;  // text sizes scale with the image
  int thin = 1, thick = 2, pad = 10, marker_radius = 3;                   // pixels
  double x_step = 1, y_step = 1;                                          // tick spacing, data units
  std::vector<cv::Scalar> colors;                                         // one per series
};

// The finite points' extent, replaced by the option ranges where set; a flat range widened. Throws
// OptionsError for a series with x and y of different sizes or no finite point at all.
DataRange FindDataRange(const std::vector<PlotSeries>& series, const PlotOptions& options) {
  DataRange d;
  for (const PlotSeries& s : series) {
    if (s.x.size() != s.y.size()) {
      throw OptionsError("plot series \"" + s.label + "\": " + std::to_string(s.x.size()) + " x values but " +
                         std::to_string(s.y.size()) + " y values");
    }
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      d.x_lo = std::min(d.x_lo, s.x[i]);
      d.x_hi = std::max(d.x_hi, s.x[i]);
      d.y_lo = std::min(d.y_lo, s.y[i]);
      d.y_hi = std::max(d.y_hi, s.y[i]);
    }
  }
  if (!(d.x_lo <= d.x_hi)) throw OptionsError("plot \"" + options.title + "\": no series has a finite point");
  auto widen = [](double* lo, double* hi) {  // a flat range still needs an extent
    if (*hi - *lo > 1e-12 * std::max(1.0, std::abs(*hi))) return;
    const double pad = std::max(0.5, 0.05 * std::abs(*lo));
    *lo -= pad;
    *hi += pad;
  };
  if (!std::isnan(options.x_min)) d.x_lo = options.x_min;
  if (!std::isnan(options.x_max)) d.x_hi = options.x_max;
  if (!std::isnan(options.y_min)) d.y_lo = options.y_min;
  if (!std::isnan(options.y_max)) d.y_hi = options.y_max;
  widen(&d.x_lo, &d.x_hi);
  widen(&d.y_lo, &d.y_hi);
  return d;
}

// Sizes, ticks and the axes rectangle. Ticks first (the x ticks' count depends on the width, the y ticks'
// on the height), then the margins the tick labels need. Throws OptionsError when the axes would be tiny.
PlotFrame LayOut(const DataRange& d, const PlotOptions& options) {
  PlotFrame f;
  f.scale = std::min(options.width_px, options.height_px) / 600.0;  // text and line sizes
  f.tick_font = 0.5 * f.scale;
  f.label_font = 0.6 * f.scale;
  f.title_font = 0.7 * f.scale;
  f.thin = std::max(1, static_cast<int>(std::lround(f.scale)));
  f.thick = std::max(2, static_cast<int>(std::lround(2 * f.scale)));

  PlotLayout& layout = f.layout;
  const int x_target = std::max(2, options.width_px / 110), y_target = std::max(2, options.height_px / 80);
  const bool x_fixed = !std::isnan(options.x_min) && !std::isnan(options.x_max);
  const bool y_fixed = !std::isnan(options.y_min) && !std::isnan(options.y_max);
  layout.x_ticks = x_fixed ? TicksInside(d.x_lo, d.x_hi, x_target, options.integer_x_ticks)
                           : NiceTicks(d.x_lo, d.x_hi, x_target, options.integer_x_ticks);
  layout.y_ticks = y_fixed ? TicksInside(d.y_lo, d.y_hi, y_target, false) : NiceTicks(d.y_lo, d.y_hi, y_target, false);
  layout.x_min = std::isnan(options.x_min) ? std::min(d.x_lo, layout.x_ticks.front()) : d.x_lo;
  layout.x_max = std::isnan(options.x_max) ? std::max(d.x_hi, layout.x_ticks.back()) : d.x_hi;
  layout.y_min = std::isnan(options.y_min) ? std::min(d.y_lo, layout.y_ticks.front()) : d.y_lo;
  layout.y_max = std::isnan(options.y_max) ? std::max(d.y_hi, layout.y_ticks.back()) : d.y_hi;
  f.x_step = TickStep(layout.x_ticks);
  f.y_step = TickStep(layout.y_ticks);
  int y_label_width = 0;
  for (double t : layout.y_ticks)
    y_label_width = std::max(y_label_width, TextSize(TickLabel(t, f.y_step), f.tick_font, 1).width);
  const int text_height = TextSize("0", f.label_font, 1).height;
  const int pad = f.pad = static_cast<int>(10 * f.scale);
  const int left = pad + (options.y_label.empty() ? 0 : text_height + 2 * pad) + y_label_width + pad;
  const int top = pad + (options.title.empty() ? pad : TextSize("T", f.title_font, 2).height + 2 * pad);
  const int bottom =
      pad + TextSize("0", f.tick_font, 1).height + pad + (options.x_label.empty() ? 0 : text_height + 2 * pad);
  const int right = static_cast<int>(25 * f.scale);
  layout.axes_px = cv::Rect(left, top, options.width_px - left - right, options.height_px - top - bottom);
  if (layout.axes_px.width < 40 || layout.axes_px.height < 40) {
    throw OptionsError("plot \"" + options.title + "\": the image is too small for its labels");
  }
  f.marker_radius = std::max(2, static_cast<int>(std::lround(3 * f.scale)));
  return f;
}

// Grid lines, tick marks and tick labels of both axes, then the axes' frame.
void DrawGridAndTicks(cv::Mat* image, const PlotFrame& f) {
  const PlotLayout& layout = f.layout;
  const cv::Rect& a = layout.axes_px;
  const int pad = f.pad;
  for (double t : layout.x_ticks) {
    const int col = static_cast<int>(std::lround(layout.ToPixel(t, layout.y_min).x));
    if (col < a.x - 1 || col > a.x + a.width) continue;
    cv::line(*image, {col, a.y}, {col, a.y + a.height - 1}, kGrid, f.thin);
    cv::line(*image, {col, a.y + a.height - 1}, {col, a.y + a.height - 1 + pad / 2}, kBlack, f.thin);
    const std::string text = TickLabel(t, f.x_step);
    const cv::Size s = TextSize(text, f.tick_font, 1);
    PutText(image, text, {col - s.width / 2, a.y + a.height + pad / 2 + pad / 2 + s.height}, f.tick_font, kDark);
  }
  for (double t : layout.y_ticks) {
    const int row = static_cast<int>(std::lround(layout.ToPixel(layout.x_min, t).y));
    if (row < a.y - 1 || row > a.y + a.height) continue;
    cv::line(*image, {a.x, row}, {a.x + a.width - 1, row}, kGrid, f.thin);
    cv::line(*image, {a.x - pad / 2, row}, {a.x, row}, kBlack, f.thin);
    const std::string text = TickLabel(t, f.y_step);
    const cv::Size s = TextSize(text, f.tick_font, 1);
    PutText(image, text, {a.x - pad / 2 - pad / 2 - s.width, row + s.height / 2}, f.tick_font, kDark);
  }
  cv::rectangle(*image, a, kBlack, f.thin);
}

// Each series' own colour, or the palette's next one.
std::vector<cv::Scalar> SeriesColors(const std::vector<PlotSeries>& series) {
  std::vector<cv::Scalar> colors;
  int next_palette = 0;
  for (const PlotSeries& s : series) {
    const bool own = s.color_bgr[0] >= 0 && s.color_bgr[1] >= 0 && s.color_bgr[2] >= 0;
    colors.push_back(own ? s.color_bgr : kPalette[next_palette++ % kPaletteSize]);
  }
  return colors;
}

// Series, drawn into the axes' sub-image so that lines are clipped to it; sub-pixel coordinates (shift 4).
void DrawSeries(cv::Mat* image, const std::vector<PlotSeries>& series, const PlotFrame& f) {
  const PlotLayout& layout = f.layout;
  const cv::Rect& a = layout.axes_px;
  cv::Mat plot = (*image)(a);
  constexpr int kShift = 4;
  const double sub = 1 << kShift;
  auto fixed = [&](double x, double y) {
    const cv::Point2d p = layout.ToPixel(x, y) - cv::Point2d(a.x, a.y);
    return cv::Point(static_cast<int>(std::lround(p.x * sub)), static_cast<int>(std::lround(p.y * sub)));
  };
  for (std::size_t k = 0; k < series.size(); ++k) {
    const PlotSeries& s = series[k];
    for (std::size_t i = 0; i + 1 < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i]) || !std::isfinite(s.x[i + 1]) ||
          !std::isfinite(s.y[i + 1])) {
        continue;
      }
      cv::line(plot, fixed(s.x[i], s.y[i]), fixed(s.x[i + 1], s.y[i + 1]), f.colors[k], f.thick, cv::LINE_AA, kShift);
    }
    if (!s.markers) continue;
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (std::isfinite(s.x[i]) && std::isfinite(s.y[i])) {
        cv::circle(plot, fixed(s.x[i], s.y[i]), f.marker_radius << kShift, f.colors[k], cv::FILLED, cv::LINE_AA,
                   kShift);
      }
    }
  }
}

// The corner of the axes where a legend box of size `box` covers the fewest data points (the first such
// of top right, bottom right, top left, bottom left).
cv::Point LegendCorner(const std::vector<PlotSeries>& series, const PlotFrame& f, const cv::Size& box) {
  const cv::Rect& a = f.layout.axes_px;
  const int pad = f.pad;
  const cv::Point corners[] = {{a.x + a.width - box.width - pad, a.y + pad},
                               {a.x + a.width - box.width - pad, a.y + a.height - box.height - pad},
                               {a.x + pad, a.y + pad},
                               {a.x + pad, a.y + a.height - box.height - pad}};
  cv::Point best = corners[0];
  long best_count = -1;
  for (const cv::Point& corner : corners) {
    const cv::Rect r(corner, box);
    long count = 0;
    for (const PlotSeries& s : series) {
      for (std::size_t i = 0; i < s.x.size(); ++i) {
        if (std::isfinite(s.x[i]) && std::isfinite(s.y[i]) && r.contains(f.layout.ToPixel(s.x[i], s.y[i]))) ++count;
      }
    }
    if (best_count < 0 || count < best_count) {
      best_count = count;
      best = corner;
    }
  }
  return best;
}

// Legend of the labelled series: in the corner of the axes that covers the fewest data points.
void DrawLegend(cv::Mat* image, const std::vector<PlotSeries>& series, const PlotFrame& f) {
  std::vector<std::size_t> listed;
  for (std::size_t k = 0; k < series.size(); ++k) {
    if (!series[k].label.empty()) listed.push_back(k);
  }
  if (listed.empty()) return;
  const int pad = f.pad;
  const int swatch = static_cast<int>(28 * f.scale), line_height = TextSize("Ag", f.tick_font, 1).height + pad;
  int width = 0;
  for (std::size_t k : listed) width = std::max(width, TextSize(series[k].label, f.tick_font, 1).width);
  const cv::Size box(width + swatch + 3 * pad, static_cast<int>(listed.size()) * line_height + pad);
  const cv::Rect r(LegendCorner(series, f, box), box);
  cv::rectangle(*image, r, kWhite, cv::FILLED);
  cv::rectangle(*image, r, kDark, f.thin);
  for (std::size_t j = 0; j < listed.size(); ++j) {
    const std::size_t k = listed[j];
    const int row = r.y + pad / 2 + static_cast<int>(j) * line_height + line_height / 2;
    cv::line(*image, {r.x + pad, row}, {r.x + pad + swatch, row}, f.colors[k], f.thick, cv::LINE_AA);
    if (series[k].markers) {
      cv::circle(*image, {r.x + pad + swatch / 2, row}, f.marker_radius, f.colors[k], cv::FILLED, cv::LINE_AA);
    }
    PutText(image, series[k].label, {r.x + 2 * pad + swatch, row + TextSize("A", f.tick_font, 1).height / 2},
            f.tick_font, kBlack);
  }
}

// Title, axis labels (the y label rotated to read upwards).
void DrawTitleAndLabels(cv::Mat* image, const PlotOptions& options, const PlotFrame& f) {
  const cv::Rect& a = f.layout.axes_px;
  const int pad = f.pad;
  if (!options.title.empty()) {
    const cv::Size s = TextSize(options.title, f.title_font, 2);
    PutText(image, options.title, {a.x + (a.width - s.width) / 2, pad + s.height}, f.title_font, kBlack, 2);
  }
  if (!options.x_label.empty()) {
    const cv::Size s = TextSize(options.x_label, f.label_font, 1);
    PutText(image, options.x_label, {a.x + (a.width - s.width) / 2, options.height_px - pad}, f.label_font, kBlack);
  }
  if (!options.y_label.empty()) {
    int baseline = 0;
    const cv::Size s = TextSize(options.y_label, f.label_font, 1, &baseline);
    cv::Mat text(s.height + baseline + 2, s.width + 2, CV_8UC3, kWhite);
    PutText(&text, options.y_label, {1, s.height + 1}, f.label_font, kBlack);
    cv::Mat rotated;
    cv::rotate(text, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int row = std::max(0, a.y + (a.height - rotated.rows) / 2);
    const cv::Rect target(pad, row, rotated.cols, std::min(rotated.rows, options.height_px - row));
    rotated(cv::Rect(0, 0, target.width, target.height)).copyTo((*image)(target));
  }
}

}  // namespace

cv::Mat RenderLinePlot(const std::vector<PlotSeries>& series, const PlotOptions& options, PlotLayout* layout_out) {
  options.Check();
  PlotFrame frame = LayOut(FindDataRange(series, options), options);
  frame.colors = SeriesColors(series);
  cv::Mat image(options.height_px, options.width_px, CV_8UC3, kWhite);
  DrawGridAndTicks(&image, frame);
  DrawSeries(&image, series, frame);
  DrawLegend(&image, series, frame);
  DrawTitleAndLabels(&image, options, frame);
  if (layout_out) *layout_out = frame.layout;
  return image;
}

void WriteLinePlot(const std::string& path, const std::vector<PlotSeries>& series, const PlotOptions& options) {
  const cv::Mat image = RenderLinePlot(series, options);
  std::vector<unsigned char> png;
  bool ok = false;
  try {
    ok = cv::imencode(".png", image, png, {cv::IMWRITE_PNG_COMPRESSION, 6});
  } catch (const cv::Exception& e) {
    throw FormatError(path, "PNG image", "an image OpenCV can encode", std::string("OpenCV error: ") + e.what());
  }
  if (!ok) throw FormatError(path, "PNG image", "an image OpenCV can encode", "cv::imencode failed");
  WriteFileAtomically(path, std::string(png.begin(), png.end()));
}

}  // namespace mm
