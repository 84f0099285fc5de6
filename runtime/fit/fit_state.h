// What a fit varies (seed paper section 3.1): alpha and beta shared by all images of the person, and per
// image gamma and the rendering parameters rho. The optimiser works on rho in a free form without
// constraints (fitter internals; tests use it too).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "formats/fit_file.h"
#include "runtime/fit/fit_options.h"
#include "runtime/model/morphable_model.h"

namespace mm {

// The free rendering parameters of one image, in this order. The light's direction is its elevation
// (towards +y) and azimuth (from +z towards +x); the focal length enters as its logarithm. The principal
// point, the specular weight and the shininess stay at their start values (section 3.1 does not fit them).
// clang-format off
enum FreeRenderParameter : int {
  kFreePitch = 0, kFreeYaw, kFreeRoll,
  kFreeTranslationX, kFreeTranslationY, kFreeTranslationZ,
  kFreeLogFocal,
  kFreeAmbientR, kFreeAmbientG, kFreeAmbientB,
  kFreeDirectionalR, kFreeDirectionalG, kFreeDirectionalB,
  kFreeLightElevation, kFreeLightAzimuth,
  kFreeContrast,
  kFreeGainR, kFreeGainG, kFreeGainB,
  kFreeOffsetR, kFreeOffsetG, kFreeOffsetB,
  kNumFreeRenderParameters
};
// clang-format on

using FreeRender = Eigen::Matrix<double, kNumFreeRenderParameters, 1>;
FreeRender ToFreeRender(const RenderParameters& p);
// `base` supplies the parameters that are not free.
RenderParameters FromFreeRender(const FreeRender& free, const RenderParameters& base);
// d light_direction / d (elevation, azimuth), 3 by 2.
Eigen::Matrix<double, 3, 2> LightDirectionJacobian(double elevation, double azimuth);

struct FitViewState {
  Eigen::VectorXd expression;  // gamma, #K_expression
  FreeRender render = FreeRender::Zero();
  RenderParameters base;  // the start: principal point, specular, shininess
  RenderParameters Render() const { return FromFreeRender(render, base); }
};

struct FitState {
  Eigen::VectorXd shape, color;  // alpha, beta
  std::vector<FitViewState> views;
  Coefficients CoefficientsOf(int view) const;
};

// Which entries of the state a stage varies, as columns of the normal equations.
struct ColumnMap {
  int num_columns = 0;
  int shape_start = 0, num_shape = 0;  // alpha_0.. alpha_{num_shape-1} -> columns shape_start..
  int color_start = 0, num_color = 0;
  struct View {
    int expression_start = 0, num_expression = 0;
    int render[kNumFreeRenderParameters];  // column or -1
  };
  std::vector<View> views;

  // `fixed_color_transform[v]`: view v's contrast and gains stay as they are (grey images).
  // `shared_focal`: one focal length column for all views (the frames of one camera).
  static ColumnMap ForStage(const MorphableModel& model, const FitStage& stage, int num_views,
                            const std::vector<bool>& grey_views, bool shared_focal = false);
};

// state + delta over the mapped columns, then ambient and directional light clamped to >= 0, gains to > 0.
void ApplyStep(const ColumnMap& columns, const Eigen::VectorXd& delta, FitState* state);

}  // namespace mm
