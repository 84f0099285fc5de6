#include "builder/core/scan_preview.h"

#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "builder/core/cylinder.h"
#include "formats/error.h"
#include "formats/image_io.h"

namespace mm {

namespace {

unsigned char ToSrgb8(double linear) {
  linear = std::clamp(linear, 0.0, 1.0);
  const double s = linear <= 0.0031308 ? 12.92 * linear : 1.055 * std::pow(linear, 1.0 / 2.4) - 0.055;
  return static_cast<unsigned char>(std::lround(255.0 * s));
}

const cv::Vec3b kMissing(70, 30, 50);

// Position of pixel (i, j) in the scanner frame.
Eigen::Vector3d PixelPoint(const CylindricalScan& s, int i, int j) {
  return ScanPoint(s, i, j, s.radius_mm[s.index(i, j)]);
}

// Normal from the neighbouring valid pixels (central differences where possible).
bool PixelNormal(const CylindricalScan& s, int i, int j, Eigen::Vector3d* n) {
  auto ok = [&](int a, int b) { return a >= 0 && a < s.height && s.valid[s.index(a, (b + s.width) % s.width)] != 0; };
  if (!ok(i, j)) return false;
  const int ju = (j + 1) % s.width, jd = (j - 1 + s.width) % s.width;
  const Eigen::Vector3d c = PixelPoint(s, i, j);
  const Eigen::Vector3d right = ok(i, ju) ? PixelPoint(s, i, ju) : c;
  const Eigen::Vector3d left = ok(i, jd) ? PixelPoint(s, i, jd) : c;
  const Eigen::Vector3d up = ok(i - 1, j) ? PixelPoint(s, i - 1, j) : c;
  const Eigen::Vector3d down = ok(i + 1, j) ? PixelPoint(s, i + 1, j) : c;
  const Eigen::Vector3d dx = right - left, dy = up - down;
  if (dx.squaredNorm() < 1e-12 || dy.squaredNorm() < 1e-12) return false;
  *n = dx.cross(dy).normalized();
  return true;
}

}  // namespace

cv::Mat RenderUnwrapped(const CylindricalScan& scan) {
  cv::Mat out(scan.height, 2 * scan.width, CV_8UC3, cv::Scalar(kMissing[0], kMissing[1], kMissing[2]));
  const CylinderGrid grid = CylinderGrid::Of(scan);
  for (int i = 0; i < scan.height; ++i) {
    for (int j = 0; j < scan.width; ++j) {
      const std::size_t idx = scan.index(i, j);
      if (!scan.valid[idx]) continue;
      Eigen::Vector3d n;
      if (PixelNormal(scan, i, j, &n)) {
        // Light fixed in the local cylinder frame (radial, up, tangential), so relief reads the same all round.
        const double phi = grid.AzimuthOfColumn(j);
        const Eigen::Vector3d radial(std::sin(phi), 0, std::cos(phi)), tangent(std::cos(phi), 0, -std::sin(phi));
        const Eigen::Vector3d light = (0.8 * radial + 0.45 * Eigen::Vector3d::UnitY() - 0.35 * tangent).normalized();
        const double shade = 0.12 + 0.88 * std::max(0.0, n.dot(light));
        const unsigned char g = ToSrgb8(0.75 * shade);
        out.at<cv::Vec3b>(i, j) = cv::Vec3b(g, g, g);
      }
      out.at<cv::Vec3b>(i, scan.width + j) =
          cv::Vec3b(ToSrgb8(scan.blue[idx]), ToSrgb8(scan.green[idx]), ToSrgb8(scan.red[idx]));
    }
  }
  return out;
}

cv::Mat RenderFrontal(const CylindricalScan& scan, bool relief, const FrontalView& view) {
  const double ppm = view.pixels_per_mm;
  const int w = static_cast<int>(std::lround(2 * view.half_width_mm * ppm));
  const int h = static_cast<int>(std::lround((view.y_max_mm - view.y_min_mm) * ppm));
  cv::Mat out(h, w, CV_8UC3, cv::Scalar(kMissing[0], kMissing[1], kMissing[2]));
  cv::Mat depth(h, w, CV_64F, cv::Scalar(-1e9));
  const Eigen::Vector3d light = Eigen::Vector3d(-0.35, 0.45, 0.82).normalized();
  auto project = [&](const Eigen::Vector3d& p) {
    return Eigen::Vector3d((p.x() + view.half_width_mm) * ppm, (view.y_max_mm - p.y()) * ppm, p.z());
  };
  // Each grid cell with four valid corners becomes two triangles, shaded per vertex (Gouraud).
  std::vector<Eigen::Vector3d> shade(static_cast<std::size_t>(scan.height) * scan.width);
  std::vector<Eigen::Vector3d> proj(shade.size());
  std::vector<std::uint8_t> usable(shade.size(), 0);
  for (int i = 0; i < scan.height; ++i) {
    for (int j = 0; j < scan.width; ++j) {
      const std::size_t idx = scan.index(i, j);
      Eigen::Vector3d n;
      if (!scan.valid[idx] || !PixelNormal(scan, i, j, &n)) continue;
      const Eigen::Vector3d p = PixelPoint(scan, i, j);
      if (p.z() < -20) continue;  // back of the head: not in a frontal view
      usable[idx] = 1;
      proj[idx] = project(p);
      const double lambert = std::max(0.0, n.dot(light));
      if (relief) {
        const double g = 0.1 + 0.8 * lambert + 0.1 * std::pow(std::max(0.0, n.z()), 8);
        shade[idx] = Eigen::Vector3d(g, g, g) * 0.8;
      } else {
        // Diffuse light plus a faint sheen, so that the colour view also reads as a 3D surface.
        const Eigen::Vector3d half_vector = (light + Eigen::Vector3d::UnitZ()).normalized();
        const double sheen = 0.06 * std::pow(std::max(0.0, n.dot(half_vector)), 24);
        const double l = 0.32 + 0.85 * lambert;
        shade[idx] =
            Eigen::Vector3d(scan.red[idx], scan.green[idx], scan.blue[idx]) * l + Eigen::Vector3d::Constant(sheen);
      }
    }
  }
  auto raster = [&](std::size_t a, std::size_t b, std::size_t c) {
    const Eigen::Vector3d &pa = proj[a], &pb = proj[b], &pc = proj[c];
    const double area = (pb.x() - pa.x()) * (pc.y() - pa.y()) - (pc.x() - pa.x()) * (pb.y() - pa.y());
    if (std::abs(area) < 1e-9) return;
    // Long edges are holes bridged wrongly (cells spanning a depth jump): skip them.
    const double max_edge = 6.0 * ppm;
    if ((pa - pb).head<2>().norm() > max_edge || (pb - pc).head<2>().norm() > max_edge ||
        (pa - pc).head<2>().norm() > max_edge || std::abs(pa.z() - pb.z()) > 8 || std::abs(pa.z() - pc.z()) > 8) {
      return;
    }
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min({pa.x(), pb.x(), pc.x()}))));
    const int x1 = std::min(w - 1, static_cast<int>(std::ceil(std::max({pa.x(), pb.x(), pc.x()}))));
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min({pa.y(), pb.y(), pc.y()}))));
    const int y1 = std::min(h - 1, static_cast<int>(std::ceil(std::max({pa.y(), pb.y(), pc.y()}))));
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const double px = x + 0.5, py = y + 0.5;
        const double wa = ((pb.x() - px) * (pc.y() - py) - (pc.x() - px) * (pb.y() - py)) / area;
        const double wb = ((pc.x() - px) * (pa.y() - py) - (pa.x() - px) * (pc.y() - py)) / area;
        const double wc = 1.0 - wa - wb;
        if (wa < -1e-6 || wb < -1e-6 || wc < -1e-6) continue;
        const double z = wa * pa.z() + wb * pb.z() + wc * pc.z();
        double& zbuf = depth.at<double>(y, x);
        if (z <= zbuf) continue;
        zbuf = z;
        const Eigen::Vector3d col = wa * shade[a] + wb * shade[b] + wc * shade[c];
        out.at<cv::Vec3b>(y, x) = cv::Vec3b(ToSrgb8(col.z()), ToSrgb8(col.y()), ToSrgb8(col.x()));
      }
    }
  };
  for (int i = 0; i + 1 < scan.height; ++i) {
    for (int j = 0; j < scan.width; ++j) {
      const int j1 = (j + 1) % scan.width;
      const std::size_t a = scan.index(i, j), b = scan.index(i, j1), c = scan.index(i + 1, j),
                        d = scan.index(i + 1, j1);
      if (usable[a] && usable[b] && usable[c]) raster(a, b, c);
      if (usable[b] && usable[d] && usable[c]) raster(b, d, c);
    }
  }
  return out;
}

cv::Mat RenderPreview(const CylindricalScan& scan) {
  const cv::Mat unwrapped = RenderUnwrapped(scan);
  FrontalView view;
  view.pixels_per_mm = scan.height / (view.y_max_mm - view.y_min_mm);
  cv::Mat relief = RenderFrontal(scan, true, view), color = RenderFrontal(scan, false, view);
  cv::resize(relief, relief, cv::Size(relief.cols * scan.height / relief.rows, scan.height));
  cv::resize(color, color, cv::Size(color.cols * scan.height / color.rows, scan.height));
  cv::Mat out;
  cv::hconcat(std::vector<cv::Mat>{unwrapped, relief, color}, out);
  return out;
}

cv::Mat RenderContactTile(const CylindricalScan& scan, const std::string& caption, const FrontalView& view) {
  cv::Mat pair;
  cv::hconcat(RenderFrontal(scan, true, view), RenderFrontal(scan, false, view), pair);
  cv::Mat tile(pair.rows + 22, pair.cols + 6, CV_8UC3, cv::Scalar(255, 255, 255));
  pair.copyTo(tile(cv::Rect(3, 0, pair.cols, pair.rows)));
  cv::putText(tile, caption, cv::Point(6, pair.rows + 16), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1,
              cv::LINE_AA);
  return tile;
}

cv::Mat RenderContactSheet(const std::vector<cv::Mat>& tiles, int columns) {
  if (tiles.empty()) throw std::invalid_argument("RenderContactSheet: no tiles");
  columns = std::max(1, columns);
  const int rows = static_cast<int>((tiles.size() + columns - 1) / columns);
  const int tw = tiles[0].cols, th = tiles[0].rows;
  cv::Mat sheet(rows * th, columns * tw, CV_8UC3, cv::Scalar(255, 255, 255));
  for (std::size_t k = 0; k < tiles.size(); ++k) {
    if (tiles[k].size() != tiles[0].size()) throw std::invalid_argument("RenderContactSheet: tiles differ in size");
    const int r = static_cast<int>(k) / columns, c = static_cast<int>(k) % columns;
    tiles[k].copyTo(sheet(cv::Rect(c * tw, r * th, tw, th)));
  }
  return sheet;
}

void WritePngAtomically(const std::string& path, const cv::Mat& image, int compression) {
  WritePng(path, image, compression);
}

}  // namespace mm
