#include "tests/runtime/fit/truth/truth_metrics.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <tuple>

#include "builder/core/procrustes.h"
#include "formats/error.h"
#include "formats/units.h"
#include "runtime/render/camera.h"
#include "runtime/render/rasterizer.h"

namespace mm::fit_truth {

namespace {

Eigen::Matrix3Xd Select(const Eigen::Matrix3Xf& points, const std::vector<std::uint8_t>& region) {
  Eigen::Matrix3Xd out(3, std::count(region.begin(), region.end(), std::uint8_t{1}));
  Eigen::Index k = 0;
  for (size_t v = 0; v < region.size(); ++v) {
    if (region[v]) out.col(k++) = points.col(static_cast<Eigen::Index>(v)).cast<double>();
  }
  return out;
}

std::vector<double> Distances(const SimilarityTransform& fit_to_truth, const Eigen::Matrix3Xf& fitted,
                              const Eigen::Matrix3Xf& truth, const std::vector<std::uint8_t>& region) {
  const Eigen::Matrix3Xd moved = fit_to_truth.Apply(Select(fitted, region));
  const Eigen::Matrix3Xd wanted = Select(truth, region);
  std::vector<double> d(static_cast<size_t>(moved.cols()));
  for (Eigen::Index i = 0; i < moved.cols(); ++i) d[static_cast<size_t>(i)] = (moved.col(i) - wanted.col(i)).norm();
  return d;
}

double AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return RadiansToDegrees(std::atan2(a.cross(b).norm(), a.dot(b)));
}

void CheckSizes(const TruthScene& scene, const FitEstimate& fit) {
  const Eigen::Index n = scene.vertices.cols();
  if (fit.vertices.cols() != n || fit.neutral_vertices.cols() != n) {
    throw OptionsError("FitEstimate: vertices and neutral_vertices must be 3 by " + std::to_string(n) + ", found " +
                       std::to_string(fit.vertices.cols()) + " and " + std::to_string(fit.neutral_vertices.cols()) +
                       " columns");
  }
}

// Feature-point errors (see TruthMetrics): jaw-line points against the fitted face's own visible contour.
std::vector<double> LandmarkErrors(const TruthModel& truth, const TruthScene& scene, const FitEstimate& fit) {
  const int w = scene.options.width, h = scene.options.height;
  std::vector<int> contour;
  if (std::any_of(scene.landmarks.begin(), scene.landmarks.end(), [](const TruthLandmark& l) { return l.contour; })) {
    RenderOptions options;
    options.width = w;
    options.height = h;
    Renderer renderer;
    RenderedImage image;
    const Eigen::Matrix3Xf grey = Eigen::Matrix3Xf::Constant(3, fit.vertices.cols(), 0.5f);
    renderer.Render(fit.vertices, grey, truth.model().triangles(), truth.model().vertex_segments(), fit.render, options,
                    &image);
    contour = OccludingContourVertices(truth.model(), fit.vertices, fit.render, scene.contour_candidates,
                                       ContourVisibility(image));
  }
  std::vector<Eigen::Vector2d> contour_px;
  contour_px.reserve(contour.size());
  for (int v : contour) contour_px.push_back(ProjectPoint(fit.render, w, h, fit.vertices.col(v).cast<double>()));
  std::vector<double> errors;
  for (const TruthLandmark& l : scene.landmarks) {
    Eigen::Vector2d fitted = ProjectPoint(fit.render, w, h, fit.vertices.col(l.vertex_id).cast<double>());
    if (l.contour) {
      const int k = NearestContourVertex(contour, contour_px, fit.vertices, l.vertex_id, l.image_px,
                                         scene.options.contour_radius_mm);
      if (k >= 0) fitted = contour_px[static_cast<size_t>(k)];
    }
    errors.push_back((fitted - l.image_px).norm());
  }
  return errors;
}

}  // namespace

std::pair<double, double> MeanAndP95(std::vector<double> values) {
  if (values.empty()) return {0, 0};
  double sum = 0;
  for (double v : values) sum += v;
  const size_t rank = static_cast<size_t>(std::ceil(0.95 * static_cast<double>(values.size()))) - 1;
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(rank), values.end());
  return {sum / static_cast<double>(values.size()), values[rank]};
}

FitEstimate TrueEstimate(const TruthScene& scene) { return {scene.vertices, scene.neutral_vertices, scene.render}; }

TruthMetrics EvaluateFit(const TruthModel& truth, const TruthScene& scene, const FitEstimate& fit) {
  CheckSizes(scene, fit);
  TruthMetrics m;
  const SimilarityTransform shape_pose =
      AbsoluteOrientation(Select(fit.vertices, scene.face_region), Select(scene.vertices, scene.face_region));
  std::tie(m.shape_mean_mm, m.shape_p95_mm) =
      MeanAndP95(Distances(shape_pose, fit.vertices, scene.vertices, scene.face_region));
  std::tie(m.mouth_mean_mm, m.mouth_p95_mm) =
      MeanAndP95(Distances(shape_pose, fit.vertices, scene.vertices, scene.mouth_region));
  const SimilarityTransform neutral_pose = AbsoluteOrientation(Select(fit.neutral_vertices, scene.face_region),
                                                               Select(scene.neutral_vertices, scene.face_region));
  std::tie(m.neutral_mean_mm, m.neutral_p95_mm) =
      MeanAndP95(Distances(neutral_pose, fit.neutral_vertices, scene.neutral_vertices, scene.face_region));

  const Eigen::Matrix3d r_fit = RotationFromAngles<double>(fit.render.rotation_rad);
  const Eigen::Matrix3d r_true = RotationFromAngles<double>(scene.render.rotation_rad);
  m.pose_deg = RadiansToDegrees(Eigen::AngleAxisd(r_fit * r_true.transpose()).angle());
  m.light_camera_deg = AngleBetweenDeg(fit.render.light_direction, scene.render.light_direction);
  m.light_head_deg = AngleBetweenDeg(r_fit.transpose() * fit.render.light_direction,
                                     r_true.transpose() * scene.render.light_direction);

  m.landmark_error_px = LandmarkErrors(truth, scene, fit);
  double sum = 0;
  for (double e : m.landmark_error_px) {
    sum += e;
    m.landmark_max_px = std::max(m.landmark_max_px, e);
  }
  m.landmark_mean_px = m.landmark_error_px.empty() ? 0 : sum / static_cast<double>(m.landmark_error_px.size());
  return m;
}

std::string TruthMetrics::Summary() const {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(3);
  out << "shape " << shape_mean_mm << " mm (p95 " << shape_p95_mm << "), neutral " << neutral_mean_mm << " mm (p95 "
      << neutral_p95_mm << "), mouth " << mouth_mean_mm << " mm (p95 " << mouth_p95_mm << "), pose " << pose_deg
      << " deg, light " << light_camera_deg << " deg (head frame " << light_head_deg << "), landmarks "
      << landmark_mean_px << " px mean, " << landmark_max_px << " px max over " << landmark_error_px.size();
  return out.str();
}

}  // namespace mm::fit_truth
