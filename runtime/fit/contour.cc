#include "runtime/fit/contour.h"

#include <cmath>
#include <limits>

#include "runtime/render/camera.h"

namespace mm {

const std::vector<int>& ContourCandidates::Of(int default_vertex) {
  for (const auto& [v, list] : cache_) {
    if (v == default_vertex) return list;
  }
  std::vector<int> list;
  const Eigen::Vector3f centre = model_.shape_mean().segment<3>(3 * default_vertex);
  const float r2 = static_cast<float>(radius_mm_ * radius_mm_);
  for (int v = 0; v < model_.num_vertices(); ++v) {
    if (model_.vertex_segments()[v] != static_cast<std::uint8_t>(Segment::kSkin)) continue;
    const Eigen::Vector3f p = model_.shape_mean().segment<3>(3 * v);
    if ((p - centre).squaredNorm() > r2) continue;
    if (std::abs(centre.x()) > 5 && (p.x() < 0) != (centre.x() < 0)) continue;
    list.push_back(v);
  }
  cache_.emplace_back(default_vertex, std::move(list));
  return cache_.back().second;
}

int ContourCandidates::Match(const Eigen::Matrix3Xf& vertices, const Eigen::Matrix3Xf& normals,
                             const std::vector<std::uint8_t>& visible, const RenderParameters& params, int width,
                             int height, const Eigen::Vector2d& image_px, int default_vertex, double max_cosine) {
  if (default_vertex < 0) return -1;
  const Eigen::Matrix3d rotation = RotationFromAngles<double>(params.rotation_rad);
  const Eigen::Vector2d c = ImageCenter(params, width, height);
  int best = -1;
  double best_d2 = std::numeric_limits<double>::infinity();
  {
    // The point's own vertex competes: on the side facing the camera the jaw line is often not on the
    // occluding contour at all.
    const Eigen::Vector3d q = rotation * vertices.col(default_vertex).cast<double>() + params.translation_mm;
    if (-q.z() > 0) {
      const Eigen::Vector3d uvw = ProjectToImage<double>(q, params.focal_length_px, c.x(), c.y());
      best_d2 = (uvw.head<2>() - image_px).squaredNorm();
      best = default_vertex;
    }
  }
  for (int v : Of(default_vertex)) {
    if (!visible.empty() && !visible[v]) continue;
    const Eigen::Vector3d q = rotation * vertices.col(v).cast<double>() + params.translation_mm;
    const Eigen::Vector3d n = rotation * normals.col(v).cast<double>();
    const double qn = q.norm();
    if (!(qn > 0) || !(-q.z() > 0)) continue;
    if (std::abs(n.dot(q) / qn) > max_cosine) continue;
    const Eigen::Vector3d uvw = ProjectToImage<double>(q, params.focal_length_px, c.x(), c.y());
    const double d2 = (uvw.head<2>() - image_px).squaredNorm();
    if (d2 < best_d2) best_d2 = d2, best = v;
  }
  return best;
}

}  // namespace mm
