// Illumination-corrected texture extraction (end of seed paper section 3.1): at every visible vertex the
// fitted light and colour transform are inverted on the image's colour, which gives the surface's own
// colour there; it is weighted by the angle between the surface normal and the viewing direction, and the
// model's colour (beta) is kept where the surface is hidden or seen at a grazing angle. With several images
// their contributions are pasted into one texture by those weights.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "formats/fit_file.h"
#include "runtime/model/morphable_model.h"

namespace mm {

struct TextureOptions {
  // Weight of a vertex = smoothstep(grazing_cosine, full_cosine, cos(angle between normal and view)).
  double grazing_cosine = 0.25;  // at or below: the model's colour
  double full_cosine = 0.6;      // at or above: the image's colour alone
  // Colour contrasts below this cannot be inverted per channel (a grey image): the image gives the
  // brightness, the model the hue.
  double min_contrast = 0.05;
  void Check() const;
};

// One fitted image: the coefficients and rendering parameters of its fit, and the image (8-bit BGR, BGRA
// or grey, or CV_32FC3 r, g, b).
struct TextureView {
  Coefficients coefficients;
  RenderParameters render;
  cv::Mat image;
};

struct ExtractedTexture {
  Eigen::Matrix3Xf albedo;          // 3 by #N, r, g, b reflectance
  std::vector<std::uint8_t> valid;  // #N: 1 where some image contributed
  Eigen::VectorXf weight;           // #N: the summed weights of the images (0 = the model's colour)
};

// Throws OptionsError for invalid options, no views or an empty image.
ExtractedTexture ExtractTexture(const MorphableModel& model, const std::vector<TextureView>& views,
                                const TextureOptions& options = TextureOptions());

// The surface colour a of one vertex seen as `observed` (r, g, b) with unit normal `normal_cam` and
// position `point_cam` (camera frame): the inverse of runtime/render/shading.h's ShadeVertex for `params`.
// `model_albedo` gives the hue when the contrast is below min_contrast.
Eigen::Vector3d InvertShading(const Eigen::Vector3d& observed, const Eigen::Vector3d& normal_cam,
                              const Eigen::Vector3d& point_cam, const RenderParameters& params,
                              const Eigen::Vector3d& model_albedo, double min_contrast);

}  // namespace mm
