// Small morphable models built in code, with known geometry, for the runtime tests.
#pragma once

#include <unistd.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "formats/model_file.h"

namespace mm::testing {

inline std::string TempDir(const std::string& name) {
  const std::filesystem::path dir =
      std::filesystem::path(MM_BINARY_DIR) / "test-scratch" / ("runtime-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

// The Basel fixture (scalismo-faces' random-momo.h5): the copy in data-samples/, else the shared one.
inline std::string BaselFixturePath() {
  std::string sample = std::string(MM_SOURCE_ROOT) + "/data-samples/random-momo.h5";
  if (std::filesystem::exists(sample)) return sample;
  return std::string(MM_SOURCE_ROOT) + "/../shared/fixtures/momo/random-momo.h5";
}

// A PCA block with the given mean and `k` random columns (fixed seed), not normalised.
inline PcaBlock MakeBlock(const Eigen::VectorXf& mean, int k, unsigned seed, float scale,
                          const Eigen::Matrix3Xf& points, const Eigen::Matrix3Xi& cells) {
  PcaBlock b;
  b.mean = mean;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  b.basis.resize(mean.size(), k);
  for (int j = 0; j < k; ++j) {
    // Smooth fields: a random affine function of the reference position per coordinate, so neighbouring
    // vertices move together (like real PCA components).
    Eigen::Matrix3f a;
    Eigen::Vector3f c;
    for (int r = 0; r < 3; ++r) {
      for (int s = 0; s < 3; ++s) a(r, s) = u(rng);
      c[r] = u(rng);
    }
    for (int v = 0; v < points.cols(); ++v) {
      const Eigen::Vector3f x = points.col(v) / std::max(1.0f, points.norm() / std::sqrt(float(points.cols())));
      const Eigen::Vector3f d = a * x + c;
      b.basis.block<3, 1>(3 * v, j) = scale * d;
    }
  }
  b.variance = Eigen::VectorXf::LinSpaced(k, 4.0f, 1.0f);
  b.points = points;
  b.cells = cells;
  return b;
}

// Replaces the basis by an orthonormal one spanning the same space (model files require it).
inline void Orthonormalize(PcaBlock* b) {
  if (b->basis.cols() == 0) return;
  const Eigen::MatrixXf q = Eigen::HouseholderQR<Eigen::MatrixXf>(b->basis).householderQ() *
                            Eigen::MatrixXf::Identity(b->basis.rows(), b->basis.cols());
  b->basis = q;
}

// A model file from a mesh: shape and colour means given, `ks`, `kc`, `ke` random components.
inline ModelFile MakeModel(const Eigen::Matrix3Xf& vertices, const Eigen::Matrix3Xf& albedo,
                           const Eigen::Matrix3Xi& triangles, int ks, int kc, int ke,
                           const std::vector<std::uint8_t>& segments = {}) {
  ModelFile f;
  const Eigen::Map<const Eigen::VectorXf> s(vertices.data(), vertices.size());
  const Eigen::Map<const Eigen::VectorXf> t(albedo.data(), albedo.size());
  f.shape = MakeBlock(s, ks, 11, 1.0f, vertices, triangles);
  f.color = MakeBlock(t, kc, 12, 0.05f, vertices, triangles);
  if (ke > 0) f.expression = MakeBlock(Eigen::VectorXf::Zero(s.size()), ke, 13, 0.8f, vertices, triangles);
  if (!segments.empty()) {
    f.extension.emplace();
    f.extension->vertex_segments = segments;
  }
  return f;
}

// An ellipsoid head (semi-axes 80, 100, 90 mm; x right, y up, face towards +z) with a nose bump at the
// front, `rings` x `segments` quads (lat-long with pole vertices); triangles counter-clockwise from
// outside.
struct HeadMesh {
  Eigen::Matrix3Xf vertices;
  Eigen::Matrix3Xf albedo;
  Eigen::Matrix3Xi triangles;
};

inline HeadMesh MakeHead(int rings, int segments, bool nose = true) {
  const double pi = 3.14159265358979323846;
  std::vector<Eigen::Vector3f> v;
  v.emplace_back(0.f, 100.f, 0.f);  // top pole
  for (int i = 1; i < rings; ++i) {
    const double theta = pi * i / rings;  // from +y
    for (int j = 0; j < segments; ++j) {
      const double phi = 2 * pi * j / segments;  // 0 at +z, towards +x
      Eigen::Vector3d p(80 * std::sin(theta) * std::sin(phi), 100 * std::cos(theta),
                        90 * std::sin(theta) * std::cos(phi));
      if (nose) {
        const double dt = (theta - pi / 2) / 0.25, dp = std::remainder(phi, 2 * pi) / 0.2;
        p.z() += 25 * std::exp(-(dt * dt + dp * dp));
      }
      v.push_back(p.cast<float>());
    }
  }
  v.emplace_back(0.f, -100.f, 0.f);  // bottom pole
  const int n = static_cast<int>(v.size());
  HeadMesh m;
  m.vertices.resize(3, n);
  m.albedo.resize(3, n);
  for (int i = 0; i < n; ++i) {
    m.vertices.col(i) = v[i];
    // Skin-like colour with a gentle left-right gradient, so the two sides can be told apart.
    m.albedo.col(i) = Eigen::Vector3f(0.75f + 0.001f * v[i].x(), 0.55f, 0.45f - 0.001f * v[i].x());
  }
  std::vector<Eigen::Vector3i> tris;
  tris.reserve(2 * static_cast<std::size_t>(segments) * static_cast<std::size_t>(rings));
  auto idx = [&](int ring, int seg) { return 1 + (ring - 1) * segments + (seg % segments); };
  for (int j = 0; j < segments; ++j) tris.emplace_back(0, idx(1, j), idx(1, j + 1));
  for (int i = 1; i < rings - 1; ++i) {
    for (int j = 0; j < segments; ++j) {
      tris.emplace_back(idx(i, j), idx(i + 1, j), idx(i + 1, j + 1));
      tris.emplace_back(idx(i, j), idx(i + 1, j + 1), idx(i, j + 1));
    }
  }
  for (int j = 0; j < segments; ++j) tris.emplace_back(n - 1, idx(rings - 1, j + 1), idx(rings - 1, j));
  m.triangles.resize(3, static_cast<int>(tris.size()));
  for (int t = 0; t < static_cast<int>(tris.size()); ++t) {
    Eigen::Vector3i tri = tris[t];
    const Eigen::Vector3f a = v[tri[0]], b = v[tri[1]], c = v[tri[2]];
    // Outward orientation: the face normal points away from the centre.
    if ((b - a).cross(c - a).dot(a + b + c) < 0) std::swap(tri[1], tri[2]);
    m.triangles.col(t) = tri;
  }
  return m;
}

// Nearest intersection of the camera ray t * dir (t > 0) with all triangles (Moeller-Trumbore), given
// camera-frame vertices. Returns t (infinity when none); `margin` receives the smallest barycentric
// coordinate of the hit (how far inside its triangle), `hit_triangle` and `hit_bary` (weights of the
// triangle's vertices 0, 1, 2) when not null.
inline double RayCast(const Eigen::Matrix3Xd& q, const Eigen::Matrix3Xi& tris, const Eigen::Vector3d& dir,
                      double* margin, int* hit_triangle = nullptr, Eigen::Vector3d* hit_bary = nullptr) {
  double best = std::numeric_limits<double>::infinity();
  *margin = 1;
  for (int t = 0; t < tris.cols(); ++t) {
    const Eigen::Vector3d a = q.col(tris(0, t)), b = q.col(tris(1, t)), c = q.col(tris(2, t));
    const Eigen::Vector3d e1 = b - a, e2 = c - a, pv = dir.cross(e2);
    const double det = e1.dot(pv);
    if (std::abs(det) < 1e-12) continue;
    const Eigen::Vector3d tv = -a;
    const double u = tv.dot(pv) / det;
    const Eigen::Vector3d qv = tv.cross(e1);
    const double v = dir.dot(qv) / det;
    const double s = e2.dot(qv) / det;
    const double m = std::min({u, v, 1 - u - v});
    if (m < -1e-3 || s <= 0) continue;
    if (s < best) {
      best = s;
      *margin = m;
      if (hit_triangle) *hit_triangle = t;
      if (hit_bary) *hit_bary = Eigen::Vector3d(1 - u - v, u, v);
    }
  }
  return best;
}

// Like RayCast, for meshes whose triangles are small in the image: `ambiguous` is set when the pixel
// centre lies within `tolerance_px` pixels (focal length `focal_px`) of an edge of the nearest hit or of
// a nearer triangle it just misses, where fixed-point rasterization may legitimately decide either way.
inline double RayCastPixel(const Eigen::Matrix3Xd& q, const Eigen::Matrix3Xi& tris, const Eigen::Vector3d& dir,
                           double focal_px, double tolerance_px, bool* ambiguous, int* hit_triangle = nullptr,
                           Eigen::Vector3d* hit_bary = nullptr) {
  struct Candidate {
    double s, distance_px;  // depth along the ray; signed distance to the nearest edge (negative: outside)
    int t;
    Eigen::Vector3d bary;
  };
  std::vector<Candidate> candidates;
  for (int t = 0; t < tris.cols(); ++t) {
    const Eigen::Vector3d a = q.col(tris(0, t)), b = q.col(tris(1, t)), c = q.col(tris(2, t));
    const Eigen::Vector3d e1 = b - a, e2 = c - a, pv = dir.cross(e2);
    const double det = e1.dot(pv);
    if (std::abs(det) < 1e-14) continue;
    const Eigen::Vector3d tv = -a;
    const double u = tv.dot(pv) / det;
    const Eigen::Vector3d qv = tv.cross(e1);
    const double v = dir.dot(qv) / det;
    const double s = e2.dot(qv) / det;
    if (s <= 0) continue;
    const Eigen::Vector3d bary(1 - u - v, u, v);
    // Far outside (more than three heights away): cannot be within the tolerance of any sensible triangle.
    if (bary.minCoeff() < -3) continue;
    // Distance to the edge opposite vertex i: bary_i times the triangle's height over that edge, in the
    // image plane at depth s (approximately: the triangle's own plane).
    const double area2 = e1.cross(e2).norm();
    const double len[3] = {(c - b).norm(), (a - c).norm(), (b - a).norm()};
    double d = std::numeric_limits<double>::infinity();
    for (int i = 0; i < 3; ++i) d = std::min(d, bary[i] * area2 / len[i]);
    const double d_px = d * focal_px / (s * std::abs(dir.z()));
    if (d_px < -tolerance_px) continue;
    candidates.push_back({s, d_px, t, bary});
  }
  double best = std::numeric_limits<double>::infinity();
  const Candidate* hit = nullptr;
  for (const Candidate& c : candidates) {
    if (c.distance_px >= 0 && c.s < best) {
      best = c.s;
      hit = &c;
    }
  }
  *ambiguous = false;
  for (const Candidate& c : candidates) {
    if (c.s <= best && std::abs(c.distance_px) < tolerance_px) *ambiguous = true;
  }
  if (hit != nullptr) {
    if (hit_triangle) *hit_triangle = hit->t;
    if (hit_bary) *hit_bary = hit->bary;
  }
  return best;
}

}  // namespace mm::testing
