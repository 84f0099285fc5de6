// Options of analysis-by-synthesis fitting (seed paper section 3.1): the cost
//   E = w_I E_I / sigma_I^2 + w_F E_F / sigma_F^2 + E_P                              (eqs. 6, 7, 8)
// minimised in stages, coarse to fine over an image pyramid, with w_I = 0 in the first stages and w_F
// falling towards the end, over more components as the stages go on.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace mm {

// How each stage minimises E.
enum class FitMethod {
  // Levenberg-Marquardt on the Gauss-Newton normal equations of E, built from a new random subset of the
  // visible face pixels at every iteration (the default).
  kGaussNewton,
  // The paper's method: stochastic gradient descent on a few random pixels per iteration, with step
  // sizes scaled per parameter (here by a running estimate of the curvature, see fitter.cc).
  kStochasticGradient,
};
const char* FitMethodName(FitMethod method);        // "gauss-newton", "sgd"
FitMethod ParseFitMethod(const std::string& name);  // throws OptionsError

// One stage of the schedule.
struct FitStage {
  std::string name;
  int pyramid_level = 0;      // 0 = the full image, each level halves width and height
  int iterations = 5;         // Gauss-Newton iterations (SGD: see FitOptions::sgd_iterations_per_stage)
  int num_shape = 0;          // alpha_0 .. alpha_{n-1} are free (capped at the model's count)
  int num_color = 0;          // beta
  int num_expression = 0;     // gamma
  bool fit_pose = true;       // pitch, yaw, roll, translation
  bool fit_focal = true;      // focal length
  bool fit_light = false;     // ambient and directional r, g, b, the light's direction
  bool fit_color = false;     // colour contrast, gains and offsets
  double weight_image = 0;    // w_I
  double weight_feature = 1;  // w_F
  int pixel_samples = 1500;   // random visible face pixels per iteration for E_I (>= 1 when w_I > 0)

  void Check() const;
};

struct FitOptions {
  FitMethod method = FitMethod::kGaussNewton;
  std::vector<FitStage> stages = DefaultStages();

  // E_I: the model's colour mismatch per pixel (colour values 0..1; real images differ from the model by
  // about 0.1 RMS at convergence). The pixel sum of eq. (6) is estimated from the samples and scaled to
  // `effective_pixels` pixels, the same at every pyramid level: neighbouring pixels' residuals are
  // correlated (over patches of about 10 x 10 pixels of a 40,000-pixel face), so the image holds a few
  // hundred independent ones. With 4000 the image term distorts faces on real images (spikes at the
  // cheeks on the Mona Lisa) and drags the fit 5 to 8 px off its feature points.
  double sigma_image = 0.1;
  double effective_pixels = 400;
  // Residuals larger than this (colour distance) count linearly (Huber), so hair, occluders and the
  // background at the face's edge do not pull the fit.
  double huber_image = 0.15;
  // E_I over the face region alone (runtime/fit/fit_terms.h FaceRegion: our model is a whole head, and
  // photographs show hair, not the scans' skull, above the forehead); false: every visible model pixel
  // (renders of the model itself).
  bool image_face_region_only = true;
  // E_F: the uncertainty of a feature point, pixels of the full image.
  double sigma_feature_px = 2.0;
  // E_P: prior standard deviations of the rendering parameters (about the start values), eq. (8).
  double sigma_rotation_rad = 1.0;
  double sigma_translation_mm = 500;
  double sigma_log_focal = 0.7;        // of ln(focal length)
  double sigma_light = 0.5;            // ambient and directional intensities
  double sigma_light_angle_rad = 1.0;  // elevation and azimuth of the light's direction
  double sigma_contrast = 0.5;
  double sigma_gain = 0.5;
  double sigma_offset = 0.2;
  // Scales every coefficient prior (1 = eq. (8) with the model's sigma_i).
  double prior_scale = 1.0;

  // The standard start (no manual pre-alignment): frontal view of the mean face, its face region centred
  // on the optical axis and `start_face_fill` of the image height; focal length = start_focal_factor x
  // the larger image side.
  double start_focal_factor = 1.5;
  double start_face_fill = 0.55;

  // Lowest pyramid level kept: the level's smaller side stays >= this many pixels, and the face (the
  // width of its feature points) >= min_face_width_px; stages asking for a coarser level use that one.
  int min_level_size_px = 48;
  double min_face_width_px = 60;
  // Levenberg-Marquardt damping at the start of each stage (relative to the diagonal).
  double initial_damping = 1e-3;

  // The paper's method (method == kStochasticGradient).
  int sgd_iterations_per_stage = 400;
  int sgd_pixel_samples = 40;   // pixels per iteration (the paper: 40 triangles)
  int sgd_rerender_every = 20;  // iterations between z-buffer (visibility) updates
  double sgd_step = 0.1;        // relative step size

  // Contour feature points (iBUG 0..16 but the chin 8, and any point given as a contour point): a vertex
  // counts as on the occluding contour when |n . v| <= this (n normal, v direction to the camera).
  double contour_cosine = 0.2;
  // ... among the skin vertices within this distance of the point's own vertex in the mean face (on its
  // side of the midline).
  double contour_radius_mm = 35;

  // Several images from one camera (the frames of a video): one focal length for all of them, which
  // their different poses constrain better than one image does (views of the same size only).
  bool shared_focal_length = false;

  std::uint64_t seed = 1;  // pixel subsets (reproducible)

  static std::vector<FitStage> DefaultStages();
  void Check() const;
};

}  // namespace mm
