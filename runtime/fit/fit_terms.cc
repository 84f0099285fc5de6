#include "runtime/fit/fit_terms.h"

#include <algorithm>
#include <cmath>

#include "runtime/render/camera.h"
#include "runtime/render/render_derivatives.h"

namespace mm {

namespace {

constexpr int kBatchRows = 384;

using Matrix3Xd = Eigen::Matrix<double, 3, Eigen::Dynamic>;
using Matrix2Xd = Eigen::Matrix<double, 2, Eigen::Dynamic>;

// Position of vertex v (model frame) for the state's coefficients, and the vertex's rows of the bases.
Eigen::Vector3d VertexPosition(const MorphableModel& model, const FitState& state, int view, int v) {
  Eigen::Vector3d p = model.shape_mean().segment<3>(3 * v).cast<double>();
  const int ks = static_cast<int>(state.shape.size()), ke = static_cast<int>(state.views[view].expression.size());
  if (ks > 0) p += model.shape_basis().middleRows<3>(3 * v).leftCols(ks).cast<double>() * state.shape;
  if (ke > 0)
    p += model.expression_basis().middleRows<3>(3 * v).leftCols(ke).cast<double>() * state.views[view].expression;
  return p;
}

Eigen::Vector3d VertexAlbedo(const MorphableModel& model, const FitState& state, int v) {
  Eigen::Vector3d a = model.color_mean().segment<3>(3 * v).cast<double>();
  const int kc = static_cast<int>(state.color.size());
  if (kc > 0) a += model.color_basis().middleRows<3>(3 * v).leftCols(kc).cast<double>() * state.color;
  return a;
}

// The camera of one view at one level.
struct ViewCamera {
  Eigen::Matrix3d r, dr[3];
  Eigen::Vector3d t;
  double f = 1;
  Eigen::Vector2d center;
  RenderParameters params;
  ShadingParameters<double> shading;
  Eigen::Matrix<double, 3, 2> dlight;  // d light / d (elevation, azimuth)

  ViewCamera(const FitViewState& s, int width, int height) {
    params = s.Render();
    r = RotationFromAngles<double>(params.rotation_rad, dr);
    t = params.translation_mm;
    f = params.focal_length_px;
    center = ImageCenter(params, width, height);
    shading = ShadingParameters<double>::From(params);
    dlight = LightDirectionJacobian(s.render[kFreeLightElevation], s.render[kFreeLightAzimuth]);
  }
};

// d (u, v) / d q.
Eigen::Matrix<double, 2, 3> ProjectionJacobian2(const Eigen::Vector3d& q, double f) {
  const double w = -q.z();
  Eigen::Matrix<double, 2, 3> j;
  j << f / w, 0, f * q.x() / (w * w), 0, -f / w, -f * q.y() / (w * w);
  return j;
}

// Columns of the geometric parameters: -A (d image / d q) through alpha, gamma, pose, focal.
template <int Rows>
void PutGeometry(const MorphableModel& model, const ColumnMap& columns, int view, const int* vertex,
                 const double* weight, int count, const Eigen::Matrix<double, Rows, 3>& a, const ViewCamera& cam,
                 const Eigen::Vector3d& x, const Eigen::Matrix<double, Rows, 1>& d_logf,
                 Eigen::Ref<Eigen::MatrixXd> j) {
  const ColumnMap::View& cv = columns.views[view];
  const Eigen::Matrix<double, Rows, 3> ar = a * cam.r;
  if (columns.num_shape > 0 || cv.num_expression > 0) {
    Matrix3Xd sb = Matrix3Xd::Zero(3, columns.num_shape), ub = Matrix3Xd::Zero(3, cv.num_expression);
    for (int k = 0; k < count; ++k) {
      if (columns.num_shape > 0)
        sb += weight[k] * model.shape_basis().middleRows<3>(3 * vertex[k]).leftCols(columns.num_shape).cast<double>();
      if (cv.num_expression > 0)
        ub += weight[k] *
              model.expression_basis().middleRows<3>(3 * vertex[k]).leftCols(cv.num_expression).cast<double>();
    }
    if (columns.num_shape > 0) j.middleCols(columns.shape_start, columns.num_shape) += ar * sb;
    if (cv.num_expression > 0) j.middleCols(cv.expression_start, cv.num_expression) += ar * ub;
  }
  for (int i = 0; i < 3; ++i) {
    if (cv.render[kFreePitch + i] >= 0) j.col(cv.render[kFreePitch + i]) += a * (cam.dr[i] * x);
    if (cv.render[kFreeTranslationX + i] >= 0) j.col(cv.render[kFreeTranslationX + i]) += a.col(i);
  }
  if (cv.render[kFreeLogFocal] >= 0) j.col(cv.render[kFreeLogFocal]) += d_logf;
}

// d colour / d (light and colour transform) of the 18 columns of ShadedVertexJacobian::d_light, mapped.
void PutShading(const ColumnMap::View& cv, const Eigen::Matrix<double, 3, 18>& d_light, const ViewCamera& cam,
                Eigen::Ref<Eigen::MatrixXd> j) {
  for (int c = 0; c < 3; ++c) {
    if (cv.render[kFreeAmbientR + c] >= 0) j.col(cv.render[kFreeAmbientR + c]) += d_light.col(c);
    if (cv.render[kFreeDirectionalR + c] >= 0) j.col(cv.render[kFreeDirectionalR + c]) += d_light.col(3 + c);
    if (cv.render[kFreeGainR + c] >= 0) j.col(cv.render[kFreeGainR + c]) += d_light.col(12 + c);
    if (cv.render[kFreeOffsetR + c] >= 0) j.col(cv.render[kFreeOffsetR + c]) += d_light.col(15 + c);
  }
  if (cv.render[kFreeLightElevation] >= 0) {
    const Eigen::Matrix<double, 3, 2> dl = d_light.middleCols<3>(6) * cam.dlight;
    j.col(cv.render[kFreeLightElevation]) += dl.col(0);
    j.col(cv.render[kFreeLightAzimuth]) += dl.col(1);
  }
  if (cv.render[kFreeContrast] >= 0) j.col(cv.render[kFreeContrast]) += d_light.col(11);
}

void AddSampleRows(const MorphableModel& model, const FitState& state, int view, const ViewFrame& frame,
                   const ViewCamera& cam, const ColumnMap& columns, const SurfaceSample& sample,
                   const TermWeights& weights, NormalEquations* eq, bool jacobian) {
  int vertex[3];
  Eigen::Vector3d x = Eigen::Vector3d::Zero(), model_color = Eigen::Vector3d::Zero();
  ShadedVertexJacobian shaded[3];
  for (int k = 0; k < 3; ++k) {
    vertex[k] = model.triangles()(k, sample.triangle);
    const Eigen::Vector3d p = VertexPosition(model, state, view, vertex[k]);
    x += sample.barycentric[k] * p;
    const Eigen::Vector3d n = cam.r * frame.normals.col(vertex[k]).cast<double>();
    shaded[k] = ShadeVertexDerivatives(VertexAlbedo(model, state, vertex[k]), n, cam.r * p + cam.t, cam.params,
                                       cam.shading, jacobian);
    model_color += sample.barycentric[k] * shaded[k].color;
  }
  const Eigen::Vector3d q = cam.r * x + cam.t;
  if (!(-q.z() > 1e-6)) return;
  const Eigen::Vector3d uvw = ProjectToImage<double>(q, cam.f, cam.center.x(), cam.center.y());
  Eigen::Vector3d image_color;
  Eigen::Matrix<double, 3, 2> grad;
  if (!frame.pyramid->Sample(frame.level, uvw.x(), uvw.y(), &image_color, &grad)) return;
  const Eigen::Vector3d r = model_color - image_color;
  // Huber: rows scaled so that r^T r is the Huber cost (IRLS weight for the Jacobian).
  const double norm = r.norm();
  double w = weights.image;
  if (norm > weights.huber) w *= weights.huber / norm * (2 - weights.huber / norm);
  const double sw = std::sqrt(w);
  const int row = eq->AddRows(3);
  eq->Residuals(row, 3) = sw * r;
  if (!jacobian) return;
  Eigen::Ref<Eigen::MatrixXd> j = eq->Jacobian(row, 3);
  const Eigen::Matrix3d a = -grad * ProjectionJacobian2(q, cam.f);
  const Eigen::Vector3d d_logf = -grad * Eigen::Vector2d(cam.f * q.x() / uvw.z(), -cam.f * q.y() / uvw.z());
  const double bary[3] = {sample.barycentric[0], sample.barycentric[1], sample.barycentric[2]};
  PutGeometry<3>(model, columns, view, vertex, bary, 3, a, cam, x, d_logf, j);
  const ColumnMap::View& cv = columns.views[view];
  Eigen::Matrix<double, 3, 18> d_light = Eigen::Matrix<double, 3, 18>::Zero();
  for (int k = 0; k < 3; ++k) {
    const double b = sample.barycentric[k];
    d_light += b * shaded[k].d_light;
    const Eigen::Vector3d n = frame.normals.col(vertex[k]).cast<double>();
    for (int i = 0; i < 3; ++i) {
      if (cv.render[kFreePitch + i] >= 0) j.col(cv.render[kFreePitch + i]) += b * shaded[k].d_normal * (cam.dr[i] * n);
    }
    if (columns.num_color > 0) {
      j.middleCols(columns.color_start, columns.num_color) +=
          b * shaded[k].d_albedo *
          model.color_basis().middleRows<3>(3 * vertex[k]).leftCols(columns.num_color).cast<double>();
    }
  }
  PutShading(cv, d_light, cam, j);
  j *= sw;
}

void AddFeatureRows(const MorphableModel& model, const FitState& state, int view, const ViewCamera& cam,
                    const ColumnMap& columns, const FeatureMatch& feature, double weight, NormalEquations* eq,
                    bool jacobian) {
  const Eigen::Vector3d p = VertexPosition(model, state, view, feature.vertex);
  const Eigen::Vector3d q = cam.r * p + cam.t;
  if (!(-q.z() > 1e-6)) return;
  const Eigen::Vector3d uvw = ProjectToImage<double>(q, cam.f, cam.center.x(), cam.center.y());
  const double sw = std::sqrt(weight);
  const int row = eq->AddRows(2);
  eq->Residuals(row, 2) = sw * (uvw.head<2>() - feature.image_px);
  if (!jacobian) return;
  Eigen::Ref<Eigen::MatrixXd> j = eq->Jacobian(row, 2);
  const Eigen::Matrix<double, 2, 3> a = ProjectionJacobian2(q, cam.f);
  const Eigen::Vector2d d_logf(cam.f * q.x() / uvw.z(), -cam.f * q.y() / uvw.z());
  const double one = 1;
  PutGeometry<2>(model, columns, view, &feature.vertex, &one, 1, a, cam, p, d_logf, j);
  j *= sw;
}

}  // namespace

NormalEquations::NormalEquations(int num_columns, bool with_jacobian) : with_jacobian_(with_jacobian) {
  if (with_jacobian_) {
    hessian.setZero(num_columns, num_columns);
    batch_j_.resize(kBatchRows, num_columns);
  }
  gradient.setZero(num_columns);
  batch_r_.resize(kBatchRows);
}

int NormalEquations::AddRows(int rows) {
  if (used_ + rows > kBatchRows) Flush();
  const int start = used_;
  batch_r_.segment(start, rows).setZero();
  if (with_jacobian_) batch_j_.middleRows(start, rows).setZero();
  used_ += rows;
  return start;
}

void NormalEquations::Flush() {
  if (used_ == 0) return;
  const auto r = batch_r_.head(used_);
  cost += r.squaredNorm();
  if (with_jacobian_) {
    const auto j = batch_j_.topRows(used_);
    hessian.selfadjointView<Eigen::Lower>().rankUpdate(j.transpose());
    gradient.noalias() += j.transpose() * r;
  }
  used_ = 0;
}

void NormalEquations::Finish() {
  Flush();
  if (with_jacobian_) hessian.triangularView<Eigen::StrictlyUpper>() = hessian.transpose();
}

void DrawSamples(const RenderedImage& render, const Eigen::Matrix3Xi& triangles,
                 const std::vector<std::uint8_t>& region, int count, std::mt19937_64* rng,
                 std::vector<SurfaceSample>* out) {
  out->clear();
  std::vector<int> covered;
  covered.reserve(render.triangle.size() / 4);
  for (std::size_t i = 0; i < render.triangle.size(); ++i) {
    const int t = render.triangle[i];
    if (t >= 0 && (region.empty() || region[triangles(0, t)])) covered.push_back(static_cast<int>(i));
  }
  if (covered.empty()) return;
  std::uniform_int_distribution<std::size_t> pick(0, covered.size() - 1);
  out->reserve(count);
  for (int s = 0; s < count; ++s) {
    const int i = covered[pick(*rng)];
    SurfaceSample sample;
    sample.triangle = render.triangle[i];
    sample.barycentric =
        Eigen::Vector3d(render.barycentric[3 * i], render.barycentric[3 * i + 1], render.barycentric[3 * i + 2]);
    out->push_back(sample);
  }
}

std::vector<std::uint8_t> FaceRegion(const MorphableModel& model) {
  const std::vector<int>& ids = model.ibug68_vertices();
  auto at = [&](int id) { return model.shape_mean().segment<3>(3 * ids[id]); };
  bool known = ids[0] >= 0 && ids[8] >= 0 && ids[16] >= 0;
  for (int id = 17; id <= 26; ++id) known = known && ids[id] >= 0;
  if (!known) return {};
  float brow_y = at(17).y();
  for (int id = 18; id <= 26; ++id) brow_y = std::max(brow_y, at(id).y());
  const float y_min = at(8).y() - 5, y_max = brow_y + 30, z_min = std::min(at(0).z(), at(16).z());
  const float x_max = std::max(std::abs(at(0).x()), std::abs(at(16).x()));
  std::vector<std::uint8_t> region(model.num_vertices(), 0);
  for (int v = 0; v < model.num_vertices(); ++v) {
    const Eigen::Vector3f p = model.shape_mean().segment<3>(3 * v);
    region[v] = p.y() >= y_min && p.y() <= y_max && p.z() >= z_min && std::abs(p.x()) <= x_max ? 1 : 0;
  }
  return region;
}

void AddViewRows(const MorphableModel& model, const FitState& state, int view, const ViewFrame& frame,
                 const ColumnMap& columns, const TermWeights& weights, NormalEquations* eq) {
  const bool jacobian = eq->with_jacobian();
  if (weights.image > 0) {
    const FitImageLevel& level = frame.pyramid->level(frame.level);
    FitViewState level_state = state.views[view];
    level_state.base =
        LevelParameters(state.views[view].Render(), frame.pyramid->width(), frame.pyramid->height(), level);
    level_state.render[kFreeLogFocal] += std::log(level.scale);
    const ViewCamera cam(level_state, level.width, level.height);
    for (const SurfaceSample& sample : frame.samples) {
      AddSampleRows(model, state, view, frame, cam, columns, sample, weights, eq, jacobian);
    }
  }
  if (weights.feature > 0) {
    const ViewCamera cam(state.views[view], frame.pyramid->width(), frame.pyramid->height());
    for (const FeatureMatch& feature : frame.features) {
      AddFeatureRows(model, state, view, cam, columns, feature, weights.feature, eq, jacobian);
    }
  }
}

void AddPriorRows(const MorphableModel& model, const FitState& state, const FitState& start, const ColumnMap& columns,
                  const FitOptions& options, NormalEquations* eq) {
  const bool jacobian = eq->with_jacobian();
  auto add = [&](int column, double value, double sigma) {
    const int row = eq->AddRows(1);
    eq->Residuals(row, 1)[0] = value / sigma;
    if (jacobian) eq->Jacobian(row, 1)(0, column) = 1 / sigma;
  };
  const double s = options.prior_scale;
  for (int i = 0; i < columns.num_shape; ++i) add(columns.shape_start + i, state.shape[i], s * model.shape_stddev()[i]);
  for (int i = 0; i < columns.num_color; ++i) add(columns.color_start + i, state.color[i], s * model.color_stddev()[i]);
  for (std::size_t v = 0; v < columns.views.size(); ++v) {
    const ColumnMap::View& cv = columns.views[v];
    for (int i = 0; i < cv.num_expression; ++i) {
      add(cv.expression_start + i, state.views[v].expression[i], s * model.expression_stddev()[i]);
    }
    for (int i = 0; i < kNumFreeRenderParameters; ++i) {
      if (cv.render[i] < 0) continue;
      double sigma = options.sigma_offset;
      if (i <= kFreeRoll)
        sigma = options.sigma_rotation_rad;
      else if (i <= kFreeTranslationZ)
        sigma = options.sigma_translation_mm;
      else if (i == kFreeLogFocal)
        sigma = options.sigma_log_focal;
      else if (i <= kFreeDirectionalB)
        sigma = options.sigma_light;
      else if (i <= kFreeLightAzimuth)
        sigma = options.sigma_light_angle_rad;
      else if (i == kFreeContrast)
        sigma = options.sigma_contrast;
      else if (i <= kFreeGainB)
        sigma = options.sigma_gain;
      add(cv.render[i], state.views[v].render[i] - start.views[v].render[i], sigma);
    }
  }
}

}  // namespace mm
