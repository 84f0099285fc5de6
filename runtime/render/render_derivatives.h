// Analytic derivatives of the imaging model for analysis-by-synthesis fitting (seed paper section 3.1):
// of a pixel's rendered colour (for E_I, eq. (6)) and of a vertex's image position (for E_F, eq. (7)) with
// respect to every shape (alpha), texture (beta) and expression (gamma) coefficient of eq. (5) and every
// rendering parameter rho of eq. (8).
//
// The values are computed in double with the same formulas as the renderer (runtime/render/camera.h,
// runtime/render/shading.h; vertex normals as in ComputeVertexNormals), so the renderer's float image agrees with
// them to float rounding. A pixel's colour is sum_k b_k I_k over the three vertices of the triangle the
// rasterizer found at the pixel centre (RenderedImage::triangle): the derivatives include the change of the
// perspective-correct barycentric weights b_k as the vertices move, and the change of each vertex's normal
// through all triangles around it. They hold while the pixel stays on that triangle (not exactly on an
// edge, not where the triangle changes occlusion) and ignore anti-aliasing.
#pragma once

#include <Eigen/Core>
#include <string>

#include "formats/fit_file.h"
#include "runtime/model/morphable_model.h"
#include "runtime/render/shading.h"

namespace mm {

// The rendering parameters rho as a vector (the columns of d_render below), in RenderParameters' field
// order: rotation_rad (pitch, yaw, roll), translation_mm (x, y, z), focal_length_px, principal_point_px
// (x, y), ambient_rgb, directional_rgb, light_direction (x, y, z; normalised inside, the derivatives are
// those of the unnormalised vector), specular, shininess, color_contrast, gains (r, g, b), offsets (r, g, b).
// clang-format off
enum RenderParameterIndex : int {
  kPitch = 0, kYaw, kRoll,
  kTranslationX, kTranslationY, kTranslationZ,
  kFocalLength,
  kPrincipalPointX, kPrincipalPointY,
  kAmbientR, kAmbientG, kAmbientB,
  kDirectionalR, kDirectionalG, kDirectionalB,
  kLightX, kLightY, kLightZ,
  kSpecular, kShininess, kContrast,
  kGainR, kGainG, kGainB,
  kOffsetR, kOffsetG, kOffsetB,
  kNumRenderParameters
};
// clang-format on

const char* RenderParameterName(int index);                           // e.g. "rotation_rad[1]"
Eigen::VectorXd PackRenderParameters(const RenderParameters& p);      // #kNumRenderParameters
RenderParameters UnpackRenderParameters(const Eigen::VectorXd& rho);  // throws OptionsError on wrong size

using Matrix2Xd = Eigen::Matrix<double, 2, Eigen::Dynamic>;
using Matrix3Xd = Eigen::Matrix<double, 3, Eigen::Dynamic>;

struct PixelColorJacobian {
  Eigen::Vector3d color = Eigen::Vector3d::Zero();  // r,g,b of the pixel
  Matrix3Xd d_shape;                                // 3 by #K_shape
  Matrix3Xd d_color;                                // 3 by #K_color
  Matrix3Xd d_expression;                           // 3 by #K_expression
  Matrix3Xd d_render;                               // 3 by kNumRenderParameters
};

// Colour of the pixel centre (x, y) (pixels, as in RenderedImage) rendered from triangle `triangle_id`
// at image size width x height; derivatives only when `with_derivatives`. Throws OptionsError when the
// triangle id is out of range, a vertex is closer than 1e-9 mm to the camera plane or the triangle is
// degenerate in the image.
PixelColorJacobian PixelColorDerivatives(const MorphableModel& model, const Coefficients& coefficients,
                                         const RenderParameters& params, int width, int height, double x, double y,
                                         int triangle_id, bool with_derivatives = true);

struct VertexImageJacobian {
  Eigen::Vector2d image_px = Eigen::Vector2d::Zero();  // (u, v) of runtime/render/camera.h
  double depth_mm = 0;
  Matrix2Xd d_shape;       // 2 by #K_shape
  Matrix2Xd d_expression;  // 2 by #K_expression
  Matrix2Xd d_render;      // 2 by kNumRenderParameters (zero for the light and colour parameters)
};

// Vertex colour I of runtime/render/shading.h and its Jacobians w.r.t. the camera-frame normal n and
// position q, the albedo, and the 18 light and colour parameters kAmbientR .. kOffsetB (columns in that
// order; the light direction's are those of the unnormalised vector).
struct ShadedVertexJacobian {
  Eigen::Vector3d color = Eigen::Vector3d::Zero();
  Eigen::Matrix3d d_normal, d_point, d_albedo;
  Eigen::Matrix<double, 3, 18> d_light;
};
ShadedVertexJacobian ShadeVertexDerivatives(const Eigen::Vector3d& albedo, const Eigen::Vector3d& normal,
                                            const Eigen::Vector3d& point, const RenderParameters& params,
                                            const ShadingParameters<double>& shading, bool with_derivatives = true);

// The image position p_k of eq. (7) of one vertex and its derivatives (they do not depend on beta).
VertexImageJacobian VertexImageDerivatives(const MorphableModel& model, const Coefficients& coefficients,
                                           const RenderParameters& params, int width, int height, int vertex_id,
                                           bool with_derivatives = true);

}  // namespace mm
