#include "runtime/track/frame_tracker.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>

#include "formats/error.h"
#include "formats/options.h"
#include "runtime/fit/fit_terms.h"
#include "runtime/render/camera.h"

namespace mm {

namespace {

FitStage ColumnsStage(int num_mouth) {
  FitStage stage;
  stage.name = "track";
  stage.num_shape = 0;
  stage.num_color = 0;
  stage.num_expression = num_mouth;
  stage.fit_pose = true;
  stage.fit_focal = false;
  stage.fit_light = false;
  stage.fit_color = false;
  stage.weight_image = 1;
  stage.weight_feature = 0;
  return stage;
}

}  // namespace

void FrameTrackerOptions::Check() const {
  const OptionChecker check("FrameTrackerOptions");
  check.Require(!stages.empty(), "stages", stages.size(), "must hold at least one stage");
  for (const TrackStage& s : stages) {
    check.Require(s.pyramid_level >= 0 && s.pyramid_level <= 8, "stages[].pyramid_level", s.pyramid_level,
                  "must be in 0..8");
    check.Require(s.iterations >= 1 && s.iterations <= 100, "stages[].iterations", s.iterations, "must be in 1..100");
    check.Require(s.pixel_samples >= 50 && s.pixel_samples <= 1000000, "stages[].pixel_samples", s.pixel_samples,
                  "must be in 50..1000000");
  }
  auto positive = [&](double v, const char* field) {
    check.Require(std::isfinite(v) && v > 0, field, v, "must be finite and > 0");
  };
  positive(min_face_width_px, "min_face_width_px");
  check.Require(min_level_size_px >= 8, "min_level_size_px", min_level_size_px, "must be >= 8");
  positive(sigma_image, "sigma_image");
  positive(effective_pixels, "effective_pixels");
  positive(huber_image, "huber_image");
  check.Require(mouth_sample_fraction >= 0 && mouth_sample_fraction < 1, "mouth_sample_fraction", mouth_sample_fraction,
                "must be in [0, 1)");
  positive(mouth_motion_mm, "mouth_motion_mm");
  check.Require(min_view_cosine >= 0 && min_view_cosine < 1, "min_view_cosine", min_view_cosine, "must be in [0, 1)");
  positive(sigma_rotation_rad, "sigma_rotation_rad");
  positive(sigma_translation_mm, "sigma_translation_mm");
  positive(sigma_mouth_change, "sigma_mouth_change");
  positive(prior_scale, "prior_scale");
  positive(initial_damping, "initial_damping");
}

FrameTracker::FrameTracker(const MorphableModel& person, const RenderParameters& camera,
                           const FrameTrackerOptions& options)
    : person_(person), camera_(camera), options_(options), damping_(options.initial_damping) {
  options_.Check();
  if (person.num_shape() != 0 || person.num_color() != 0) {
    throw OptionsError("FrameTracker: the person model has " + std::to_string(person.num_shape()) + " shape and " +
                       std::to_string(person.num_color()) +
                       " colour components; it must be MorphableModel::Personalized (none)");
  }
  region_ = FaceRegion(person);
  columns_ = ColumnMap::ForStage(person, ColumnsStage(person.num_expression()), 1, {false});
  prior_.sigma_rotation_rad = options_.sigma_rotation_rad;
  prior_.sigma_translation_mm = options_.sigma_translation_mm;
  prior_.prior_scale = options_.prior_scale;
  // The mouth: vertices the tracked components move by mouth_motion_mm or more at one sigma.
  mouth_.assign(person.num_vertices(), 0);
  for (int v = 0; v < person.num_vertices(); ++v) {
    for (int k = 0; k < person.num_expression(); ++k) {
      const float gain = person.expression_basis().middleRows<3>(3 * v).col(k).norm() * person.expression_stddev()[k];
      if (gain >= options_.mouth_motion_mm) mouth_[v] = 1;
    }
  }
  state_.views.resize(1);
  state_.views[0].base = camera_;
  state_.views[0].render = ToFreeRender(camera_);
  state_.views[0].expression = Eigen::VectorXd::Zero(person.num_expression());
}

RenderParameters FrameTracker::RenderOf(const TrackPose& pose) const {
  RenderParameters p = camera_;
  p.rotation_rad = pose.rotation_rad;
  p.translation_mm = pose.translation_mm;
  return p;
}

FitImagePyramid FrameTracker::MakePyramid(const cv::Mat& frame) const {
  int levels = 1;
  for (const TrackStage& s : options_.stages) levels = std::max(levels, s.pyramid_level + 1);
  return FitImagePyramid(frame, levels, options_.min_level_size_px);
}

FrameTrackResult FrameTracker::Track(const cv::Mat& frame, const TrackPose& start) {
  return Track(MakePyramid(frame), start);
}

FrameTrackResult FrameTracker::Track(const FitImagePyramid& pyramid, const TrackPose& start) {
  const auto t0 = std::chrono::steady_clock::now();
  const int k = person_.num_expression();
  TrackPose from = start;
  if (from.mouth.size() != k) {
    Eigen::VectorXd m = Eigen::VectorXd::Zero(k);
    const int n = std::min<int>(k, static_cast<int>(from.mouth.size()));
    m.head(n) = from.mouth.head(n);
    from.mouth = m;
  }
  if (!from.rotation_rad.allFinite() || !from.translation_mm.allFinite() || !from.mouth.allFinite()) {
    throw OptionsError("FrameTracker::Track: the start pose is not finite");
  }
  FitViewState& view = state_.views[0];
  view.render = ToFreeRender(RenderOf(from));
  view.expression = from.mouth;
  start_ = state_;
  damping_ = options_.initial_damping;

  // The face's width at full resolution, to keep coarse levels usable.
  const RenderParameters full = RenderOf(from);
  const double face_width_px = 150.0 * full.focal_length_px / std::max(1.0, -full.translation_mm.z());
  int coarsest = 0;
  while (coarsest + 1 < pyramid.num_levels() &&
         face_width_px / std::pow(2.0, coarsest + 1) >= options_.min_face_width_px) {
    ++coarsest;
  }
  FrameTrackResult result;
  for (std::size_t s = 0; s < options_.stages.size(); ++s) {
    const TrackStage& stage = options_.stages[s];
    const int level = std::min(pyramid.ClampLevel(stage.pyramid_level), coarsest);
    for (int it = 0; it < stage.iterations; ++it) {
      const bool last = s + 1 == options_.stages.size() && it + 1 == stage.iterations;
      Iterate(pyramid, level, stage.pixel_samples, from, last, &result);
    }
  }
  result.pose.rotation_rad = view.Render().rotation_rad;
  result.pose.translation_mm = view.Render().translation_mm;
  result.pose.mouth = view.expression;
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ++frames_;
  return result;
}

double FrameTracker::Iterate(const FitImagePyramid& pyramid, int level_index, int samples, const TrackPose& start,
                             bool last, FrameTrackResult* result) {
  FitViewState& view = state_.views[0];
  // The current face at this level: its z-buffer fixes which surface points the samples see.
  Coefficients c;
  c.expression = view.expression.cast<float>();
  person_.ComputeInstance(c, &instance_);
  ViewFrame frame;
  frame.pyramid = &pyramid;
  frame.level = level_index;
  ComputeVertexNormals(instance_.vertices, person_.triangles(), &frame.normals);
  const FitImageLevel& level = pyramid.level(level_index);
  const RenderParameters params = LevelParameters(view.Render(), pyramid.width(), pyramid.height(), level);
  RenderOptions ro;
  ro.width = level.width;
  ro.height = level.height;
  ro.compute_visibility = false;
  renderer_.Render(person_, instance_, params, ro, &frame.render);
  std::mt19937_64 rng(options_.seed + 7919 * frames_ + 131 * level_index);
  // The face region's vertices that face the camera, apart for the mouth and the rest.
  const Eigen::Matrix3d r = RotationFromAngles<double>(params.rotation_rad);
  sampled_.assign(person_.num_vertices(), 0);
  sampled_mouth_.assign(person_.num_vertices(), 0);
  const bool strata = options_.mouth_sample_fraction > 0;
  for (int v = 0; v < person_.num_vertices(); ++v) {
    if (!region_.empty() && !region_[v]) continue;
    const Eigen::Vector3d q = r * instance_.vertices.col(v).cast<double>() + params.translation_mm;
    const Eigen::Vector3d n = r * frame.normals.col(v).cast<double>();
    if (-n.dot(q) < options_.min_view_cosine * q.norm()) continue;
    (strata && mouth_[v] ? sampled_mouth_ : sampled_)[v] = 1;
  }
  // Pixels per stratum.
  int rest_pixels = 0, mouth_pixels = 0;
  for (int t : frame.render.triangle) {
    if (t < 0) continue;
    const int v = person_.triangles()(0, t);
    rest_pixels += sampled_[v];
    mouth_pixels += sampled_mouth_[v];
  }
  const int total_pixels = rest_pixels + mouth_pixels;
  if (last) {
    result->visible_face_pixels = static_cast<int>(std::lround(total_pixels / (level.scale * level.scale)));
  }
  const int mouth_samples =
      mouth_pixels > 0 ? static_cast<int>(std::lround(options_.mouth_sample_fraction * samples)) : 0;
  DrawSamples(frame.render, person_.triangles(), sampled_, samples - mouth_samples, &rng, &frame.samples);
  std::vector<SurfaceSample> mouth;  // the mouth's stratum
  if (mouth_samples > 0) DrawSamples(frame.render, person_.triangles(), sampled_mouth_, mouth_samples, &rng, &mouth);
  if (frame.samples.empty() && mouth.empty()) {
    result->image_cost = 0;
    return 0;
  }
  const ColumnMap& columns = columns_;
  // Each stratum's samples stand for its share of the face's pixels.
  const double scale = options_.effective_pixels / (options_.sigma_image * options_.sigma_image * total_pixels);
  TermWeights weights, mouth_weights;
  weights.huber = mouth_weights.huber = options_.huber_image;
  weights.feature = mouth_weights.feature = 0;
  weights.image = frame.samples.empty() ? 0 : scale * rest_pixels / static_cast<double>(frame.samples.size());
  mouth_weights.image = mouth.empty() ? 0 : scale * mouth_pixels / static_cast<double>(mouth.size());
  // E_I's rows of both strata (the frame holds one stratum's samples at a time).
  auto add_image_rows = [&](const FitState& state, const ColumnMap& cols, const TermWeights& rest_w,
                            const TermWeights& mouth_w, NormalEquations* eq) {
    AddViewRows(person_, state, 0, frame, cols, rest_w, eq);
    frame.samples.swap(mouth);
    AddViewRows(person_, state, 0, frame, cols, mouth_w, eq);
    frame.samples.swap(mouth);
  };
  auto linearize = [&](const FitState& state, bool jacobian) {
    NormalEquations eq(columns.num_columns, jacobian);
    add_image_rows(state, columns, weights, mouth_weights, &eq);
    AddPriorRows(person_, state, start_, columns, prior_, &eq);
    // E_P about the previous frame's mouth.
    const ColumnMap::View& cv = columns.views[0];
    for (int i = 0; i < cv.num_expression; ++i) {
      const double sigma = options_.sigma_mouth_change * person_.expression_stddev()[i];
      const int row = eq.AddRows(1);
      eq.Residuals(row, 1)[0] = (state.views[0].expression[i] - start.mouth[i]) / sigma;
      if (jacobian) eq.Jacobian(row, 1)(0, cv.expression_start + i) = 1 / sigma;
    }
    eq.Finish();
    return eq;
  };
  const NormalEquations eq = linearize(state_, true);
  double cost = eq.cost;
  const Eigen::VectorXd diag = eq.hessian.diagonal().cwiseMax(1e-9);
  for (int attempt = 0; attempt < 6; ++attempt) {
    Eigen::MatrixXd a = eq.hessian;
    a.diagonal() += damping_ * diag;
    const Eigen::VectorXd delta = -a.ldlt().solve(eq.gradient);
    if (!delta.allFinite()) {
      damping_ *= 10;
      continue;
    }
    FitState trial = state_;
    ApplyStep(columns, delta, &trial);
    const double trial_cost = linearize(trial, false).cost;
    if (trial_cost < cost) {
      state_ = trial;
      cost = trial_cost;
      damping_ = std::max(damping_ / 3, 1e-7);
      break;
    }
    damping_ *= 5;
  }
  if (last) {
    // E_I per face pixel on these samples, at the accepted state (each stratum by its share).
    TermWeights per_pixel = weights, per_pixel_mouth = mouth_weights;
    per_pixel.image *= 1.0 / (scale * total_pixels);
    per_pixel_mouth.image *= 1.0 / (scale * total_pixels);
    NormalEquations image_eq(0, false);
    const ColumnMap none;
    add_image_rows(state_, none, per_pixel, per_pixel_mouth, &image_eq);
    image_eq.Finish();
    result->image_cost = image_eq.cost;
  }
  return cost;
}

}  // namespace mm
