#include "runtime/fit/fitter.h"

#include <Eigen/Cholesky>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <random>

#include "formats/error.h"
#include "formats/landmarks.h"
#include "runtime/fit/contour.h"
#include "runtime/fit/fit_image.h"
#include "runtime/fit/fit_state.h"
#include "runtime/fit/fit_terms.h"
#include "runtime/render/camera.h"
#include "runtime/render/rasterizer.h"

namespace mm {

namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

int MaxPyramidLevel(const FitOptions& options) {
  int level = 0;
  for (const FitStage& s : options.stages) level = std::max(level, s.pyramid_level);
  return level;
}

// One view's inputs resolved against the model.
struct ViewInput {
  std::unique_ptr<FitImagePyramid> pyramid;
  std::vector<FitFeaturePoint> points;  // usable points
  std::vector<int> fixed_vertex;        // per point: its vertex (the default for contour points), or -1
  std::vector<bool> contour;
  int coarsest_level = 0;  // the face stays >= FitOptions::min_face_width_px wide there
};

ViewInput ResolveView(const MorphableModel& model, const FitView& view, const FitOptions& options, int index) {
  const std::string name = view.name.empty() ? "image " + std::to_string(index) : view.name;
  if (view.image.empty()) throw OptionsError(name + ": the image is empty");
  ViewInput in;
  in.pyramid = std::make_unique<FitImagePyramid>(view.image, MaxPyramidLevel(options) + 1, options.min_level_size_px);
  for (const FitFeaturePoint& p : view.points) {
    const Eigen::Vector2d& x = p.image_px;
    if (!x.allFinite() || x.x() < -0.5 || x.y() < -0.5 || x.x() > view.image.cols - 0.5 ||
        x.y() > view.image.rows - 0.5) {
      throw OptionsError(name + ": feature point " + std::to_string(p.ibug_id) + " at (" + std::to_string(x.x()) +
                         ", " + std::to_string(x.y()) + ") is outside the " + std::to_string(view.image.cols) + " x " +
                         std::to_string(view.image.rows) + " image");
    }
    int vertex = p.vertex_id;
    if (vertex < 0 && p.ibug_id >= 0 && p.ibug_id < 68) vertex = model.ibug68_vertices()[p.ibug_id];
    if (vertex >= model.num_vertices())
      throw OptionsError(name + ": vertex_id " + std::to_string(vertex) + " out of range");
    const bool contour = p.contour || IsIbugContourPoint(p.ibug_id);
    if (vertex < 0) continue;  // the model does not know this point (contour points start from it too)
    in.points.push_back(p);
    in.fixed_vertex.push_back(vertex);
    in.contour.push_back(contour);
  }
  bool needs_points = false;
  for (const FitStage& s : options.stages) needs_points = needs_points || (s.weight_feature > 0 && s.iterations > 0);
  if (needs_points && in.points.size() < 4) {
    throw OptionsError(
        name + ": " + std::to_string(in.points.size()) + " of its " + std::to_string(view.points.size()) +
        " feature points are known to the model (it maps " + std::to_string(model.num_ibug68_known()) +
        " of the 68 iBUG points to vertices); at least 4 are needed: give a landmark map for this model");
  }
  // The face's width from its feature points (the whole image without points).
  double lo = view.image.cols, hi = 0;
  for (const FitFeaturePoint& p : in.points) lo = std::min(lo, p.image_px.x()), hi = std::max(hi, p.image_px.x());
  const double face_width = in.points.size() >= 2 ? hi - lo : view.image.cols;
  while (in.coarsest_level + 1 < in.pyramid->num_levels() &&
         face_width / std::pow(2.0, in.coarsest_level + 1) >= options.min_face_width_px) {
    ++in.coarsest_level;
  }
  return in;
}

class FitRun {
 public:
  FitRun(const MorphableModel& model, const std::vector<FitView>& views, const FitOptions& options,
         const FitCallback& progress)
      : model_(model),
        options_(options),
        progress_(progress),
        contour_(model, options.contour_radius_mm),
        rng_(options.seed) {
    for (std::size_t v = 0; v < views.size(); ++v) {
      inputs_.push_back(ResolveView(model, views[v], options, static_cast<int>(v)));
      grey_.push_back(inputs_.back().pyramid->grey());
      starts_.push_back(views[v].start);
    }
    InitState();
    if (options.image_face_region_only) region_ = FaceRegion(model);
    frames_.resize(views.size());
  }

  FitResult Run();
  // E of `result` at full resolution with w_I = w_F = 1 on `samples` pixels drawn with the options' seed.
  double Cost(const FitResult& result, int samples);

 private:
  void InitState();
  void PrepareFrames(const FitStage& stage, int pixel_samples);
  void PrepareFrame(int view, const FitStage& stage, int pixel_samples);
  NormalEquations Linearize(const FitState& state, const FitStage& stage, const ColumnMap& columns,
                            bool jacobian) const;
  TermWeights Weights(const FitStage& stage, int view) const;
  double RunGaussNewton(const FitStage& stage, int stage_index, const ColumnMap& columns);
  double RunStochastic(const FitStage& stage, int stage_index, const ColumnMap& columns);
  double FeatureError(const FitState& state, int view) const;
  void Report(int stage_index, const FitStage& stage, int iteration, int iterations, double cost);
  FitViewResult FinalView(int view);

  const MorphableModel& model_;
  const FitOptions& options_;
  const FitCallback& progress_;
  ContourCandidates contour_;
  std::vector<ViewInput> inputs_;
  std::vector<bool> grey_;
  std::vector<std::optional<RenderParameters>> starts_;
  std::vector<std::uint8_t> region_;
  std::vector<ViewFrame> frames_;
  FitState state_, start_;
  std::mt19937_64 rng_;
  Renderer renderer_;
  Instance instance_;
};

void FitRun::InitState() {
  state_.shape = Eigen::VectorXd::Zero(model_.num_shape());
  state_.color = Eigen::VectorXd::Zero(model_.num_color());
  for (std::size_t v = 0; v < inputs_.size(); ++v) {
    FitViewState view;
    view.expression = Eigen::VectorXd::Zero(model_.num_expression());
    if (starts_[v]) {
      view.base = *starts_[v];
    } else {
      view.base = StandardStart(model_, inputs_[v].pyramid->width(), inputs_[v].pyramid->height(), options_);
      if (grey_[v]) view.base.color_contrast = 0;
    }
    view.render = ToFreeRender(view.base);
    state_.views.push_back(view);
  }
  start_ = state_;
}

void FitRun::PrepareFrame(int v, const FitStage& stage, int pixel_samples) {
  ViewFrame& frame = frames_[v];
  const ViewInput& in = inputs_[v];
  frame.pyramid = in.pyramid.get();
  frame.level = std::min(in.pyramid->ClampLevel(stage.pyramid_level), in.coarsest_level);
  model_.ComputeInstance(state_.CoefficientsOf(v), &instance_);
  ComputeVertexNormals(instance_.vertices, model_.triangles(), &frame.normals);
  const FitImageLevel& level = in.pyramid->level(frame.level);
  const RenderParameters full = state_.views[v].Render();
  const RenderParameters params = LevelParameters(full, in.pyramid->width(), in.pyramid->height(), level);
  RenderOptions ro;
  ro.width = level.width;
  ro.height = level.height;
  ro.compute_visibility = true;
  // A vertex on the occluding contour is seen at a grazing angle: the depth under its pixel varies by
  // about the pixel's footprint (mm), so the visibility test allows two footprints.
  ro.visibility_tolerance_mm = std::max(1.0, 2.0 * std::abs(params.translation_mm.z()) / params.focal_length_px);
  renderer_.Render(model_, instance_, params, ro, &frame.render);
  frame.samples.clear();
  if (stage.weight_image > 0)
    DrawSamples(frame.render, model_.triangles(), region_, pixel_samples, &rng_, &frame.samples);
  frame.features.clear();
  for (std::size_t i = 0; i < in.points.size(); ++i) {
    FeatureMatch match;
    match.image_px = in.points[i].image_px;
    match.vertex = in.fixed_vertex[i];
    if (in.contour[i]) {
      const int c =
          contour_.Match(instance_.vertices, frame.normals, frame.render.vertex_visible, full, in.pyramid->width(),
                         in.pyramid->height(), match.image_px, in.fixed_vertex[i], options_.contour_cosine);
      if (c >= 0) match.vertex = c;
    }
    if (match.vertex >= 0) frame.features.push_back(match);
  }
}

void FitRun::PrepareFrames(const FitStage& stage, int pixel_samples) {
  for (std::size_t v = 0; v < inputs_.size(); ++v) PrepareFrame(static_cast<int>(v), stage, pixel_samples);
}

TermWeights FitRun::Weights(const FitStage& stage, int view) const {
  TermWeights w;
  const int n = static_cast<int>(frames_[view].samples.size());
  if (stage.weight_image > 0 && n > 0) {
    w.image = stage.weight_image * options_.effective_pixels / (n * options_.sigma_image * options_.sigma_image);
  }
  w.huber = options_.huber_image;
  w.feature = stage.weight_feature / (options_.sigma_feature_px * options_.sigma_feature_px);
  return w;
}

NormalEquations FitRun::Linearize(const FitState& state, const FitStage& stage, const ColumnMap& columns,
                                  bool jacobian) const {
  NormalEquations eq(columns.num_columns, jacobian);
  for (std::size_t v = 0; v < inputs_.size(); ++v) {
    AddViewRows(model_, state, static_cast<int>(v), frames_[v], columns, Weights(stage, static_cast<int>(v)), &eq);
  }
  AddPriorRows(model_, state, start_, columns, options_, &eq);
  eq.Finish();
  return eq;
}

double FitRun::RunGaussNewton(const FitStage& stage, int stage_index, const ColumnMap& columns) {
  double damping = options_.initial_damping, cost = 0;
  for (int it = 0; it < stage.iterations; ++it) {
    PrepareFrames(stage, stage.pixel_samples);
    const NormalEquations eq = Linearize(state_, stage, columns, true);
    cost = eq.cost;
    const Eigen::VectorXd diag = eq.hessian.diagonal().cwiseMax(1e-9);
    for (int attempt = 0; attempt < 8; ++attempt) {
      Eigen::MatrixXd a = eq.hessian;
      a.diagonal() += damping * diag;
      const Eigen::VectorXd delta = -a.ldlt().solve(eq.gradient);
      if (!delta.allFinite()) {
        damping *= 10;
        continue;
      }
      FitState trial = state_;
      ApplyStep(columns, delta, &trial);
      const double trial_cost = Linearize(trial, stage, columns, false).cost;
      if (trial_cost < cost) {
        state_ = trial;
        cost = trial_cost;
        damping = std::max(damping / 3, 1e-7);
        break;
      }
      damping *= 5;
    }
    Report(stage_index, stage, it + 1, stage.iterations, cost);
  }
  return cost;
}

double FitRun::RunStochastic(const FitStage& stage, int stage_index, const ColumnMap& columns) {
  const int iterations = stage.iterations == 0 ? 0 : options_.sgd_iterations_per_stage;
  const int samples = std::min(stage.pixel_samples, options_.sgd_pixel_samples);
  Eigen::VectorXd curvature;
  double cost = 0;
  for (int it = 0; it < iterations; ++it) {
    if (it % options_.sgd_rerender_every == 0) {
      PrepareFrames(stage, samples);
    } else {
      for (ViewFrame& frame : frames_) {
        if (stage.weight_image > 0)
          DrawSamples(frame.render, model_.triangles(), region_, samples, &rng_, &frame.samples);
      }
    }
    const NormalEquations eq = Linearize(state_, stage, columns, true);
    cost = eq.cost;
    const Eigen::VectorXd diag = eq.hessian.diagonal();
    curvature = curvature.size() == 0 ? diag : Eigen::VectorXd(0.9 * curvature + 0.1 * diag);
    const Eigen::VectorXd delta = -options_.sgd_step * eq.gradient.cwiseQuotient(curvature.cwiseMax(1e-9));
    ApplyStep(columns, delta, &state_);
    if ((it + 1) % options_.sgd_rerender_every == 0 || it + 1 == iterations) {
      Report(stage_index, stage, it + 1, iterations, cost);
    }
  }
  return cost;
}

double FitRun::FeatureError(const FitState& state, int view) const {
  const ViewFrame& frame = frames_[view];
  if (frame.features.empty()) return 0;
  const RenderParameters p = state.views[view].Render();
  const Eigen::Matrix3d r = RotationFromAngles<double>(p.rotation_rad);
  const Eigen::Vector2d c = ImageCenter(p, frame.pyramid->width(), frame.pyramid->height());
  double sum = 0;
  for (const FeatureMatch& m : frame.features) {
    Eigen::Vector3d x = model_.shape_mean().segment<3>(3 * m.vertex).cast<double>();
    x += model_.shape_basis().middleRows<3>(3 * m.vertex).cast<double>() * state.shape;
    if (model_.num_expression() > 0)
      x += model_.expression_basis().middleRows<3>(3 * m.vertex).cast<double>() * state.views[view].expression;
    const Eigen::Vector3d uvw = ProjectToImage<double>(r * x + p.translation_mm, p.focal_length_px, c.x(), c.y());
    sum += (uvw.head<2>() - m.image_px).norm();
  }
  return sum / frame.features.size();
}

void FitRun::Report(int stage_index, const FitStage& stage, int iteration, int iterations, double cost) {
  if (!progress_) return;
  FitProgress p;
  p.stage = stage_index;
  p.num_stages = static_cast<int>(options_.stages.size());
  p.stage_name = stage.name;
  p.iteration = iteration;
  p.iterations = iterations;
  p.cost = cost;
  p.feature_error_px = FeatureError(state_, 0);
  progress_(p);
}

FitViewResult FitRun::FinalView(int v) {
  FitStage full;
  full.pyramid_level = 0;
  PrepareFrame(v, full, 0);
  FitViewResult out;
  out.expression = state_.views[v].expression.cast<float>();
  out.render = state_.views[v].Render();
  out.feature_error_px = FeatureError(state_, v);
  for (std::size_t i = 0; i < frames_[v].features.size(); ++i) {
    FitLandmark l;
    l.vertex_id = frames_[v].features[i].vertex;
    l.image_px = frames_[v].features[i].image_px;
    out.landmarks.push_back(l);
  }
  // iBUG ids of the used points, in order (features keep the order of the usable points).
  const ViewInput& in = inputs_[v];
  for (std::size_t i = 0, j = 0; i < in.points.size() && j < out.landmarks.size(); ++i) {
    if (out.landmarks[j].image_px == in.points[i].image_px) out.landmarks[j++].landmark_id = in.points[i].ibug_id;
  }
  const RenderedImage& render = frames_[v].render;
  double sum = 0;
  int count = 0;
  for (int y = 0; y < render.height; ++y) {
    for (int x = 0; x < render.width; ++x) {
      if (render.triangle[static_cast<std::size_t>(y) * render.width + x] < 0) continue;
      Eigen::Vector3d image;
      in.pyramid->Sample(0, x, y, &image, nullptr);
      sum += (render.Color(x, y).cast<double>() - image).squaredNorm();
      ++count;
    }
  }
  out.visible_face_pixels = count;
  out.image_rms = count > 0 ? std::sqrt(sum / (3.0 * count)) : 0.0;
  return out;
}

FitResult FitRun::Run() {
  const Clock::time_point start = Clock::now();
  FitResult result;
  for (std::size_t s = 0; s < options_.stages.size(); ++s) {
    const FitStage& stage = options_.stages[s];
    const Clock::time_point stage_start = Clock::now();
    const ColumnMap columns =
        ColumnMap::ForStage(model_, stage, static_cast<int>(inputs_.size()), grey_, options_.shared_focal_length);
    FitStageReport report;
    report.name = stage.name;
    const FitImageLevel& level = inputs_[0].pyramid->level(std::min(stage.pyramid_level, inputs_[0].coarsest_level));
    report.level_width = level.width;
    report.level_height = level.height;
    report.iterations = stage.iterations;
    if (stage.iterations > 0) {
      report.cost = options_.method == FitMethod::kGaussNewton ? RunGaussNewton(stage, static_cast<int>(s), columns)
                                                               : RunStochastic(stage, static_cast<int>(s), columns);
    }
    report.seconds = SecondsSince(stage_start);
    report.feature_error_px = FeatureError(state_, 0);
    if (stage.iterations > 0) {
      // The stage's terms apart, on its last samples: w_I E_I / sigma_I^2 and w_F E_F / sigma_F^2.
      FitStage image_only = stage, features_only = stage;
      image_only.weight_feature = 0;
      features_only.weight_image = 0;
      const ColumnMap none;
      NormalEquations image_eq(0, false), feature_eq(0, false);
      for (std::size_t v = 0; v < inputs_.size(); ++v) {
        const int view = static_cast<int>(v);
        AddViewRows(model_, state_, view, frames_[v], none, Weights(image_only, view), &image_eq);
        AddViewRows(model_, state_, view, frames_[v], none, Weights(features_only, view), &feature_eq);
      }
      image_eq.Finish();
      feature_eq.Finish();
      report.cost_image = image_eq.cost;
      report.cost_feature = feature_eq.cost;
    }
    result.stages.push_back(report);
    FitResult::Snapshot snap;
    snap.stage = stage.name;
    snap.shape = state_.shape.cast<float>();
    snap.color = state_.color.cast<float>();
    for (const FitViewState& v : state_.views) {
      snap.expression.push_back(v.expression.cast<float>());
      snap.render.push_back(v.Render());
    }
    result.snapshots.push_back(snap);
  }
  result.shape = state_.shape.cast<float>();
  result.color = state_.color.cast<float>();
  for (std::size_t v = 0; v < inputs_.size(); ++v) result.views.push_back(FinalView(static_cast<int>(v)));
  result.seconds = SecondsSince(start);
  return result;
}

double FitRun::Cost(const FitResult& result, int samples) {
  state_.shape = result.shape.cast<double>();
  state_.color = result.color.cast<double>();
  for (std::size_t v = 0; v < inputs_.size(); ++v) {
    state_.views[v].expression = result.views[v].expression.cast<double>();
    state_.views[v].render = ToFreeRender(result.views[v].render);
  }
  FitStage stage;
  stage.name = "evaluation";
  stage.pyramid_level = 0;
  stage.weight_image = 1;
  stage.weight_feature = 1;
  stage.pixel_samples = samples;
  PrepareFrames(stage, samples);
  const ColumnMap columns;
  return Linearize(state_, stage, columns, false).cost;
}

}  // namespace

double FitCost(const MorphableModel& model, const std::vector<FitView>& views, const FitResult& result,
               const FitOptions& options, int samples) {
  options.Check();
  if (views.empty() || result.views.size() != views.size()) throw OptionsError("FitCost: one result view per image");
  FitRun run(model, views, options, FitCallback());
  return run.Cost(result, samples);
}

bool IsIbugContourPoint(int ibug_id) { return ibug_id >= 0 && ibug_id <= 16 && ibug_id != 8; }

std::vector<FitFeaturePoint> ReadFeaturePoints(const std::string& path, int width_px, int height_px) {
  const Landmarks2D l = ReadLandmarks(path);
  std::vector<FitFeaturePoint> points;
  for (std::size_t i = 0; i < l.points.size(); ++i) {
    const Eigen::Vector2d& p = l.points[i];
    if (p.x() < -0.5 || p.y() < -0.5 || p.x() > width_px - 0.5 || p.y() > height_px - 0.5) {
      throw FormatError(path, "point " + std::to_string(l.ids[i]),
                        "inside the " + std::to_string(width_px) + " x " + std::to_string(height_px) + " image",
                        "(" + std::to_string(p.x()) + ", " + std::to_string(p.y()) + ")");
    }
    FitFeaturePoint f;
    f.ibug_id = l.ids[i];
    f.image_px = p;
    points.push_back(f);
  }
  return points;
}

Coefficients FitResult::CoefficientsOf(int view) const {
  Coefficients c;
  c.shape = shape;
  c.color = color;
  c.expression = views[view].expression;
  return c;
}

RenderParameters StandardStart(const MorphableModel& model, int width, int height, const FitOptions& options) {
  // The face region: the iBUG points the model knows, else the front half of the mean's skin.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  auto grow = [&](int v) {
    const Eigen::Vector3d p = model.shape_mean().segment<3>(3 * v).cast<double>();
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  };
  if (model.num_ibug68_known() >= 4) {
    for (int v : model.ibug68_vertices()) {
      if (v >= 0) grow(v);
    }
  } else {
    double z_mid = 0;
    for (int v = 0; v < model.num_vertices(); ++v) z_mid += model.shape_mean()[3 * v + 2];
    z_mid /= model.num_vertices();
    for (int v = 0; v < model.num_vertices(); ++v) {
      if (model.shape_mean()[3 * v + 2] > z_mid) grow(v);
    }
  }
  RenderParameters p;
  p.rotation_rad.setZero();
  p.focal_length_px = options.start_focal_factor * std::max(width, height);
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const double face_height_mm = std::max(hi.y() - lo.y(), 1.0);
  const double distance = p.focal_length_px * face_height_mm / (options.start_face_fill * height);
  p.translation_mm = Eigen::Vector3d(-centre.x(), -centre.y(), -distance - hi.z());
  return p;
}

FitResult FitModel(const MorphableModel& model, const std::vector<FitView>& views, const FitOptions& options,
                   const FitCallback& progress) {
  options.Check();
  if (views.empty()) throw OptionsError("FitModel: no images");
  FitRun run(model, views, options, progress);
  return run.Run();
}

}  // namespace mm
