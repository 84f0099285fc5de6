#include "runtime/texture/fit_record.h"

#include "formats/error.h"

namespace mm {

FitFile MakeFitRecord(const FitResult& fit, int view, int width_px, int height_px, const ExtractedTexture* texture,
                      const FitRecordSource& source) {
  if (view < 0 || view >= static_cast<int>(fit.views.size())) {
    throw OptionsError("fit record: view " + std::to_string(view) + " out of range (the fit has " +
                       std::to_string(fit.views.size()) + " view(s))");
  }
  const FitViewResult& v = fit.views[static_cast<std::size_t>(view)];
  FitFile file;
  file.model_path = source.model_path;
  file.model_sha256 = source.model_sha256;
  file.shape_coefficients = fit.shape.cast<double>();
  file.color_coefficients = fit.color.cast<double>();
  file.expression_coefficients = v.expression.cast<double>();
  file.render = v.render;
  file.render.light_direction.normalize();
  file.image_width = width_px;
  file.image_height = height_px;
  file.landmarks = v.landmarks;
  if (texture != nullptr) {
    if (static_cast<std::size_t>(texture->albedo.cols()) != texture->valid.size()) {
      throw OptionsError("fit record: the texture has " + std::to_string(texture->albedo.cols()) + " colours but " +
                         std::to_string(texture->valid.size()) + " validity flags");
    }
    file.extracted_texture = Eigen::Map<const Eigen::VectorXf>(texture->albedo.data(), texture->albedo.size());
    file.texture_valid = texture->valid;
  }
  file.image_cost = 3 * v.image_rms * v.image_rms;
  file.message = source.message;
  return file;
}

}  // namespace mm
