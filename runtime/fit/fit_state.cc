#include "runtime/fit/fit_state.h"

#include <algorithm>
#include <cmath>

namespace mm {

FreeRender ToFreeRender(const RenderParameters& p) {
  FreeRender f;
  f.segment<3>(kFreePitch) = p.rotation_rad;
  f.segment<3>(kFreeTranslationX) = p.translation_mm;
  f[kFreeLogFocal] = std::log(p.focal_length_px);
  f.segment<3>(kFreeAmbientR) = p.ambient_rgb;
  f.segment<3>(kFreeDirectionalR) = p.directional_rgb;
  const Eigen::Vector3d l = p.light_direction.normalized();
  f[kFreeLightElevation] = std::asin(std::clamp(l.y(), -1.0, 1.0));
  f[kFreeLightAzimuth] = std::atan2(l.x(), l.z());
  f[kFreeContrast] = p.color_contrast;
  f.segment<3>(kFreeGainR) = p.gains;
  f.segment<3>(kFreeOffsetR) = p.offsets;
  return f;
}

RenderParameters FromFreeRender(const FreeRender& f, const RenderParameters& base) {
  RenderParameters p = base;
  p.rotation_rad = f.segment<3>(kFreePitch);
  p.translation_mm = f.segment<3>(kFreeTranslationX);
  p.focal_length_px = std::exp(f[kFreeLogFocal]);
  p.ambient_rgb = f.segment<3>(kFreeAmbientR);
  p.directional_rgb = f.segment<3>(kFreeDirectionalR);
  const double e = f[kFreeLightElevation], a = f[kFreeLightAzimuth];
  p.light_direction = Eigen::Vector3d(std::cos(e) * std::sin(a), std::sin(e), std::cos(e) * std::cos(a));
  p.color_contrast = f[kFreeContrast];
  p.gains = f.segment<3>(kFreeGainR);
  p.offsets = f.segment<3>(kFreeOffsetR);
  return p;
}

Eigen::Matrix<double, 3, 2> LightDirectionJacobian(double e, double a) {
  Eigen::Matrix<double, 3, 2> j;
  j << -std::sin(e) * std::sin(a), std::cos(e) * std::cos(a),  //
      std::cos(e), 0,                                          //
      -std::sin(e) * std::cos(a), -std::cos(e) * std::sin(a);
  return j;
}

Coefficients FitState::CoefficientsOf(int view) const {
  Coefficients c;
  c.shape = shape.cast<float>();
  c.color = color.cast<float>();
  c.expression = views[view].expression.cast<float>();
  return c;
}

ColumnMap ColumnMap::ForStage(const MorphableModel& model, const FitStage& stage, int num_views,
                              const std::vector<bool>& grey_views, bool shared_focal) {
  ColumnMap m;
  int next = 0;
  m.shape_start = next;
  m.num_shape = std::min(stage.num_shape, model.num_shape());
  next += m.num_shape;
  m.color_start = next;
  m.num_color = std::min(stage.num_color, model.num_color());
  next += m.num_color;
  m.views.resize(num_views);
  for (int v = 0; v < num_views; ++v) {
    View& view = m.views[v];
    view.expression_start = next;
    view.num_expression = std::min(stage.num_expression, model.num_expression());
    next += view.num_expression;
    for (int i = 0; i < kNumFreeRenderParameters; ++i) {
      bool on = false;
      if (i <= kFreeTranslationZ)
        on = stage.fit_pose;
      else if (i == kFreeLogFocal)
        on = stage.fit_focal;
      else if (i <= kFreeLightAzimuth)
        on = stage.fit_light;
      else if (i <= kFreeGainB)
        on = stage.fit_color && !grey_views[v];
      else
        on = stage.fit_color;
      if (on && i == kFreeLogFocal && shared_focal && v > 0)
        view.render[i] = m.views[0].render[i];
      else
        view.render[i] = on ? next++ : -1;
    }
  }
  m.num_columns = next;
  return m;
}

void ApplyStep(const ColumnMap& columns, const Eigen::VectorXd& delta, FitState* state) {
  state->shape.head(columns.num_shape) += delta.segment(columns.shape_start, columns.num_shape);
  state->color.head(columns.num_color) += delta.segment(columns.color_start, columns.num_color);
  for (std::size_t v = 0; v < columns.views.size(); ++v) {
    const ColumnMap::View& view = columns.views[v];
    FitViewState& s = state->views[v];
    s.expression.head(view.num_expression) += delta.segment(view.expression_start, view.num_expression);
    for (int i = 0; i < kNumFreeRenderParameters; ++i) {
      if (view.render[i] >= 0) s.render[i] += delta[view.render[i]];
    }
    // Light intensities stay >= 0 and gains > 0 (the file format's and the imaging model's ranges).
    for (int c = 0; c < 3; ++c) {
      s.render[kFreeAmbientR + c] = std::max(0.0, s.render[kFreeAmbientR + c]);
      s.render[kFreeDirectionalR + c] = std::max(0.0, s.render[kFreeDirectionalR + c]);
      s.render[kFreeGainR + c] = std::max(1e-3, s.render[kFreeGainR + c]);
    }
  }
}

}  // namespace mm
