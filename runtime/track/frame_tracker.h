// Tracking one frame of a video (seed paper section 4.1): the person's shape and texture fixed, the
// camera, light and colour transform those of the first fit (no calibration), and per frame only the
// rigid pose and the first few mouth components of gamma vary. They minimise
//   E = E_I / sigma_I^2 + E_P                                                          (eqs. 6 and 8)
// with E_P about the previous frame's result (which is also the start): the pose and the mouth move
// little from one frame to the next. Coarse to fine over the frame's image pyramid, no feature points.
// Each iteration is a Levenberg-Marquardt step on a new random subset of the visible face pixels
// (runtime/fit: the same terms and derivatives as the fit of a still).
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "formats/fit_file.h"
#include "runtime/fit/fit_image.h"
#include "runtime/fit/fit_options.h"
#include "runtime/fit/fit_state.h"
#include "runtime/model/morphable_model.h"
#include "runtime/render/rasterizer.h"

namespace mm {

struct TrackStage {
  int pyramid_level = 0;    // 0 = the full frame, each level halves it
  int iterations = 2;       // Levenberg-Marquardt iterations (>= 1)
  int pixel_samples = 800;  // random visible face pixels per iteration (>= 50)
};

struct FrameTrackerOptions {
  // Coarse to fine; a level coarser than keeps the face min_face_width_px wide is replaced by the
  // finest level that does.
  std::vector<TrackStage> stages = {{2, 3, 600}, {1, 2, 800}, {0, 1, 1000}};
  double min_face_width_px = 40;
  int min_level_size_px = 32;
  // E_I as in FitOptions: colour values 0..1, Huber above huber_image, the pixel sum scaled to
  // effective_pixels.
  double sigma_image = 0.1;
  double effective_pixels = 400;
  double huber_image = 0.15;
  // Only surface points facing the camera count: the cosine between a vertex's normal and the direction
  // to the camera must be at least this. At the outline the model meets hair and background, and there a
  // face turned or drawn smaller than it is would pay less (the samples see only what the face covers).
  double min_view_cosine = 0.35;
  // Stratified samples: this fraction of each iteration's samples is drawn from the pixels of the mouth
  // (the vertices that the tracked components move by mouth_motion_mm or more at one sigma), the rest from
  // the other face pixels, each stratum weighted by its share of the face's pixels (the same E_I, less
  // noise in the mouth's coefficients, which only the mouth's few pixels see). 0 = uniform samples.
  double mouth_sample_fraction = 0.4;
  double mouth_motion_mm = 1.0;
  // E_P about the previous frame: standard deviations of the frame-to-frame change.
  double sigma_rotation_rad = 0.03;  // per angle
  double sigma_translation_mm = 10;  // per axis
  double sigma_mouth_change = 1.0;   // of each tracked gamma_i, in units of its model sigma_i
  // E_P about the neutral face (eq. 8): gamma_i over prior_scale * sigma_i.
  double prior_scale = 1.0;
  double initial_damping = 1e-3;
  std::uint64_t seed = 1;
  void Check() const;
};

// What a frame's tracking varies.
struct TrackPose {
  Eigen::Vector3d rotation_rad = Eigen::Vector3d::Zero();  // pitch, yaw, roll (RenderParameters)
  Eigen::Vector3d translation_mm = Eigen::Vector3d(0, 0, -1000);
  Eigen::VectorXd mouth;  // the tracked gamma_0 .. gamma_{K-1}
};

struct FrameTrackResult {
  TrackPose pose;
  // E_I per sample at the end (the mean Huber colour cost of one sample, sigma_I and the pixel scaling
  // left out), on the last iteration's samples at the finest stage: comparable between frames.
  double image_cost = 0;
  int visible_face_pixels = 0;  // face-region pixels of the final render at the finest stage's level,
                                // scaled to the full frame
  double seconds = 0;
};

class FrameTracker {
 public:
  // `person`: MorphableModel::Personalized (no shape or colour components, its expression components the
  // tracked ones). `camera`: the first fit's rendering parameters (pose ignored). Throws OptionsError for
  // invalid options or a person model with shape or colour components.
  FrameTracker(const MorphableModel& person, const RenderParameters& camera, const FrameTrackerOptions& options);

  // Tracks `frame` (8-bit BGR or grey) from `start`; E_P is centred on `start`.
  FrameTrackResult Track(const cv::Mat& frame, const TrackPose& start);
  // Tracks `frame` from a pyramid built already (FitImagePyramid(frame, levels, min side)).
  FrameTrackResult Track(const FitImagePyramid& pyramid, const TrackPose& start);
  // The pyramid Track builds (levels and size limits of the options).
  FitImagePyramid MakePyramid(const cv::Mat& frame) const;

  RenderParameters RenderOf(const TrackPose& pose) const;
  const MorphableModel& person() const { return person_; }
  int num_mouth() const { return person_.num_expression(); }

 private:
  double Iterate(const FitImagePyramid& pyramid, int level, int samples, const TrackPose& start, bool last,
                 FrameTrackResult* result);

  const MorphableModel& person_;
  RenderParameters camera_;
  FrameTrackerOptions options_;
  std::vector<std::uint8_t> region_, mouth_, sampled_, sampled_mouth_;
  ColumnMap columns_;  // pose and the tracked mouth components (no colour columns: grey frames alike)
  FitOptions prior_;   // E_P's sigmas about the previous frame
  Renderer renderer_;
  Instance instance_;
  FitState state_, start_;
  double damping_ = 1e-3;
  std::uint64_t frames_ = 0;
};

}  // namespace mm
