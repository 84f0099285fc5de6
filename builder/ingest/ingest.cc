#include "builder/ingest/ingest.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Simple_cartesian.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "formats/error.h"
#include "formats/options.h"
#include "formats/units.h"

namespace mm {

namespace {
using Kernel = CGAL::Simple_cartesian<double>;
using Point = Kernel::Point_3;
using Triangle = Kernel::Triangle_3;
using Ray = Kernel::Ray_3;
using TriIterator = std::vector<Triangle>::const_iterator;
using Primitive = CGAL::AABB_triangle_primitive<Kernel, TriIterator>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, Primitive>>;

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  const std::size_t k = static_cast<std::size_t>(std::clamp(q, 0.0, 1.0) * (v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

float SrgbToLinear(float c) {
  c = std::clamp(c, 0.0f, 1.0f);
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

Eigen::Vector3f SampleTexture(const cv::Mat& image, const Eigen::Vector2f& uv) {
  // OBJ/PLY texture coordinates: v up, image row 0 at the top; wrap around.
  const double x = (uv.x() - std::floor(uv.x())) * image.cols - 0.5;
  const double y = (1.0 - (uv.y() - std::floor(uv.y()))) * image.rows - 0.5;
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const double fx = x - x0, fy = y - y0;
  Eigen::Vector3f out = Eigen::Vector3f::Zero();
  for (int dy = 0; dy < 2; ++dy) {
    for (int dx = 0; dx < 2; ++dx) {
      const int xi = std::clamp(x0 + dx, 0, image.cols - 1), yi = std::clamp(y0 + dy, 0, image.rows - 1);
      const cv::Vec3b c = image.at<cv::Vec3b>(yi, xi);
      const float w = static_cast<float>((dx ? fx : 1 - fx) * (dy ? fy : 1 - fy));
      out += w * Eigen::Vector3f(SrgbToLinear(c[2] / 255.0f), SrgbToLinear(c[1] / 255.0f), SrgbToLinear(c[0] / 255.0f));
    }
  }
  return out;
}
}  // namespace

void IngestOptions::Check() const {
  const OptionChecker check("IngestOptions");
  if (units != "auto" && units != "mm" && units != "cm" && units != "m")
    check.Reject("units", units, "must be auto, mm, cm or m");
  if (up != "y" && up != "z") check.Reject("up", up, "must be y or z");
  if (rows < 8) check.Reject("rows", rows, "must be >= 8");
  if (columns < 8) check.Reject("columns", columns, "must be >= 8");
  if (!(mm_per_h_step > 0)) check.Reject("mm_per_h_step", mm_per_h_step, "must be > 0");
  if (!(min_incidence_cos >= 0 && min_incidence_cos <= 1))
    check.Reject("min_incidence_cos", min_incidence_cos, "must be in 0..1");
}

double UnitScale(const TriMesh& mesh, const std::string& units, std::string* resolved) {
  std::string u = units;
  if (u == "auto") {
    Eigen::Vector3f mn = mesh.positions_mm[0], mx = mn;
    for (const Eigen::Vector3f& p : mesh.positions_mm) {
      mn = mn.cwiseMin(p);
      mx = mx.cwiseMax(p);
    }
    const double size = (mx - mn).maxCoeff();
    // A head is 0.2-0.4 m across: below 2 units it is in metres, below 60 in centimetres.
    u = size < 2.0 ? "m" : (size < 60.0 ? "cm" : "mm");
  }
  if (resolved) *resolved = u;
  return u == "m" ? 1000.0 : (u == "cm" ? 10.0 : 1.0);
}

std::string IngestReport::Summary() const {
  std::ostringstream out;
  out.precision(4);
  out << "units: " << units << " (x" << scale_to_mm << " to mm)\n";
  out << "axis origin (mm): " << axis_origin_mm.x() << " " << axis_origin_mm.y() << " " << axis_origin_mm.z() << "\n";
  out << "coverage: " << valid << " of " << pixels << " pixels valid (" << 100.0 * valid / std::max(1, pixels)
      << " %), " << hits << " rays hit, " << grazing << " grazing hits dropped\n";
  out << "front region (+-75 deg): " << front_pixels << " pixels, " << front_missing << " missing ("
      << 100.0 * front_missing / std::max(1, front_pixels) << " %)\n";
  return out.str();
}

bool IngestHits::PointMm(const TriMesh& mesh, std::size_t index, Eigen::Vector3d* point_mm) const {
  if (index >= triangle.size() || triangle[index] < 0) return false;
  const std::size_t f = static_cast<std::size_t>(triangle[index]);
  if (f >= mesh.triangles.size()) return false;
  const Eigen::Vector3i& t = mesh.triangles[f];
  if (t.minCoeff() < 0 || static_cast<std::size_t>(t.maxCoeff()) >= mesh.positions_mm.size()) return false;
  const double w1 = b1[index], w2 = b2[index], w0 = 1.0 - w1 - w2;
  Eigen::Vector3d p = (w0 * mesh.positions_mm[static_cast<std::size_t>(t[0])].cast<double>() +
                       w1 * mesh.positions_mm[static_cast<std::size_t>(t[1])].cast<double>() +
                       w2 * mesh.positions_mm[static_cast<std::size_t>(t[2])].cast<double>()) *
                      scale_to_mm;
  if (z_up) p = Eigen::Vector3d(p.x(), p.z(), -p.y());
  if (point_mm) *point_mm = p;
  return true;
}

namespace {

// The mesh positions in mm with y up (section "ingest": --units, --up).
std::vector<Eigen::Vector3d> NormalisedPositions(const TriMesh& mesh, double scale_to_mm, const std::string& up) {
  std::vector<Eigen::Vector3d> pos(mesh.positions_mm.size());
  for (std::size_t i = 0; i < pos.size(); ++i) {
    Eigen::Vector3d p = mesh.positions_mm[i].cast<double>() * scale_to_mm;
    if (up == "z") p = Eigen::Vector3d(p.x(), p.z(), -p.y());
    pos[i] = p;
  }
  return pos;
}

// Axis from the head's shape: x at the middle of the width (the face is symmetric), z at the middle of the
// depth of the skull (the upper half of the head); for a face-only mesh (shallow), 95 mm behind the front.
// The origin's height centres the mesh in the scan's range, or puts its top 5 mm below the top row when it
// does not fit. Options override each coordinate. Returns (axis x, origin y, axis z) in mm.
Eigen::Vector3d PlaceAxis(const std::vector<Eigen::Vector3d>& pos, const IngestOptions& options) {
  std::vector<double> xs, ys, zs_top;
  for (const Eigen::Vector3d& p : pos) {
    xs.push_back(p.x());
    ys.push_back(p.y());
  }
  const double y_lo = Percentile(ys, 0.0), y_hi = Percentile(ys, 1.0);
  const double y_split = Percentile(ys, 0.6);
  for (const Eigen::Vector3d& p : pos) {
    if (p.y() >= y_split) zs_top.push_back(p.z());
  }
  const double x_lo = Percentile(xs, 0.01), x_hi = Percentile(xs, 0.99);
  const double z_lo = Percentile(zs_top, 0.01), z_hi = Percentile(zs_top, 0.99);
  double axis_x = 0.5 * (x_lo + x_hi);
  double axis_z = (z_hi - z_lo) > 0.6 * (x_hi - x_lo) ? 0.5 * (z_lo + z_hi) : z_hi - 95.0;
  if (options.axis_x_mm) axis_x = *options.axis_x_mm;
  if (options.axis_z_mm) axis_z = *options.axis_z_mm;
  const double range = options.rows * static_cast<double>(options.mm_per_h_step);
  double origin_y = (y_hi - y_lo) <= range - 10.0 ? 0.5 * (y_lo + y_hi) : y_hi + 5.0 - 0.5 * range;
  if (options.origin_y_mm) origin_y = *options.origin_y_mm;
  return Eigen::Vector3d(axis_x, origin_y, axis_z);
}

// The non-degenerate triangles (CGAL), with each one's index in the mesh in `source`.
void CgalTriangles(const TriMesh& mesh, const std::vector<Eigen::Vector3d>& pos, std::vector<Triangle>* triangles,
                   std::vector<int>* source) {
  triangles->reserve(mesh.triangles.size());
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    const Eigen::Vector3i& t = mesh.triangles[f];
    const Eigen::Vector3d &a = pos[static_cast<std::size_t>(t[0])], &b = pos[static_cast<std::size_t>(t[1])],
                          &c = pos[static_cast<std::size_t>(t[2])];
    if ((b - a).cross(c - a).squaredNorm() < 1e-18) continue;
    triangles->emplace_back(Point(a.x(), a.y(), a.z()), Point(b.x(), b.y(), b.z()), Point(c.x(), c.y(), c.z()));
    source->push_back(static_cast<int>(f));
  }
  if (triangles->empty()) throw std::invalid_argument("IngestMesh: all triangles are degenerate");
}

// The scan's grid and metadata, no pixel valid yet.
CylindricalScan EmptyScan(const IngestOptions& options, const Eigen::Vector3d& axis_origin_mm) {
  CylindricalScan scan;
  scan.Resize(options.rows, options.columns);
  scan.mm_per_h_step = options.mm_per_h_step;
  scan.radians_per_phi_step = static_cast<float>(2.0 * kPi / options.columns);
  scan.axis_origin_mm = axis_origin_mm.cast<float>();
  scan.subject_id = options.subject_id;
  scan.expression_label = options.expression_label;
  return scan;
}

void ResetHits(const IngestOptions& options, double scale_to_mm, IngestHits* hits) {
  const std::size_t n = static_cast<std::size_t>(options.rows) * static_cast<std::size_t>(options.columns);
  hits->rows = options.rows;
  hits->columns = options.columns;
  hits->triangle.assign(n, -1);
  hits->b1.assign(n, 0.0f);
  hits->b2.assign(n, 0.0f);
  hits->scale_to_mm = scale_to_mm;
  hits->z_up = options.up == "z";
}

// Linear RGB of the mesh at barycentric weights (wa, wb, wc) of its triangle f (corners t): from the
// texture, else the vertex colours, else grey.
Eigen::Vector3f SurfaceColor(const TriMesh& mesh, int f, const Eigen::Vector3i& t, double wa, double wb, double wc) {
  Eigen::Vector3f color(0.6f, 0.6f, 0.6f);
  if (mesh.has_texture()) {
    const Eigen::Vector3i& tt = mesh.triangle_texcoords[static_cast<std::size_t>(f)];
    const Eigen::Vector2f uv = static_cast<float>(wa) * mesh.texcoords[static_cast<std::size_t>(tt[0])] +
                               static_cast<float>(wb) * mesh.texcoords[static_cast<std::size_t>(tt[1])] +
                               static_cast<float>(wc) * mesh.texcoords[static_cast<std::size_t>(tt[2])];
    color = SampleTexture(mesh.texture, uv);
  } else if (mesh.has_colors()) {
    color = static_cast<float>(wa) * mesh.colors[static_cast<std::size_t>(t[0])] +
            static_cast<float>(wb) * mesh.colors[static_cast<std::size_t>(t[1])] +
            static_cast<float>(wc) * mesh.colors[static_cast<std::size_t>(t[2])];
  }
  return color;
}

// The radial ray casting of one IngestMesh: the inputs, the tree, and what the pixels fill in.
struct RadialCaster {
  const TriMesh& mesh;
  const IngestOptions& options;
  const std::vector<Eigen::Vector3d>& pos;  // mm, y up
  const std::vector<Triangle>& triangles;
  const std::vector<int>& source;  // mesh triangle of each of `triangles`
  const Tree& tree;
  double far = 0;  // ray start distance from the axis, mm: beyond every vertex
  CylindricalScan& scan;
  IngestReport& report;
  IngestHits* hits = nullptr;                // optional
  std::vector<int> front_top, front_bottom;  // per column: first and last valid row within +-75 deg, or -1

  void Pixel(int i, int j);
  void CountFront();
};

// Pixel (i, j): from outside towards the axis, the first hit is the outermost surface point on the radial
// ray; dropped when grazing (|cos incidence| < min_incidence_cos).
void RadialCaster::Pixel(int i, int j) {
  const double axis_x = report.axis_origin_mm.x(), axis_z = report.axis_origin_mm.z();
  const double h = (options.rows / 2.0 - i) * options.mm_per_h_step;
  const double phi = (j - options.columns / 2.0) * scan.radians_per_phi_step;
  const Eigen::Vector3d d(std::sin(phi), 0, std::cos(phi));
  const Eigen::Vector3d axis_point = report.axis_origin_mm + Eigen::Vector3d(0, h, 0);
  const Eigen::Vector3d outside = axis_point + far * d;
  ++report.pixels;
  const Ray ray(Point(outside.x(), outside.y(), outside.z()), Point(axis_point.x(), axis_point.y(), axis_point.z()));
  const auto hit = tree.first_intersection(ray);
  if (!hit) return;
  const Point* point = boost::get<Point>(&hit->first);
  if (!point) return;  // a segment overlap (ray in the triangle plane): grazing
  const Eigen::Vector3d q(point->x(), point->y(), point->z());
  const double r = std::hypot(q.x() - axis_x, q.z() - axis_z);
  if ((q - outside).norm() > far) return;  // beyond the axis
  ++report.hits;
  const std::size_t k = static_cast<std::size_t>(hit->second - triangles.cbegin());
  const int f = source[k];
  const Eigen::Vector3i& t = mesh.triangles[static_cast<std::size_t>(f)];
  const Eigen::Vector3d &a = pos[static_cast<std::size_t>(t[0])], &b = pos[static_cast<std::size_t>(t[1])],
                        &c = pos[static_cast<std::size_t>(t[2])];
  const Eigen::Vector3d n = (b - a).cross(c - a);
  const double cosi = std::abs(n.normalized().dot(d));
  if (cosi < options.min_incidence_cos) {
    ++report.grazing;
    return;
  }
  // Barycentric coordinates of the hit.
  const double area = n.norm();
  const double wa = (b - q).cross(c - q).norm() / area, wb = (c - q).cross(a - q).norm() / area;
  const double wc = std::max(0.0, 1.0 - wa - wb);
  const Eigen::Vector3f color = SurfaceColor(mesh, f, t, wa, wb, wc);
  const std::size_t idx = scan.index(i, j);
  scan.valid[idx] = 1;
  scan.radius_mm[idx] = static_cast<float>(r);
  scan.red[idx] = std::clamp(color.x(), 0.0f, 1.0f);
  scan.green[idx] = std::clamp(color.y(), 0.0f, 1.0f);
  scan.blue[idx] = std::clamp(color.z(), 0.0f, 1.0f);
  ++report.valid;
  if (hits) {
    // Corner weights renormalised so that they sum to one exactly (wc was clamped at 0 above).
    const double sum = wa + wb + wc;
    hits->triangle[idx] = f;
    hits->b1[idx] = static_cast<float>(wb / sum);
    hits->b2[idx] = static_cast<float>(wc / sum);
  }
  if (std::abs(phi) < 75.0 * kPi / 180.0) {
    int& top = front_top[static_cast<std::size_t>(j)];
    if (top < 0) top = i;
    front_bottom[static_cast<std::size_t>(j)] = i;
  }
}

// The front region: per column within +-75 deg, the rows from the first to the last valid one; its pixels
// and the invalid ones among them.
void RadialCaster::CountFront() {
  for (int j = 0; j < options.columns; ++j) {
    if (front_top[static_cast<std::size_t>(j)] < 0) continue;
    for (int i = front_top[static_cast<std::size_t>(j)]; i <= front_bottom[static_cast<std::size_t>(j)]; ++i) {
      ++report.front_pixels;
      report.front_missing += scan.valid[scan.index(i, j)] ? 0 : 1;
    }
  }
}

}  // namespace

CylindricalScan IngestMesh(const TriMesh& mesh_in, const IngestOptions& options, IngestReport* report_out,
                           IngestHits* hits_out) {
  options.Check();
  if (mesh_in.positions_mm.empty() || mesh_in.triangles.empty()) {
    throw std::invalid_argument("IngestMesh: the mesh has no triangles");
  }
  IngestReport report;
  report.scale_to_mm = UnitScale(mesh_in, options.units, &report.units);
  const std::vector<Eigen::Vector3d> pos = NormalisedPositions(mesh_in, report.scale_to_mm, options.up);
  report.axis_origin_mm = PlaceAxis(pos, options);
  const double axis_x = report.axis_origin_mm.x(), axis_z = report.axis_origin_mm.z();

  std::vector<Triangle> triangles;
  std::vector<int> source;  // triangle index in the input
  CgalTriangles(mesh_in, pos, &triangles, &source);
  Tree tree(triangles.cbegin(), triangles.cend());
  tree.accelerate_distance_queries();
  double max_r = 0;
  for (const Eigen::Vector3d& p : pos) max_r = std::max(max_r, std::hypot(p.x() - axis_x, p.z() - axis_z));

  CylindricalScan scan = EmptyScan(options, report.axis_origin_mm);
  if (hits_out) ResetHits(options, report.scale_to_mm, hits_out);
  const std::vector<int> no_rows(static_cast<std::size_t>(options.columns), -1);
  RadialCaster caster{mesh_in,      options, pos,    triangles, source,  tree,
                      max_r + 10.0, scan,    report, hits_out,  no_rows, no_rows};
  for (int i = 0; i < options.rows; ++i) {
    for (int j = 0; j < options.columns; ++j) caster.Pixel(i, j);
  }
  caster.CountFront();
  if (report_out) *report_out = report;
  return scan;
}

}  // namespace mm
