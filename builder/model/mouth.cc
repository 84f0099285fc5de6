#include "builder/model/mouth.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "builder/core/cylinder.h"
#include "formats/error.h"
#include "formats/options.h"

namespace mm {

namespace {

double Median(std::vector<double> values) {
  if (values.empty()) return 0;
  const std::size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(mid), values.end());
  return values[mid];
}

// Row of the lip line (contact of the closed lips) in one column: the lips meet in a shallow groove of the
// radius between the two vermilion bulges (their profiles fall off towards the contact line). The row where
// the radius lies deepest below both flanking maxima; sub-pixel by a parabola through the minimum.
// Returns NaN when the column shows no groove.
double GrooveRow(const CylindricalScan& scan, const std::vector<std::uint8_t>& lips, int col, int first, int last) {
  const int n = last - first + 1;
  if (n < 5) return std::nan("");
  std::vector<double> r(static_cast<std::size_t>(n), std::nan(""));
  for (int k = 0; k < n; ++k) {
    const std::size_t idx = scan.index(first + k, col);
    if (lips[idx] && scan.valid[idx]) r[static_cast<std::size_t>(k)] = scan.radius_mm[idx];
  }
  // Running maxima from above and from below.
  std::vector<double> above(r.size(), -1e30), below(r.size(), -1e30);
  double m = -1e30;
  for (int k = 0; k < n; ++k) {
    if (!std::isnan(r[static_cast<std::size_t>(k)])) m = std::max(m, r[static_cast<std::size_t>(k)]);
    above[static_cast<std::size_t>(k)] = m;
  }
  m = -1e30;
  for (int k = n - 1; k >= 0; --k) {
    if (!std::isnan(r[static_cast<std::size_t>(k)])) m = std::max(m, r[static_cast<std::size_t>(k)]);
    below[static_cast<std::size_t>(k)] = m;
  }
  int best = -1;
  double best_depth = 0;
  for (int k = 1; k < n - 1; ++k) {
    const double rk = r[static_cast<std::size_t>(k)];
    if (std::isnan(rk)) continue;
    const double depth = std::min(above[static_cast<std::size_t>(k)], below[static_cast<std::size_t>(k)]) - rk;
    if (depth > best_depth) {
      best_depth = depth;
      best = k;
    }
  }
  if (best < 0) return std::nan("");
  double offset = 0;
  const double a = r[static_cast<std::size_t>(best - 1)], b = r[static_cast<std::size_t>(best)],
               c = r[static_cast<std::size_t>(best + 1)];
  if (!std::isnan(a) && !std::isnan(c)) {
    const double denom = a - 2 * b + c;
    if (denom > 1e-9) offset = std::clamp(0.5 * (a - c) / denom, -0.5, 0.5);
  }
  return first + best + offset;
}

// The first and the last set pixel of `mask` along one line: column `line` over rows [begin, end), or
// (along_row) row `line` over columns [begin, end). -1, -1 when none is set.
struct PixelSpan {
  int first = -1, last = -1;
  bool empty() const { return first < 0; }
};

PixelSpan SpanOf(const cv::Mat& mask, int line, int begin, int end, bool along_row) {
  PixelSpan span;
  for (int k = begin; k < end; ++k) {
    if (along_row ? mask.at<std::uint8_t>(line, k) : mask.at<std::uint8_t>(k, line)) {
      if (span.first < 0) span.first = k;
      span.last = k;
    }
  }
  return span;
}

PixelSpan ColumnSpan(const cv::Mat& mask, int col) { return SpanOf(mask, col, 0, mask.rows, false); }

// What the steps of SegmentMouth share: the masks (CV_8U, H x W, 1 = set) as they are built up, and the
// result.
struct MouthState {
  MouthState(const CylindricalScan& s, const MouthSegmentationOptions& o)
      : scan(s), options(o), H(s.height), W(s.width), col_lo(s.width / 4), col_hi((3 * s.width) / 4) {}
  const CylindricalScan& scan;
  const MouthSegmentationOptions& options;
  const int H, W;
  const int col_lo, col_hi;  // the frontal half (the face looks towards phi = 0, the centre column)
  cv::Mat lips_mask;         // the selected lip pieces
  cv::Mat closed_lips;       // lips_mask closed by lip_closing_px
  cv::Mat opening;           // what the lips enclose
  cv::Mat mouth_mask;        // lips, opening and the blended lipstick border (for the corners)
  MouthRegions out;
};

void CheckScanGrid(const CylindricalScan& scan) {
  const int H = scan.height, W = scan.width;
  const std::size_t n = static_cast<std::size_t>(H) * static_cast<std::size_t>(std::max(W, 0));
  if (H < 8 || W < 8 || scan.radius_mm.size() != n || scan.red.size() != n || scan.green.size() != n ||
      scan.blue.size() != n || scan.valid.size() != n) {
    throw FormatError(ScanName(scan), "grid", "at least 8 x 8 pixels with every channel filled",
                      std::to_string(H) + " x " + std::to_string(W));
  }
}

// Lipstick in the frontal half, by colour.
cv::Mat LipstickPixels(const MouthState& s) {
  const CylindricalScan& scan = s.scan;
  cv::Mat lip(s.H, s.W, CV_8U, cv::Scalar(0));
  for (int i = 0; i < s.H; ++i) {
    for (int j = s.col_lo; j < s.col_hi; ++j) {
      const std::size_t k = scan.index(i, j);
      const float r = scan.red[k];
      if (scan.valid[k] && r >= s.options.min_lip_red && scan.green[k] <= s.options.max_lip_green_ratio * r &&
          scan.blue[k] <= s.options.max_lip_blue_ratio * r) {
        lip.at<std::uint8_t>(i, j) = 1;
      }
    }
  }
  return lip;
}

// The lips: the largest lipstick piece and the pieces that belong to it; then closed by lip_closing_px.
void SelectLips(MouthState* s, const cv::Mat& lip) {
  const MouthSegmentationOptions& options = s->options;
  cv::Mat labels, stats, centroids;
  const int count = cv::connectedComponentsWithStats(lip, labels, stats, centroids, 8, CV_32S);
  int largest = 0, largest_area = 0;
  for (int c = 1; c < count; ++c) {
    if (stats.at<int>(c, cv::CC_STAT_AREA) > largest_area) {
      largest_area = stats.at<int>(c, cv::CC_STAT_AREA);
      largest = c;
    }
  }
  if (largest_area < options.min_lip_area_px) {
    throw FormatError(ScanName(s->scan), "lips",
                      "a red lipstick region of at least " + std::to_string(options.min_lip_area_px) +
                          " pixels in the frontal half (section 2.1)",
                      "largest red region of " + std::to_string(largest_area) + " pixels");
  }
  // The upper and the lower lip are separate pieces when they do not touch: keep every large piece that
  // overlaps the largest one in columns and lies within max_lip_gap_px rows of it.
  const int lt = stats.at<int>(largest, cv::CC_STAT_TOP), lh = stats.at<int>(largest, cv::CC_STAT_HEIGHT);
  const int ll = stats.at<int>(largest, cv::CC_STAT_LEFT), lw = stats.at<int>(largest, cv::CC_STAT_WIDTH);
  std::vector<char> keep(static_cast<std::size_t>(count), 0);
  for (int c = 1; c < count; ++c) {
    const int area = stats.at<int>(c, cv::CC_STAT_AREA);
    const int t = stats.at<int>(c, cv::CC_STAT_TOP), h = stats.at<int>(c, cv::CC_STAT_HEIGHT);
    const int l = stats.at<int>(c, cv::CC_STAT_LEFT), w = stats.at<int>(c, cv::CC_STAT_WIDTH);
    const int overlap = std::min(l + w, ll + lw) - std::max(l, ll);
    const int row_gap = std::max(t - (lt + lh), lt - (t + h));
    if (c == largest || (area >= options.min_lip_piece_fraction * largest_area && overlap > w / 2 &&
                         row_gap <= options.max_lip_gap_px)) {
      keep[static_cast<std::size_t>(c)] = 1;
    }
  }
  s->lips_mask = cv::Mat(s->H, s->W, CV_8U, cv::Scalar(0));
  for (int i = 0; i < s->H; ++i) {
    for (int j = 0; j < s->W; ++j) {
      if (keep[static_cast<std::size_t>(labels.at<int>(i, j))] && labels.at<int>(i, j) > 0) {
        s->lips_mask.at<std::uint8_t>(i, j) = 1;
        s->out.lips[s->scan.index(i, j)] = 1;
      }
    }
  }
  s->closed_lips = s->lips_mask.clone();
  if (options.lip_closing_px > 0) {
    const int size = 2 * options.lip_closing_px + 1;
    cv::morphologyEx(s->lips_mask, s->closed_lips, cv::MORPH_CLOSE,
                     cv::getStructuringElement(cv::MORPH_ELLIPSE, {size, size}));
  }
}

// The opening: what the lips enclose. Every pixel of a hole in the lips has lip above and below it in its
// column, and so has every pixel between parted lips that meet only at (or just short of) the corners; so
// the vertically enclosed non-lip pixels are the opening, whatever they show (teeth, tongue, pharynx,
// missing data).
void FindVerticallyEnclosed(MouthState* s) {
  cv::Mat enclosed(s->H, s->W, CV_8U, cv::Scalar(0));
  for (int j = 0; j < s->W; ++j) {
    const PixelSpan span = ColumnSpan(s->closed_lips, j);
    for (int i = span.first + 1; !span.empty() && i < span.last; ++i) {
      if (!s->closed_lips.at<std::uint8_t>(i, j)) enclosed.at<std::uint8_t>(i, j) = 1;
    }
  }
  cv::Mat labels, stats, centroids;
  cv::connectedComponentsWithStats(enclosed, labels, stats, centroids, 8, CV_32S);
  s->opening = cv::Mat(s->H, s->W, CV_8U, cv::Scalar(0));
  for (int i = 0; i < s->H; ++i) {
    for (int j = 0; j < s->W; ++j) {
      const int c = labels.at<int>(i, j);
      if (c > 0 && stats.at<int>(c, cv::CC_STAT_AREA) >= s->options.min_opening_area_px) {
        s->opening.at<std::uint8_t>(i, j) = 1;
        ++s->out.opening_area_px;
      }
    }
  }
}

// Wide open, the upper lip's lipstick ends short of the corners: the lower teeth and the dark corners of
// the opening there have lip below them only, but lip on both sides in their row. Such horizontally
// enclosed pixels join the opening where they connect to it (not elsewhere: the skin in the notch of the
// Cupid's bow is enclosed in its row too, but cut off from the opening by the upper lip).
void JoinHorizontallyEnclosed(MouthState* s) {
  if (cv::countNonZero(s->opening) == 0) return;
  cv::Mat across = s->opening.clone();
  for (int i = 0; i < s->H; ++i) {
    const PixelSpan span = SpanOf(s->closed_lips, i, s->col_lo, s->col_hi, true);
    for (int j = span.first + 1; !span.empty() && j < span.last; ++j) {
      if (!s->closed_lips.at<std::uint8_t>(i, j)) across.at<std::uint8_t>(i, j) = 1;
    }
  }
  cv::Mat labels;
  const int acount = cv::connectedComponents(across, labels, 8, CV_32S);
  std::vector<char> touches(static_cast<std::size_t>(acount), 0);
  for (int i = 0; i < s->H; ++i) {
    for (int j = 0; j < s->W; ++j) {
      if (s->opening.at<std::uint8_t>(i, j)) touches[static_cast<std::size_t>(labels.at<int>(i, j))] = 1;
    }
  }
  for (int i = 0; i < s->H; ++i) {
    for (int j = 0; j < s->W; ++j) {
      const int c = labels.at<int>(i, j);
      if (c > 0 && touches[static_cast<std::size_t>(c)] && !s->opening.at<std::uint8_t>(i, j)) {
        s->opening.at<std::uint8_t>(i, j) = 1;
        ++s->out.opening_area_px;
      }
    }
  }
}

// Missing data next to the opening is inside the mouth too (the scanner does not see into the corners of
// the opening, beyond the last lipstick pixel): grow the opening into invalid pixels by up to
// opening_growth_px.
void GrowOpeningIntoMissingData(MouthState* s) {
  for (int pass = 0; pass < s->options.opening_growth_px && cv::countNonZero(s->opening) > 0; ++pass) {
    cv::Mat grown;
    cv::dilate(s->opening, grown, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
    for (int i = 0; i < s->H; ++i) {
      for (int j = s->col_lo; j < s->col_hi; ++j) {
        if (grown.at<std::uint8_t>(i, j) && !s->opening.at<std::uint8_t>(i, j) && !s->scan.valid[s->scan.index(i, j)] &&
            !s->closed_lips.at<std::uint8_t>(i, j)) {
          s->opening.at<std::uint8_t>(i, j) = 1;
          ++s->out.opening_area_px;
        }
      }
    }
  }
}

// Closed lips (an opening below min_opening_area_px) or the opening and its border contour.
void FinishOpening(MouthState* s) {
  MouthRegions& out = s->out;
  out.closed = out.opening_area_px < std::max(1, s->options.min_opening_area_px);
  if (out.closed) {
    s->opening.setTo(0);
    out.opening_area_px = 0;
    return;
  }
  for (int i = 0; i < s->H; ++i) {
    for (int j = 0; j < s->W; ++j) out.opening[s->scan.index(i, j)] = s->opening.at<std::uint8_t>(i, j);
  }
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(s->opening.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  std::size_t best = 0;
  for (std::size_t c = 1; c < contours.size(); ++c) {
    if (cv::contourArea(contours[c]) > cv::contourArea(contours[best])) best = c;
  }
  if (!contours.empty()) {
    for (const cv::Point& p : contours[best]) out.inner_lip_contour.emplace_back(float(p.y), float(p.x));
  }
}

// The mask the corners are found on. At the very tip the lipstick blends into the skin over a pixel or
// two; there, pixels at least half lipstick (lip_border_blend) next to the lips count too. Skin tones
// differ (a ruddy skin has green/red 0.5, a pale one 0.7), so the border's green/red is placed between
// the lipstick's and this face's skin's.
void BuildCornerMask(MouthState* s) {
  const CylindricalScan& scan = s->scan;
  const MouthSegmentationOptions& options = s->options;
  cv::Mat near_lips, ring_outer;
  cv::dilate(s->lips_mask, near_lips, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
  cv::dilate(s->lips_mask, ring_outer, cv::getStructuringElement(cv::MORPH_RECT, {13, 13}));
  std::vector<double> lip_ratios, skin_ratios;
  for (int i = 0; i < s->H; ++i) {
    for (int j = s->col_lo; j < s->col_hi; ++j) {
      const std::size_t k = scan.index(i, j);
      if (!scan.valid[k] || !(scan.red[k] > 0) || s->opening.at<std::uint8_t>(i, j)) continue;
      const double ratio = scan.green[k] / scan.red[k];
      if (s->lips_mask.at<std::uint8_t>(i, j)) {
        lip_ratios.push_back(ratio);
      } else if (ring_outer.at<std::uint8_t>(i, j) && !near_lips.at<std::uint8_t>(i, j)) {
        skin_ratios.push_back(ratio);
      }
    }
  }
  const double lip_ratio = Median(lip_ratios);
  const double skin_ratio = skin_ratios.empty() ? lip_ratio : Median(skin_ratios);
  const double border_ratio =
      std::max<double>(options.max_lip_green_ratio, lip_ratio + options.lip_border_blend * (skin_ratio - lip_ratio));
  s->mouth_mask = s->lips_mask | s->opening;
  for (int i = 0; i < s->H; ++i) {
    for (int j = s->col_lo; j < s->col_hi; ++j) {
      const std::size_t k = scan.index(i, j);
      const float r = scan.red[k];
      if (near_lips.at<std::uint8_t>(i, j) && scan.valid[k] && r >= options.min_lip_red &&
          scan.green[k] <= border_ratio * r) {
        s->mouth_mask.at<std::uint8_t>(i, j) = 1;
      }
    }
  }
}

// y = a + b x, least squares.
void FitLine(const std::vector<double>& xs, const std::vector<double>& ys, double* a, double* b) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  const double m = double(xs.size());
  for (std::size_t k = 0; k < xs.size(); ++k) {
    sx += xs[k];
    sy += ys[k];
    sxx += xs[k] * xs[k];
    sxy += xs[k] * ys[k];
  }
  *b = (m * sxy - sx * sy) / (m * sxx - sx * sx);
  *a = (sy - *b * sx) / m;
}

// Mouth corners. The lips meet in a wedge at each corner: the lipstick tapers to a point, and between
// parted lips the opening ends in missing data just beyond it. The corner is the apex of that wedge: the
// upper and the lower border of lips-and-opening in the last corner_fit_columns columns, each fitted by a
// line, meet there (sub-pixel, at most 3 columns beyond the last mouth pixel: the blend of lipstick and
// skin at the tip is lost to the colour threshold).
Eigen::Vector2f MouthCorner(const MouthState& s, bool left) {
  const int step = left ? -1 : 1;
  int extreme = -1;
  for (int j = left ? s.col_hi - 1 : s.col_lo; j >= s.col_lo && j < s.col_hi; j += step) {
    if (cv::countNonZero(s.mouth_mask.col(j)) > 0) {
      extreme = j;
      break;
    }
  }
  if (extreme < 0) return Eigen::Vector2f(0, 0);
  // Columns inward from the extreme: top and bottom border (pixel edges) of the mouth there.
  std::vector<double> xs, tops, bottoms;
  for (int k = 0; k < s.options.corner_fit_columns; ++k) {
    const int j = extreme + step * k;  // inward
    if (j < 0 || j >= s.W) break;
    const PixelSpan span = ColumnSpan(s.mouth_mask, j);
    if (span.empty()) break;
    xs.push_back(j);
    tops.push_back(span.first - 0.5);
    bottoms.push_back(span.last + 0.5);
  }
  const double mid_row = 0.5 * (tops[0] + bottoms[0]);
  if (xs.size() < 3) return Eigen::Vector2f(float(mid_row), float(extreme));
  double at, bt, ab, bb;
  FitLine(xs, tops, &at, &bt);
  FitLine(xs, bottoms, &ab, &bb);
  double x = extreme;
  if (std::abs(bt - bb) > 1e-6) x = (ab - at) / (bt - bb);
  // The apex lies outward of the last column, within 3 columns; otherwise keep the last column.
  const double beyond = (extreme - x) * step;  // outward of the last column
  if (!(beyond >= 0 && beyond <= 3)) x = extreme - step * std::clamp(std::isfinite(beyond) ? beyond : 0.0, 0.0, 3.0);
  const double y = 0.5 * ((at + bt * x) + (ab + bb * x));
  return Eigen::Vector2f(float(y), float(x));
}

// The lip line at the midline, halfway between the corners in azimuth (head motion turns the face a
// little): the inner lip edges when the lips are apart, else the groove where the closed lips meet.
void FindLipLine(MouthState* s) {
  MouthRegions& out = s->out;
  const int half = s->options.midline_half_width_px;
  const int mid = static_cast<int>(std::lround(0.5 * (out.left_corner_px.y() + out.right_corner_px.y())));
  std::vector<double> upper_rows, lower_rows;
  for (int j = mid - half; j <= mid + half; ++j) {
    if (j < 0 || j >= s->W) continue;
    const PixelSpan opening = ColumnSpan(s->opening, j), lips = ColumnSpan(s->closed_lips, j);
    if (!opening.empty()) {
      upper_rows.push_back(opening.first - 0.5);
      lower_rows.push_back(opening.last + 0.5);
    } else if (!lips.empty()) {
      const double row = GrooveRow(s->scan, out.lips, j, lips.first, lips.last);
      if (!std::isnan(row)) {
        upper_rows.push_back(row);
        lower_rows.push_back(row);
      }
    }
  }
  if (upper_rows.empty()) {
    throw FormatError(ScanName(s->scan), "lip line", "lips crossing the midline between the mouth corners",
                      "no lip pixels in columns " + std::to_string(mid - half) + ".." + std::to_string(mid + half));
  }
  out.upper_lip_centre_px = Eigen::Vector2f(float(Median(upper_rows)), float(mid));
  out.lower_lip_centre_px = Eigen::Vector2f(float(Median(lower_rows)), float(mid));
  out.lip_line_centre_px = 0.5f * (out.upper_lip_centre_px + out.lower_lip_centre_px);
}

// The landmarks' 3D points. The corners lie on the skin where the lips meet: their radius comes from the
// nearest measured pixels that are not in the opening (whose radius is the inside of the mouth).
void PlaceLandmarks(const CylindricalScan& scan, MouthRegions* out) {
  std::vector<std::uint8_t> surface(out->opening.size(), 0);
  for (std::size_t k = 0; k < surface.size(); ++k) surface[k] = scan.valid[k] && !out->opening[k];
  out->left_corner_mm = ScanPointNear(scan, out->left_corner_px, surface);
  out->right_corner_mm = ScanPointNear(scan, out->right_corner_px, surface);
  out->upper_lip_centre_mm = ScanPointNear(scan, out->upper_lip_centre_px, out->lips);
  out->lower_lip_centre_mm = ScanPointNear(scan, out->lower_lip_centre_px, out->lips);
  // Between parted lips there is no surface on the lip line: its 3D point is the midpoint of the two lip
  // edges (the centre of mass of section 2.5 uses it with the corners).
  out->lip_line_centre_mm = out->closed ? ScanPointNear(scan, out->lip_line_centre_px, out->lips)
                                        : Eigen::Vector3f(0.5f * (out->upper_lip_centre_mm + out->lower_lip_centre_mm));
}

}  // namespace

void MouthSegmentationOptions::Check() const {
  const OptionChecker check("MouthSegmentationOptions");
  check.Require(min_lip_red > 0 && min_lip_red < 1, "min_lip_red", min_lip_red, "must be in (0, 1)");
  check.Require(max_lip_green_ratio > 0 && max_lip_green_ratio < 1, "max_lip_green_ratio", max_lip_green_ratio,
                "must be in (0, 1)");
  check.Require(max_lip_blue_ratio > 0 && max_lip_blue_ratio < 1, "max_lip_blue_ratio", max_lip_blue_ratio,
                "must be in (0, 1)");
  check.Require(lip_border_blend > 0 && lip_border_blend < 1, "lip_border_blend", lip_border_blend,
                "must be in (0, 1)");
  check.Require(min_lip_area_px >= 1, "min_lip_area_px", min_lip_area_px, "must be >= 1");
  check.Require(min_lip_piece_fraction >= 0 && min_lip_piece_fraction <= 1, "min_lip_piece_fraction",
                min_lip_piece_fraction, "must be in [0, 1]");
  check.Require(max_lip_gap_px >= 0, "max_lip_gap_px", max_lip_gap_px, "must be >= 0");
  check.Require(lip_closing_px >= 0 && lip_closing_px <= 5, "lip_closing_px", lip_closing_px, "must be in 0..5");
  check.Require(min_opening_area_px >= 0, "min_opening_area_px", min_opening_area_px, "must be >= 0");
  check.Require(opening_growth_px >= 0 && opening_growth_px <= 20, "opening_growth_px", opening_growth_px,
                "must be in 0..20");
  check.Require(corner_fit_columns >= 3 && corner_fit_columns <= 30, "corner_fit_columns", corner_fit_columns,
                "must be in 3..30");
  check.Require(midline_half_width_px >= 0 && midline_half_width_px <= 20, "midline_half_width_px",
                midline_half_width_px, "must be in 0..20");
}

std::string ScanName(const CylindricalScan& scan) {
  if (scan.subject_id.empty() && scan.expression_label.empty()) return "scan (unnamed)";
  return "scan " + scan.subject_id + "/" + scan.expression_label;
}

Eigen::Vector3f ScanPointNear(const CylindricalScan& scan, const Eigen::Vector2f& pixel,
                              const std::vector<std::uint8_t>& mask, int window_px) {
  // The nearest few usable pixels by distance, so that a point on a border takes the radius of the side the
  // mask names, not an average across a depth step.
  std::vector<std::pair<double, double>> near;  // (squared distance, radius)
  const int r0 = static_cast<int>(std::floor(pixel.x())), c0 = static_cast<int>(std::floor(pixel.y()));
  for (int i = r0 - window_px; i <= r0 + window_px + 1; ++i) {
    for (int j = c0 - window_px; j <= c0 + window_px + 1; ++j) {
      if (i < 0 || i >= scan.height || j < 0 || j >= scan.width) continue;
      const std::size_t idx = scan.index(i, j);
      if (!scan.valid[idx] || (!mask.empty() && !mask[idx])) continue;
      const double d2 = (i - pixel.x()) * (i - pixel.x()) + (j - pixel.y()) * (j - pixel.y());
      near.emplace_back(d2, scan.radius_mm[idx]);
    }
  }
  if (near.empty()) return Eigen::Vector3f::Constant(std::nanf(""));
  std::sort(near.begin(), near.end());
  std::vector<double> radii;
  for (std::size_t k = 0; k < near.size() && k < 5; ++k) radii.push_back(near[k].second);
  return ScanPoint(scan, pixel.x(), pixel.y(), Median(radii)).cast<float>();
}

MouthRegions SegmentMouth(const CylindricalScan& scan, const MouthSegmentationOptions& options) {
  options.Check();
  CheckScanGrid(scan);
  MouthState s(scan, options);
  const std::size_t n = static_cast<std::size_t>(s.H) * static_cast<std::size_t>(s.W);
  s.out.height = s.H;
  s.out.width = s.W;
  s.out.lips.assign(n, 0);
  s.out.opening.assign(n, 0);
  SelectLips(&s, LipstickPixels(s));
  FindVerticallyEnclosed(&s);
  JoinHorizontallyEnclosed(&s);
  GrowOpeningIntoMissingData(&s);
  FinishOpening(&s);
  BuildCornerMask(&s);
  s.out.left_corner_px = MouthCorner(s, true);
  s.out.right_corner_px = MouthCorner(s, false);
  FindLipLine(&s);
  PlaceLandmarks(scan, &s.out);
  return s.out;
}

}  // namespace mm
