// The terms of the fitting cost as weighted least-squares rows (fitter internals, exposed for tests):
//   E_I (eq. 6): for a surface point x sampled at a visible face pixel (triangle, barycentric weights
//   fixed for the iteration), the model colour there (Gouraud-interpolated vertex colours, as the renderer)
//   minus the input image's colour at x's projection. The derivatives go through the projection and the
//   image gradient (how the face moves over the image) and through the shading (normals rotate with the
//   pose; the vertex normals' change with alpha and gamma is left out of the Jacobian, the positions' is
//   not).
//   E_F (eq. 7): the projection of a feature point's vertex minus the given image point.
//   E_P (eq. 8): coefficients over their sigma, free rendering parameters about their start values.
#pragma once

#include <Eigen/Core>
#include <random>
#include <vector>

#include "runtime/fit/fit_image.h"
#include "runtime/fit/fit_state.h"
#include "runtime/render/rasterizer.h"
#include "runtime/render/shading.h"

namespace mm {

// Accumulates J^T J, J^T r and r^T r of pre-weighted rows in batches.
class NormalEquations {
 public:
  explicit NormalEquations(int num_columns, bool with_jacobian);
  // Reserves `rows` rows (set to zero) and returns the first; write them through Residuals() and Jacobian()
  // (the latter only with_jacobian) before the next AddRows.
  int AddRows(int rows);
  Eigen::VectorXd::SegmentReturnType Residuals(int start, int rows) { return batch_r_.segment(start, rows); }
  Eigen::MatrixXd::RowsBlockXpr Jacobian(int start, int rows) { return batch_j_.middleRows(start, rows); }
  bool with_jacobian() const { return with_jacobian_; }
  void Finish();
  Eigen::MatrixXd hessian;   // J^T J (both triangles filled after Finish)
  Eigen::VectorXd gradient;  // J^T r
  double cost = 0;           // r^T r
 private:
  void Flush();
  bool with_jacobian_;
  Eigen::MatrixXd batch_j_;
  Eigen::VectorXd batch_r_;
  int used_ = 0;
};

struct SurfaceSample {
  int triangle = -1;
  Eigen::Vector3d barycentric = Eigen::Vector3d::Zero();
};

struct FeatureMatch {
  int vertex = -1;
  Eigen::Vector2d image_px = Eigen::Vector2d::Zero();  // full-image pixels
};

// One image in one iteration: its pyramid level, the z-buffer of the current face there, the samples
// drawn from its visible face pixels and the feature points' current vertices.
struct ViewFrame {
  const FitImagePyramid* pyramid = nullptr;
  int level = 0;
  Eigen::Matrix3Xf normals;  // model frame, of the current instance
  RenderedImage render;      // at the level
  std::vector<SurfaceSample> samples;
  int visible_face_pixels = 0;
  std::vector<FeatureMatch> features;
};

// Draws `count` samples (with replacement) among the rendered image's covered pixels whose triangle has
// its first vertex in `region` (#N flags; empty = every vertex).
void DrawSamples(const RenderedImage& render, const Eigen::Matrix3Xi& triangles,
                 const std::vector<std::uint8_t>& region, int count, std::mt19937_64* rng,
                 std::vector<SurfaceSample>* out);

// The face region of the image term (the paper's model is a face, ours a whole head from cylindrical
// scans: hair, ears, neck and the back of the head would compare the model with hair and background):
// from the model's iBUG points, the vertices of the mean face between 5 mm below the chin (8) and 30 mm
// above the brows (17..26), in front of the jaw line's ends (0, 16) and within their width. All vertices
// when the model does not know those points.
std::vector<std::uint8_t> FaceRegion(const MorphableModel& model);

struct TermWeights {
  double image = 0;  // w_I * effective_pixels / (#samples * sigma_I^2)
  double huber = 0.15;
  double feature = 0;  // w_F / sigma_F^2
};

// Adds the rows of E_I and E_F of one view; returns nothing, the cost is in `eq`.
void AddViewRows(const MorphableModel& model, const FitState& state, int view, const ViewFrame& frame,
                 const ColumnMap& columns, const TermWeights& weights, NormalEquations* eq);

// Adds E_P for the mapped columns: coefficients over prior_scale * sigma_i, free rendering parameters about
// `start` over the sigmas of `options`.
void AddPriorRows(const MorphableModel& model, const FitState& state, const FitState& start, const ColumnMap& columns,
                  const FitOptions& options, NormalEquations* eq);

}  // namespace mm
