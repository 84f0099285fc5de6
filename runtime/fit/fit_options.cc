#include "runtime/fit/fit_options.h"

#include <cmath>

#include "formats/options.h"

namespace mm {

const char* FitMethodName(FitMethod method) { return method == FitMethod::kGaussNewton ? "gauss-newton" : "sgd"; }

FitMethod ParseFitMethod(const std::string& name) {
  if (name == "gauss-newton" || name == "gn") return FitMethod::kGaussNewton;
  if (name == "sgd") return FitMethod::kStochasticGradient;
  throw OptionsError("method \"" + name + "\": must be gauss-newton or sgd");
}

void FitStage::Check() const {
  const OptionChecker check("FitStage " + name);
  check.Require(pyramid_level >= 0 && pyramid_level <= 8, "pyramid_level", pyramid_level, "must be in 0..8");
  check.Require(iterations >= 0 && iterations <= 10000, "iterations", iterations, "must be in 0..10000");
  check.Require(num_shape >= 0, "num_shape", num_shape, "must be >= 0");
  check.Require(num_color >= 0, "num_color", num_color, "must be >= 0");
  check.Require(num_expression >= 0, "num_expression", num_expression, "must be >= 0");
  check.Require(std::isfinite(weight_image) && weight_image >= 0, "weight_image", weight_image,
                "must be finite and >= 0");
  check.Require(std::isfinite(weight_feature) && weight_feature >= 0, "weight_feature", weight_feature,
                "must be finite and >= 0");
  check.Require(weight_image == 0 || pixel_samples >= 1, "pixel_samples", pixel_samples,
                "must be >= 1 when weight_image > 0");
  check.Require(pixel_samples <= 1000000, "pixel_samples", pixel_samples, "must be <= 1000000");
  check.Require(!(num_color > 0 || fit_light || fit_color) || weight_image > 0, "weight_image", weight_image,
                "must be > 0 when colour, light or the colour transform are fitted (only E_I sees them)");
}

// The paper's schedule (section 3.1): feature points alone at first (w_I = 0), then the image term raised
// over a coarse level, more components as the levels get finer, and w_F falling towards zero at the end
// (to 0.5, not 0: on faces with little texture the image alone lets the feature points drift by about
// half a pixel; tests/runtime/fit/fitter_test.cc).
std::vector<FitStage> FitOptions::DefaultStages() {
  std::vector<FitStage> stages(5);
  stages[0] = {"features-pose", 2, 8, 0, 0, 0, true, true, false, false, 0.0, 1.0, 0};
  stages[1] = {"features-shape", 2, 6, 10, 0, 4, true, true, false, false, 0.0, 1.0, 0};
  stages[2] = {"coarse", 2, 8, 20, 10, 10, true, true, true, true, 1.0, 1.0, 1500};
  stages[3] = {"medium", 1, 8, 99, 99, 10, true, true, true, true, 1.0, 1.0, 2000};
  stages[4] = {"fine", 0, 6, 99, 99, 10, true, true, true, true, 1.0, 0.5, 2000};
  return stages;
}

void FitOptions::Check() const {
  const OptionChecker check("FitOptions");
  check.Require(!stages.empty(), "stages", stages.size(), "must have at least one stage");
  for (const FitStage& stage : stages) check.Nested("stages", stage);
  auto positive = [&](double value, const char* field) {
    check.Require(std::isfinite(value) && value > 0, field, value, "must be finite and > 0");
  };
  positive(sigma_image, "sigma_image");
  positive(effective_pixels, "effective_pixels");
  positive(huber_image, "huber_image");
  positive(sigma_feature_px, "sigma_feature_px");
  positive(sigma_rotation_rad, "sigma_rotation_rad");
  positive(sigma_translation_mm, "sigma_translation_mm");
  positive(sigma_log_focal, "sigma_log_focal");
  positive(sigma_light, "sigma_light");
  positive(sigma_light_angle_rad, "sigma_light_angle_rad");
  positive(sigma_contrast, "sigma_contrast");
  positive(sigma_gain, "sigma_gain");
  positive(sigma_offset, "sigma_offset");
  positive(prior_scale, "prior_scale");
  positive(start_focal_factor, "start_focal_factor");
  check.Require(start_face_fill > 0 && start_face_fill <= 1, "start_face_fill", start_face_fill, "must be in (0, 1]");
  check.Require(min_level_size_px >= 16, "min_level_size_px", min_level_size_px, "must be >= 16");
  positive(initial_damping, "initial_damping");
  positive(min_face_width_px, "min_face_width_px");
  check.Require(sgd_iterations_per_stage >= 1, "sgd_iterations_per_stage", sgd_iterations_per_stage, "must be >= 1");
  check.Require(sgd_pixel_samples >= 1, "sgd_pixel_samples", sgd_pixel_samples, "must be >= 1");
  check.Require(sgd_rerender_every >= 1, "sgd_rerender_every", sgd_rerender_every, "must be >= 1");
  positive(sgd_step, "sgd_step");
  positive(contour_radius_mm, "contour_radius_mm");
  check.Require(contour_cosine > 0 && contour_cosine < 1, "contour_cosine", contour_cosine, "must be in (0, 1)");
}

}  // namespace mm
