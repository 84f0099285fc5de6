#include "builder/model/teeth.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "builder/core/cylinder.h"
#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/options.h"

namespace mm {

namespace {

std::string Num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

float ToSrgb(float c) {
  c = std::clamp(c, 0.0f, 1.0f);
  return c <= 0.0031308f ? 12.92f * c : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
}

}  // namespace

const char* JawName(Jaw jaw) { return jaw == Jaw::kUpper ? "upper" : "lower"; }

void TeethExtractionOptions::Check() const {
  const OptionChecker check("TeethExtractionOptions");
  check.Nested("mouth", mouth);
  check.Require(min_brightness >= 0 && min_brightness <= 1, "min_brightness", min_brightness, "must be in 0..1");
  check.Require(max_saturation >= 0 && max_saturation <= 1, "max_saturation", max_saturation, "must be in 0..1");
  check.Require(opening_px >= 0 && opening_px <= 3, "opening_px", opening_px, "must be in 0..3");
  check.Require(min_piece_fraction >= 0 && min_piece_fraction <= 1, "min_piece_fraction", min_piece_fraction,
                "must be in [0, 1]");
  check.Require(min_piece_px >= 1, "min_piece_px", min_piece_px, "must be >= 1");
  check.Require(occlusal_median_px >= 1 && occlusal_median_px <= 41 && occlusal_median_px % 2 != 0,
                "occlusal_median_px", occlusal_median_px, "must be odd, in 1..41");
  check.Require(max_radius_deviation_mm > 0, "max_radius_deviation_mm", max_radius_deviation_mm, "must be > 0");
  check.Require(max_edge_mm > 0, "max_edge_mm", max_edge_mm, "must be > 0");
  check.Require(min_teeth_px >= 1, "min_teeth_px", min_teeth_px, "must be >= 1");
}

namespace {

// Tooth colour inside the opening: white-ish enamel, bright and unsaturated; then the morphological opening.
// CV_8U, 1 at tooth pixels.
cv::Mat ToothColourMask(const CylindricalScan& scan, const MouthRegions& mouth, const TeethExtractionOptions& options) {
  const int H = scan.height, W = scan.width;
  cv::Mat tooth(H, W, CV_8U, cv::Scalar(0));
  for (int i = 0; i < H; ++i) {
    for (int j = 0; j < W; ++j) {
      const std::size_t k = scan.index(i, j);
      if (!mouth.opening[k] || !scan.valid[k]) continue;
      const float mx = std::max({scan.red[k], scan.green[k], scan.blue[k]});
      const float mn = std::min({scan.red[k], scan.green[k], scan.blue[k]});
      if (mx >= options.min_brightness && (mx - mn) <= options.max_saturation * mx) tooth.at<std::uint8_t>(i, j) = 1;
    }
  }
  if (options.opening_px > 0) {
    const int s = 2 * options.opening_px + 1;
    cv::morphologyEx(tooth, tooth, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_ELLIPSE, {s, s}));
  }
  return tooth;
}

// The occlusal line between the jaws, per column: the middle of the longest run of non-tooth pixels in the
// opening's column (the dark gap between the rows of teeth, or the dark mouth between one row of teeth and
// the other lip when only one jaw shows). Rows (may be fractional); NaN where a column has no estimate.
std::vector<double> OcclusalRowPerColumn(const CylindricalScan& scan, const MouthRegions& mouth, const cv::Mat& tooth) {
  const int H = scan.height, W = scan.width;
  std::vector<double> occlusal(static_cast<std::size_t>(W), std::nan(""));
  for (int j = 0; j < W; ++j) {
    int top = -1, bottom = -1, teeth_in_column = 0;
    for (int i = 0; i < H; ++i) {
      if (mouth.opening[scan.index(i, j)]) {
        if (top < 0) top = i;
        bottom = i;
        teeth_in_column += tooth.at<std::uint8_t>(i, j);
      }
    }
    if (top < 0 || teeth_in_column == 0) continue;
    int best_len = -1, best_start = top, run_start = -1;
    for (int i = top; i <= bottom + 1; ++i) {
      const bool gap = i <= bottom && !tooth.at<std::uint8_t>(i, j);
      if (gap && run_start < 0) run_start = i;
      if (!gap && run_start >= 0) {
        if (i - run_start > best_len) {
          best_len = i - run_start;
          best_start = run_start;
        }
        run_start = -1;
      }
    }
    // A column of teeth only: no gap in it, so no information (filled from the neighbours).
    if (best_len > 0) occlusal[static_cast<std::size_t>(j)] = best_start + 0.5 * (best_len - 1);
  }
  return occlusal;
}

// The occlusal line median-filtered along the columns (occlusal_median_px wide); columns without an
// estimate take the nearest column's. NaN everywhere only when no column had an estimate.
std::vector<double> SmoothOcclusalLine(const std::vector<double>& occlusal, const TeethExtractionOptions& options) {
  const int W = static_cast<int>(occlusal.size());
  std::vector<double> smooth(occlusal.size(), std::nan(""));
  const int half = options.occlusal_median_px / 2;
  for (int j = 0; j < W; ++j) {
    std::vector<double> window;
    for (int d = -half; d <= half; ++d) {
      const int c = j + d;
      if (c >= 0 && c < W && !std::isnan(occlusal[static_cast<std::size_t>(c)]))
        window.push_back(occlusal[static_cast<std::size_t>(c)]);
    }
    if (window.empty()) continue;
    std::nth_element(window.begin(), window.begin() + static_cast<std::ptrdiff_t>(window.size() / 2), window.end());
    smooth[static_cast<std::size_t>(j)] = window[window.size() / 2];
  }
  // Columns without an estimate take the nearest column's.
  for (int pass = 0; pass < 2; ++pass) {
    double last = std::nan("");
    for (int s = 0; s < W; ++s) {
      const int j = pass == 0 ? s : W - 1 - s;
      double& v = smooth[static_cast<std::size_t>(j)];
      if (std::isnan(v)) {
        v = last;
      } else {
        last = v;
      }
    }
  }
  return smooth;
}

// The tooth pixels on the jaw's side of the occlusal line, kept in the largest pieces: the teeth of one jaw
// form one band, cut at most by the gaps between teeth. 1 per selected scan pixel (scan.index order);
// *n_selected counts them.
std::vector<std::uint8_t> SelectJawTeeth(const CylindricalScan& scan, const cv::Mat& tooth,
                                         const std::vector<double>& occlusal, Jaw jaw,
                                         const TeethExtractionOptions& options, int* n_selected) {
  const int H = scan.height, W = scan.width;
  cv::Mat jaw_mask(H, W, CV_8U, cv::Scalar(0));
  for (int i = 0; i < H; ++i) {
    for (int j = 0; j < W; ++j) {
      const double occ = occlusal[static_cast<std::size_t>(j)];
      if (!tooth.at<std::uint8_t>(i, j) || std::isnan(occ)) continue;
      if ((jaw == Jaw::kUpper && i < occ) || (jaw == Jaw::kLower && i > occ)) jaw_mask.at<std::uint8_t>(i, j) = 1;
    }
  }
  cv::Mat labels, stats, centroids;
  const int count = cv::connectedComponentsWithStats(jaw_mask, labels, stats, centroids, 8, CV_32S);
  int largest_area = 0;
  for (int c = 1; c < count; ++c) largest_area = std::max(largest_area, stats.at<int>(c, cv::CC_STAT_AREA));
  const double min_area = std::max<double>(options.min_piece_px, options.min_piece_fraction * largest_area);
  std::vector<std::uint8_t> selected(static_cast<std::size_t>(H) * W, 0);
  *n_selected = 0;
  for (int i = 0; i < H; ++i) {
    for (int j = 0; j < W; ++j) {
      const int c = labels.at<int>(i, j);
      if (c > 0 && stats.at<int>(c, cv::CC_STAT_AREA) >= min_area) {
        selected[scan.index(i, j)] = 1;
        ++*n_selected;
      }
    }
  }
  return selected;
}

// The selected pixels without the spikes: a radius far from the median of its tooth neighbours (5 x 5).
// Measured on the teeth scan with known 4 mm spikes (tests/builder/model/teeth_test.cc): 72 of 76 go; the 4
// kept sit where the ray grazes the side of the dental arch, so that the radial error moves the point mostly
// along the surface (1.6 mm off it at worst). A local plane fit instead kept 2 but lost 3-5 % of the true
// border pixels; so did a 1 mm threshold.
std::vector<std::uint8_t> DropSpikes(const CylindricalScan& scan, const std::vector<std::uint8_t>& selected,
                                     const TeethExtractionOptions& options) {
  const int H = scan.height, W = scan.width;
  std::vector<std::uint8_t> keep = selected;
  for (int i = 0; i < H; ++i) {
    for (int j = 0; j < W; ++j) {
      const std::size_t k = scan.index(i, j);
      if (!selected[k]) continue;
      std::vector<float> around;
      for (int di = -2; di <= 2; ++di) {
        for (int dj = -2; dj <= 2; ++dj) {
          const int a = i + di, b = j + dj;
          if (a >= 0 && a < H && b >= 0 && b < W && selected[scan.index(a, b)])
            around.push_back(scan.radius_mm[scan.index(a, b)]);
        }
      }
      std::nth_element(around.begin(), around.begin() + static_cast<std::ptrdiff_t>(around.size() / 2), around.end());
      if (std::abs(scan.radius_mm[k] - around[around.size() / 2]) > options.max_radius_deviation_mm) keep[k] = 0;
    }
  }
  return keep;
}

// Triangles on the scan grid over the kept pixels, with their vertices numbered in the order first used.
struct GridTriangulation {
  std::vector<int> vertex_of;           // per scan pixel (scan.index order): vertex index, -1 when none
  std::vector<Eigen::Vector3f> points;  // per vertex: the scan point, the scan's frame, mm
  std::vector<Eigen::Vector3i> triangles;
};

// Two triangles per 2 x 2 block of kept pixels, one where a corner is missing; triangles with an edge longer
// than max_edge_mm are dropped. Rows run down and columns towards +x, so (i, j), (i + 1, j), (i, j + 1) is
// counter-clockwise seen from the front.
GridTriangulation TriangulateOnScanGrid(const CylindricalScan& scan, const std::vector<std::uint8_t>& keep,
                                        const TeethExtractionOptions& options) {
  const int H = scan.height, W = scan.width;
  GridTriangulation grid;
  grid.vertex_of.assign(keep.size(), -1);
  std::vector<int>& vertex_of = grid.vertex_of;
  std::vector<Eigen::Vector3f>& points = grid.points;
  auto point = [&](int i, int j) -> Eigen::Vector3f {
    return ScanPoint(scan, i, j, scan.radius_mm[scan.index(i, j)]).cast<float>();
  };
  std::vector<Eigen::Vector3i>& tris = grid.triangles;
  auto vertex = [&](int i, int j) {
    int& v = vertex_of[scan.index(i, j)];
    if (v < 0) {
      v = static_cast<int>(points.size());
      points.push_back(point(i, j));
    }
    return v;
  };
  const float max_edge2 = options.max_edge_mm * options.max_edge_mm;
  auto add = [&](int ai, int aj, int bi, int bj, int ci, int cj) {
    const Eigen::Vector3f a = point(ai, aj), b = point(bi, bj), c = point(ci, cj);
    if ((a - b).squaredNorm() > max_edge2 || (b - c).squaredNorm() > max_edge2 || (c - a).squaredNorm() > max_edge2)
      return;
    tris.emplace_back(vertex(ai, aj), vertex(bi, bj), vertex(ci, cj));
  };
  for (int i = 0; i + 1 < H; ++i) {
    for (int j = 0; j + 1 < W; ++j) {
      const bool a = keep[scan.index(i, j)], b = keep[scan.index(i + 1, j)], c = keep[scan.index(i, j + 1)],
                 d = keep[scan.index(i + 1, j + 1)];
      const int n_corners = a + b + c + d;
      if (n_corners < 3) continue;
      if (n_corners == 4) {
        add(i, j, i + 1, j, i, j + 1);
        add(i + 1, j, i + 1, j + 1, i, j + 1);
      } else if (!a) {
        add(i + 1, j, i + 1, j + 1, i, j + 1);
      } else if (!b) {
        add(i, j, i + 1, j + 1, i, j + 1);
      } else if (!c) {
        add(i, j, i + 1, j, i + 1, j + 1);
      } else {
        add(i, j, i + 1, j, i, j + 1);
      }
    }
  }
  return grid;
}

// The mesh from the triangulation: positions, the scan's colours and pixels per vertex.
TeethMesh TeethMeshFromGrid(const CylindricalScan& scan, const GridTriangulation& grid, int n_selected) {
  const int H = scan.height, W = scan.width;
  TeethMesh mesh;
  mesh.pixels_selected = n_selected;
  const int nv = static_cast<int>(grid.points.size());
  mesh.points_mm.resize(3, nv);
  mesh.color.resize(3, nv);
  mesh.scan_pixel.resize(2, nv);
  for (int i = 0; i < H; ++i) {
    for (int j = 0; j < W; ++j) {
      const std::size_t k = scan.index(i, j);
      const int v = grid.vertex_of[k];
      if (v < 0) continue;
      mesh.points_mm.col(v) = grid.points[static_cast<std::size_t>(v)];
      mesh.color.col(v) = Eigen::Vector3f(scan.red[k], scan.green[k], scan.blue[k]);
      mesh.scan_pixel.col(v) = Eigen::Vector2f(float(i), float(j));
    }
  }
  mesh.triangles.resize(3, static_cast<Eigen::Index>(grid.triangles.size()));
  for (std::size_t t = 0; t < grid.triangles.size(); ++t) {
    mesh.triangles.col(static_cast<Eigen::Index>(t)) = grid.triangles[t];
  }
  return mesh;
}

}  // namespace

TeethMesh ExtractTeeth(const CylindricalScan& scan, Jaw jaw, const TeethExtractionOptions& options) {
  options.Check();
  const MouthRegions mouth = SegmentMouth(scan, options.mouth);
  const std::string item = std::string("teeth of the ") + JawName(jaw) + " jaw";
  const std::string expected =
      "at least " + std::to_string(options.min_teeth_px) + " bright, low-saturation pixels inside the mouth opening";
  if (mouth.closed) throw FormatError(ScanName(scan), item, expected, "closed lips (no mouth opening)");
  const cv::Mat tooth = ToothColourMask(scan, mouth, options);
  const std::vector<double> occlusal = SmoothOcclusalLine(OcclusalRowPerColumn(scan, mouth, tooth), options);
  int n_selected = 0;
  const std::vector<std::uint8_t> selected = SelectJawTeeth(scan, tooth, occlusal, jaw, options, &n_selected);
  if (n_selected < options.min_teeth_px) {
    throw FormatError(ScanName(scan), item, expected, std::to_string(n_selected) + " such pixels");
  }
  const GridTriangulation grid = TriangulateOnScanGrid(scan, DropSpikes(scan, selected, options), options);
  if (static_cast<int>(grid.points.size()) < options.min_teeth_px) {
    throw FormatError(ScanName(scan), item, expected,
                      std::to_string(grid.points.size()) + " pixels left in triangles after removing spikes");
  }
  return TeethMeshFromGrid(scan, grid, n_selected);
}

cv::Mat RenderMouthPreview(const CylindricalScan& scan, const MouthRegions& mouth,
                           const std::vector<std::pair<Jaw, const TeethMesh*>>& teeth,
                           const MouthPreviewOptions& options) {
  if (options.scale < 1 || options.scale > 16)
    throw OptionsError("MouthPreviewOptions: scale = " + Num(options.scale) + ": must be in 1..16");
  if (options.margin_px < 0 || options.margin_px > 100) {
    throw OptionsError("MouthPreviewOptions: margin_px = " + Num(options.margin_px) + ": must be in 0..100");
  }
  const int H = scan.height, W = scan.width;
  int r0 = H, r1 = -1, c0 = W, c1 = -1;
  for (int i = 0; i < H; ++i) {
    for (int j = 0; j < W; ++j) {
      if (mouth.lips[mouth.index(i, j)] || mouth.opening[mouth.index(i, j)]) {
        r0 = std::min(r0, i), r1 = std::max(r1, i), c0 = std::min(c0, j), c1 = std::max(c1, j);
      }
    }
  }
  if (r1 < 0) r0 = H / 2, r1 = H / 2, c0 = W / 2, c1 = W / 2;
  r0 = std::max(0, r0 - options.margin_px), r1 = std::min(H - 1, r1 + options.margin_px);
  c0 = std::max(0, c0 - options.margin_px), c1 = std::min(W - 1, c1 + options.margin_px);
  const int S = options.scale;
  cv::Mat crop(r1 - r0 + 1, c1 - c0 + 1, CV_8UC3);
  cv::Mat lips(crop.size(), CV_8U), opening(crop.size(), CV_8U);
  for (int i = r0; i <= r1; ++i) {
    for (int j = c0; j <= c1; ++j) {
      const std::size_t k = scan.index(i, j);
      cv::Vec3b c(80, 20, 60);  // missing data: dark violet
      if (scan.valid[k]) {
        c = cv::Vec3b(cv::saturate_cast<uchar>(255 * ToSrgb(scan.blue[k])),
                      cv::saturate_cast<uchar>(255 * ToSrgb(scan.green[k])),
                      cv::saturate_cast<uchar>(255 * ToSrgb(scan.red[k])));
      }
      crop.at<cv::Vec3b>(i - r0, j - c0) = c;
      lips.at<std::uint8_t>(i - r0, j - c0) = mouth.lips[k] ? 255 : 0;
      opening.at<std::uint8_t>(i - r0, j - c0) = mouth.opening[k] ? 255 : 0;
    }
  }
  cv::Mat image;
  cv::resize(crop, image, cv::Size(), S, S, cv::INTER_NEAREST);
  // Pixel (row, col) of the scan -> the centre of its enlarged cell.
  auto at = [&](float row, float col) {
    return cv::Point(int(std::lround((col - c0 + 0.5f) * S)), int(std::lround((row - r0 + 0.5f) * S)));
  };
  for (const auto& [jaw, mesh] : teeth) {
    if (!mesh) continue;
    const cv::Scalar colour = jaw == Jaw::kUpper ? cv::Scalar(255, 120, 0) : cv::Scalar(200, 0, 220);
    for (Eigen::Index t = 0; t < mesh->triangles.cols(); ++t) {
      std::vector<cv::Point> poly;
      for (int c = 0; c < 3; ++c) {
        const Eigen::Vector2f p = mesh->scan_pixel.col(mesh->triangles(c, t));
        poly.push_back(at(p.x(), p.y()));
      }
      cv::polylines(image, poly, true, colour, 1, cv::LINE_AA);
    }
  }
  auto outline = [&](const cv::Mat& mask, const cv::Scalar& colour) {
    cv::Mat big;
    cv::resize(mask, big, cv::Size(), S, S, cv::INTER_NEAREST);
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(big, contours, cv::RETR_LIST, cv::CHAIN_APPROX_SIMPLE);
    cv::drawContours(image, contours, -1, colour, std::max(1, S / 3), cv::LINE_AA);
  };
  outline(lips, cv::Scalar(0, 230, 255));
  outline(opening, cv::Scalar(255, 255, 0));
  auto cross = [&](const Eigen::Vector2f& p, int size, const cv::Scalar& colour) {
    const cv::Point c = at(p.x(), p.y());
    cv::line(image, c - cv::Point(size, 0), c + cv::Point(size, 0), colour, 2, cv::LINE_AA);
    cv::line(image, c - cv::Point(0, size), c + cv::Point(0, size), colour, 2, cv::LINE_AA);
  };
  const cv::Scalar green(40, 220, 40);
  cross(mouth.left_corner_px, 3 * S, green);
  cross(mouth.right_corner_px, 3 * S, green);
  cross(mouth.lip_line_centre_px, 3 * S, green);
  if (!mouth.closed) {
    cross(mouth.upper_lip_centre_px, S, green);
    cross(mouth.lower_lip_centre_px, S, green);
  }
  for (const Eigen::Vector2f& p : options.extra_marks_px)
    cv::circle(image, at(p.x(), p.y()), S, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  return image;
}

void WriteMouthPreview(const std::string& png_path, const CylindricalScan& scan, const MouthRegions& mouth,
                       const std::vector<std::pair<Jaw, const TeethMesh*>>& teeth, const MouthPreviewOptions& options) {
  const cv::Mat image = RenderMouthPreview(scan, mouth, teeth, options);
  std::vector<uchar> bytes;
  if (!cv::imencode(".png", image, bytes, {cv::IMWRITE_PNG_COMPRESSION, 9})) {
    throw FormatError(png_path, "PNG", "an encodable image", "OpenCV could not encode it");
  }
  WriteFileAtomically(png_path, std::string(bytes.begin(), bytes.end()));
}

}  // namespace mm
