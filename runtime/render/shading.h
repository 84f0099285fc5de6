// Illumination and colour transform of the imaging model (seed paper section 3.1: "red, green, and blue
// intensities of ambient and parallel light for one light source, the direction of parallel light, color
// contrast, and gains and offsets of the three color channels"), per vertex, shared by the renderer (float)
// and the derivative code (double).
//
// The exact formula, for a vertex of albedo a (r,g,b), unit normal n and position q (camera frame):
//   l     = light_direction / |light_direction|           (towards the light)
//   d     = n . l,   v = -q / |q|                          (towards the camera)
//   r     = 2 d n - l,   s = r . v
//   spec  = specular * s^shininess  if d > 0 and s > 0, else 0          (Phong)
//   L_c   = (ambient_c + directional_c * max(0, d)) * a_c + directional_c * spec,   c in {r,g,b}
//   y     = 0.3 L_r + 0.59 L_g + 0.11 L_b                  (luminance)
//   I_c   = gain_c * (y + contrast * (L_c - y)) + offset_c
// Contrast 1 leaves colours unchanged, 0 gives grey. The specular term is white light (scaled by the
// directional intensity) and passes through the colour transform like the rest of the rendered light.
// Pixels interpolate the vertex colours I (Gouraud); because I is affine in L, interpolating before or
// after the colour transform is the same.
#pragma once

#include <Eigen/Core>
#include <cmath>

#include "formats/fit_file.h"
#include "runtime/render/camera.h"

namespace mm {

inline constexpr double kLuminanceWeights[3] = {0.3, 0.59, 0.11};

template <typename T>
struct ShadingParameters {
  Vec3<T> ambient, directional;
  Vec3<T> light;  // unit, camera frame
  T specular, shininess, contrast;
  Vec3<T> gains, offsets;

  static ShadingParameters From(const RenderParameters& p) {
    ShadingParameters s;
    s.ambient = p.ambient_rgb.cast<T>();
    s.directional = p.directional_rgb.cast<T>();
    const double len = p.light_direction.norm();
    s.light = (len > 0 ? Eigen::Vector3d(p.light_direction / len) : Eigen::Vector3d(0, 0, 1)).cast<T>();
    s.specular = T(p.specular);
    s.shininess = T(p.shininess);
    s.contrast = T(p.color_contrast);
    s.gains = p.gains.cast<T>();
    s.offsets = p.offsets.cast<T>();
    return s;
  }
};

// Rendered light L (before the colour transform) of one vertex; see the formula above.
template <typename T>
Vec3<T> IlluminateVertex(const Vec3<T>& albedo, const Vec3<T>& normal, const Vec3<T>& point,
                         const ShadingParameters<T>& s) {
  using std::pow;
  using std::sqrt;
  const T d = normal.dot(s.light);
  T spec = T(0);
  if (d > T(0) && s.specular != T(0)) {
    const T qn = sqrt(point.squaredNorm());
    if (qn > T(0)) {
      const T sv = -(T(2) * d * normal - s.light).dot(point) / qn;
      if (sv > T(0)) spec = s.specular * pow(sv, s.shininess);
    }
  }
  const T diffuse = d > T(0) ? d : T(0);
  return ((s.ambient + s.directional * diffuse).array() * albedo.array() + s.directional.array() * spec).matrix();
}

// The colour transform: gain_c * (y + contrast * (L_c - y)) + offset_c.
template <typename T>
Vec3<T> TransformColor(const Vec3<T>& light, const ShadingParameters<T>& s) {
  const T y =
      T(kLuminanceWeights[0]) * light[0] + T(kLuminanceWeights[1]) * light[1] + T(kLuminanceWeights[2]) * light[2];
  return (s.gains.array() * (y + s.contrast * (light.array() - y)) + s.offsets.array()).matrix();
}

template <typename T>
Vec3<T> ShadeVertex(const Vec3<T>& albedo, const Vec3<T>& normal, const Vec3<T>& point, const ShadingParameters<T>& s) {
  return TransformColor(IlluminateVertex(albedo, normal, point, s), s);
}

}  // namespace mm
