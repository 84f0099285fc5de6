#include "builder/model/mouth.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "builder/core/cylinder.h"
#include "formats/error.h"

namespace mm {

namespace {

bool Fail(std::string* error, const std::string& message) {
  if (error) *error = message;
  return false;
}

template <typename T>
std::string Field(const char* name, T value, const char* rule) {
  std::string v;
  if constexpr (std::is_floating_point_v<T>) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%g", static_cast<double>(value));
    v = buf;
  } else {
    v = std::to_string(value);
  }
  return std::string(name) + " = " + v + ": " + rule;
}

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

}  // namespace

bool MouthSegmentationOptions::Check(std::string* error) const {
  if (!(min_lip_red > 0 && min_lip_red < 1)) return Fail(error, Field("min_lip_red", min_lip_red, "must be in (0, 1)"));
  if (!(max_lip_green_ratio > 0 && max_lip_green_ratio < 1)) {
    return Fail(error, Field("max_lip_green_ratio", max_lip_green_ratio, "must be in (0, 1)"));
  }
  if (!(max_lip_blue_ratio > 0 && max_lip_blue_ratio < 1)) {
    return Fail(error, Field("max_lip_blue_ratio", max_lip_blue_ratio, "must be in (0, 1)"));
  }
  if (!(lip_border_blend > 0 && lip_border_blend < 1)) {
    return Fail(error, Field("lip_border_blend", lip_border_blend, "must be in (0, 1)"));
  }
  if (min_lip_area_px < 1) return Fail(error, Field("min_lip_area_px", min_lip_area_px, "must be >= 1"));
  if (!(min_lip_piece_fraction >= 0 && min_lip_piece_fraction <= 1)) {
    return Fail(error, Field("min_lip_piece_fraction", min_lip_piece_fraction, "must be in [0, 1]"));
  }
  if (max_lip_gap_px < 0) return Fail(error, Field("max_lip_gap_px", max_lip_gap_px, "must be >= 0"));
  if (lip_closing_px < 0 || lip_closing_px > 5) return Fail(error, Field("lip_closing_px", lip_closing_px, "must be in 0..5"));
  if (min_opening_area_px < 0) return Fail(error, Field("min_opening_area_px", min_opening_area_px, "must be >= 0"));
  if (opening_growth_px < 0 || opening_growth_px > 20) {
    return Fail(error, Field("opening_growth_px", opening_growth_px, "must be in 0..20"));
  }
  if (corner_fit_columns < 3 || corner_fit_columns > 30) {
    return Fail(error, Field("corner_fit_columns", corner_fit_columns, "must be in 3..30"));
  }
  if (midline_half_width_px < 0 || midline_half_width_px > 20) {
    return Fail(error, Field("midline_half_width_px", midline_half_width_px, "must be in 0..20"));
  }
  return true;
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
  std::string error;
  if (!options.Check(&error)) throw OptionsError("MouthSegmentationOptions: " + error);
  const int H = scan.height, W = scan.width;
  const std::size_t n = static_cast<std::size_t>(H) * static_cast<std::size_t>(std::max(W, 0));
  if (H < 8 || W < 8 || scan.radius_mm.size() != n || scan.red.size() != n || scan.green.size() != n ||
      scan.blue.size() != n || scan.valid.size() != n) {
    throw FormatError(ScanName(scan), "grid", "at least 8 x 8 pixels with every channel filled",
                      std::to_string(H) + " x " + std::to_string(W));
  }
  MouthRegions out;
  out.height = H;
  out.width = W;
  out.lips.assign(n, 0);
  out.opening.assign(n, 0);

  // Lipstick in the frontal half (the face looks towards phi = 0, the centre column).
  const int col_lo = W / 4, col_hi = (3 * W) / 4;
  cv::Mat lip(H, W, CV_8U, cv::Scalar(0));
  for (int i = 0; i < H; ++i) {
    for (int j = col_lo; j < col_hi; ++j) {
      const std::size_t k = scan.index(i, j);
      const float r = scan.red[k];
      if (scan.valid[k] && r >= options.min_lip_red && scan.green[k] <= options.max_lip_green_ratio * r &&
          scan.blue[k] <= options.max_lip_blue_ratio * r) {
        lip.at<std::uint8_t>(i, j) = 1;
      }
    }
  }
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
    throw FormatError(ScanName(scan), "lips",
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
  cv::Mat lips_mask(H, W, CV_8U, cv::Scalar(0));
  for (int i = 0; i < H; ++i) {
    for (int j = 0; j < W; ++j) {
      if (keep[static_cast<std::size_t>(labels.at<int>(i, j))] && labels.at<int>(i, j) > 0) {
        lips_mask.at<std::uint8_t>(i, j) = 1;
        out.lips[scan.index(i, j)] = 1;
      }
    }
  }
  cv::Mat closed_lips = lips_mask.clone();
  if (options.lip_closing_px > 0) {
    const int s = 2 * options.lip_closing_px + 1;
    cv::morphologyEx(lips_mask, closed_lips, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_ELLIPSE, {s, s}));
  }

  // The opening: what the lips enclose. Every pixel of a hole in the lips has lip above and below it in its
  // column, and so has every pixel between parted lips that meet only at (or just short of) the corners; so
  // the vertically enclosed non-lip pixels are the opening, whatever they show (teeth, tongue, pharynx,
  // missing data).
  cv::Mat enclosed(H, W, CV_8U, cv::Scalar(0));
  for (int j = 0; j < W; ++j) {
    int first = -1, last = -1;
    for (int i = 0; i < H; ++i) {
      if (closed_lips.at<std::uint8_t>(i, j)) {
        if (first < 0) first = i;
        last = i;
      }
    }
    for (int i = first + 1; first >= 0 && i < last; ++i) {
      if (!closed_lips.at<std::uint8_t>(i, j)) enclosed.at<std::uint8_t>(i, j) = 1;
    }
  }
  const int ocount = cv::connectedComponentsWithStats(enclosed, labels, stats, centroids, 8, CV_32S);
  cv::Mat opening(H, W, CV_8U, cv::Scalar(0));
  for (int i = 0; i < H; ++i) {
    for (int j = 0; j < W; ++j) {
      const int c = labels.at<int>(i, j);
      if (c > 0 && stats.at<int>(c, cv::CC_STAT_AREA) >= options.min_opening_area_px) {
        opening.at<std::uint8_t>(i, j) = 1;
        ++out.opening_area_px;
      }
    }
  }
  (void)ocount;
  // Wide open, the upper lip's lipstick ends short of the corners: the lower teeth and the dark corners of
  // the opening there have lip below them only, but lip on both sides in their row. Such horizontally
  // enclosed pixels join the opening where they connect to it (not elsewhere: the skin in the notch of the
  // Cupid's bow is enclosed in its row too, but cut off from the opening by the upper lip).
  if (cv::countNonZero(opening) > 0) {
    cv::Mat across = opening.clone();
    for (int i = 0; i < H; ++i) {
      int first = -1, last = -1;
      for (int j = col_lo; j < col_hi; ++j) {
        if (closed_lips.at<std::uint8_t>(i, j)) {
          if (first < 0) first = j;
          last = j;
        }
      }
      for (int j = first + 1; first >= 0 && j < last; ++j) {
        if (!closed_lips.at<std::uint8_t>(i, j)) across.at<std::uint8_t>(i, j) = 1;
      }
    }
    const int acount = cv::connectedComponents(across, labels, 8, CV_32S);
    std::vector<char> touches(static_cast<std::size_t>(acount), 0);
    for (int i = 0; i < H; ++i) {
      for (int j = 0; j < W; ++j) {
        if (opening.at<std::uint8_t>(i, j)) touches[static_cast<std::size_t>(labels.at<int>(i, j))] = 1;
      }
    }
    for (int i = 0; i < H; ++i) {
      for (int j = 0; j < W; ++j) {
        const int c = labels.at<int>(i, j);
        if (c > 0 && touches[static_cast<std::size_t>(c)] && !opening.at<std::uint8_t>(i, j)) {
          opening.at<std::uint8_t>(i, j) = 1;
          ++out.opening_area_px;
        }
      }
    }
  }
  // Missing data next to the opening is inside the mouth too (the scanner does not see into the corners of
  // the opening, beyond the last lipstick pixel): grow the opening into invalid pixels by up to
  // opening_growth_px.
  for (int pass = 0; pass < options.opening_growth_px && cv::countNonZero(opening) > 0; ++pass) {
    cv::Mat grown;
    cv::dilate(opening, grown, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
    for (int i = 0; i < H; ++i) {
      for (int j = col_lo; j < col_hi; ++j) {
        if (grown.at<std::uint8_t>(i, j) && !opening.at<std::uint8_t>(i, j) && !scan.valid[scan.index(i, j)] &&
            !closed_lips.at<std::uint8_t>(i, j)) {
          opening.at<std::uint8_t>(i, j) = 1;
          ++out.opening_area_px;
        }
      }
    }
  }
  out.closed = out.opening_area_px < std::max(1, options.min_opening_area_px);
  if (out.closed) {
    opening.setTo(0);
    out.opening_area_px = 0;
  } else {
    for (int i = 0; i < H; ++i) {
      for (int j = 0; j < W; ++j) out.opening[scan.index(i, j)] = opening.at<std::uint8_t>(i, j);
    }
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(opening.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
    std::size_t best = 0;
    for (std::size_t c = 1; c < contours.size(); ++c) {
      if (cv::contourArea(contours[c]) > cv::contourArea(contours[best])) best = c;
    }
    if (!contours.empty()) {
      for (const cv::Point& p : contours[best]) out.inner_lip_contour.emplace_back(float(p.y), float(p.x));
    }
  }

  // Mouth corners. The lips meet in a wedge at each corner: the lipstick tapers to a point, and between
  // parted lips the opening ends in missing data just beyond it. The corner is the apex of that wedge: the
  // upper and the lower border of lips-and-opening in the last corner_fit_columns columns, each fitted by a
  // line, meet there (sub-pixel, at most 3 columns beyond the last mouth pixel: the blend of lipstick and
  // skin at the tip is lost to the colour threshold).
  // At the very tip the lipstick blends into the skin over a pixel or two; there, pixels at least half
  // lipstick (lip_border_blend) next to the lips count too. Skin tones differ (a ruddy skin has green/red
  // 0.5, a pale one 0.7), so the border's green/red is placed between the lipstick's and this face's skin's.
  cv::Mat near_lips, ring_outer;
  cv::dilate(lips_mask, near_lips, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
  cv::dilate(lips_mask, ring_outer, cv::getStructuringElement(cv::MORPH_RECT, {13, 13}));
  std::vector<double> lip_ratios, skin_ratios;
  for (int i = 0; i < H; ++i) {
    for (int j = col_lo; j < col_hi; ++j) {
      const std::size_t k = scan.index(i, j);
      if (!scan.valid[k] || !(scan.red[k] > 0) || opening.at<std::uint8_t>(i, j)) continue;
      const double ratio = scan.green[k] / scan.red[k];
      if (lips_mask.at<std::uint8_t>(i, j)) {
        lip_ratios.push_back(ratio);
      } else if (ring_outer.at<std::uint8_t>(i, j) && !near_lips.at<std::uint8_t>(i, j)) {
        skin_ratios.push_back(ratio);
      }
    }
  }
  const double lip_ratio = Median(lip_ratios);
  const double skin_ratio = skin_ratios.empty() ? lip_ratio : Median(skin_ratios);
  const double border_ratio = std::max<double>(options.max_lip_green_ratio,
                                               lip_ratio + options.lip_border_blend * (skin_ratio - lip_ratio));
  cv::Mat mouth_mask = lips_mask | opening;
  for (int i = 0; i < H; ++i) {
    for (int j = col_lo; j < col_hi; ++j) {
      const std::size_t k = scan.index(i, j);
      const float r = scan.red[k];
      if (near_lips.at<std::uint8_t>(i, j) && scan.valid[k] && r >= options.min_lip_red &&
          scan.green[k] <= border_ratio * r) {
        mouth_mask.at<std::uint8_t>(i, j) = 1;
      }
    }
  }
  auto corner = [&](bool left) {
    const int step = left ? -1 : 1;
    int extreme = -1;
    for (int j = left ? col_hi - 1 : col_lo; j >= col_lo && j < col_hi; j += step) {
      if (cv::countNonZero(mouth_mask.col(j)) > 0) {
        extreme = j;
        break;
      }
    }
    if (extreme < 0) return Eigen::Vector2f(0, 0);
    // Columns inward from the extreme: top and bottom border (pixel edges) of the mouth there.
    std::vector<double> xs, tops, bottoms;
    for (int k = 0; k < options.corner_fit_columns; ++k) {
      const int j = extreme + step * k;  // inward
      if (j < 0 || j >= W) break;
      int first = -1, last = -1;
      for (int i = 0; i < H; ++i) {
        if (mouth_mask.at<std::uint8_t>(i, j)) {
          if (first < 0) first = i;
          last = i;
        }
      }
      if (first < 0) break;
      xs.push_back(j);
      tops.push_back(first - 0.5);
      bottoms.push_back(last + 0.5);
    }
    const double mid_row = 0.5 * (tops[0] + bottoms[0]);
    if (xs.size() < 3) return Eigen::Vector2f(float(mid_row), float(extreme));
    auto fit = [&](const std::vector<double>& ys, double* a, double* b) {  // y = a + b x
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
    };
    double at, bt, ab, bb;
    fit(tops, &at, &bt);
    fit(bottoms, &ab, &bb);
    double x = extreme;
    if (std::abs(bt - bb) > 1e-6) x = (ab - at) / (bt - bb);
    // The apex lies outward of the last column, within 3 columns; otherwise keep the last column.
    const double beyond = (extreme - x) * step;  // outward of the last column
    if (!(beyond >= 0 && beyond <= 3)) x = extreme - step * std::clamp(std::isfinite(beyond) ? beyond : 0.0, 0.0, 3.0);
    const double y = 0.5 * ((at + bt * x) + (ab + bb * x));
    return Eigen::Vector2f(float(y), float(x));
  };
  out.left_corner_px = corner(true);
  out.right_corner_px = corner(false);

  // The lip line at the midline, halfway between the corners in azimuth (head motion turns the face a
  // little): the inner lip edges when the lips are apart, else the groove where the closed lips meet.
  const int mid = static_cast<int>(std::lround(0.5 * (out.left_corner_px.y() + out.right_corner_px.y())));
  std::vector<double> upper_rows, lower_rows;
  for (int j = mid - options.midline_half_width_px; j <= mid + options.midline_half_width_px; ++j) {
    if (j < 0 || j >= W) continue;
    int ofirst = -1, olast = -1, lfirst = -1, llast = -1;
    for (int i = 0; i < H; ++i) {
      if (opening.at<std::uint8_t>(i, j)) {
        if (ofirst < 0) ofirst = i;
        olast = i;
      }
      if (closed_lips.at<std::uint8_t>(i, j)) {
        if (lfirst < 0) lfirst = i;
        llast = i;
      }
    }
    if (ofirst >= 0) {
      upper_rows.push_back(ofirst - 0.5);
      lower_rows.push_back(olast + 0.5);
    } else if (lfirst >= 0) {
      const double row = GrooveRow(scan, out.lips, j, lfirst, llast);
      if (!std::isnan(row)) {
        upper_rows.push_back(row);
        lower_rows.push_back(row);
      }
    }
  }
  if (upper_rows.empty()) {
    throw FormatError(ScanName(scan), "lip line", "lips crossing the midline between the mouth corners",
                      "no lip pixels in columns " + std::to_string(mid - options.midline_half_width_px) + ".." +
                          std::to_string(mid + options.midline_half_width_px));
  }
  out.upper_lip_centre_px = Eigen::Vector2f(float(Median(upper_rows)), float(mid));
  out.lower_lip_centre_px = Eigen::Vector2f(float(Median(lower_rows)), float(mid));
  out.lip_line_centre_px = 0.5f * (out.upper_lip_centre_px + out.lower_lip_centre_px);

  // The corners lie on the skin where the lips meet: their radius comes from the nearest measured pixels
  // that are not in the opening (whose radius is the inside of the mouth).
  std::vector<std::uint8_t> surface(n, 0);
  for (std::size_t k = 0; k < n; ++k) surface[k] = scan.valid[k] && !out.opening[k];
  out.left_corner_mm = ScanPointNear(scan, out.left_corner_px, surface);
  out.right_corner_mm = ScanPointNear(scan, out.right_corner_px, surface);
  out.upper_lip_centre_mm = ScanPointNear(scan, out.upper_lip_centre_px, out.lips);
  out.lower_lip_centre_mm = ScanPointNear(scan, out.lower_lip_centre_px, out.lips);
  // Between parted lips there is no surface on the lip line: its 3D point is the midpoint of the two lip
  // edges (the centre of mass of section 2.5 uses it with the corners).
  out.lip_line_centre_mm = out.closed ? ScanPointNear(scan, out.lip_line_centre_px, out.lips)
                                      : Eigen::Vector3f(0.5f * (out.upper_lip_centre_mm + out.lower_lip_centre_mm));
  return out;
}

}  // namespace mm
