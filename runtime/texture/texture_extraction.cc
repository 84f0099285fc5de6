#include "runtime/texture/texture_extraction.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "formats/options.h"
#include "runtime/fit/fit_image.h"
#include "runtime/render/camera.h"
#include "runtime/render/rasterizer.h"
#include "runtime/render/shading.h"

namespace mm {

void TextureOptions::Check() const {
  const OptionChecker check("TextureOptions");
  check.Require(grazing_cosine >= 0 && grazing_cosine < 1, "grazing_cosine", grazing_cosine, "must be in [0, 1)");
  check.Require(full_cosine > grazing_cosine && full_cosine <= 1, "full_cosine", full_cosine,
                "must be in (grazing_cosine, 1]");
  check.Require(min_contrast >= 0 && min_contrast < 1, "min_contrast", min_contrast, "must be in [0, 1)");
}

Eigen::Vector3d InvertShading(const Eigen::Vector3d& observed, const Eigen::Vector3d& normal_cam,
                              const Eigen::Vector3d& point_cam, const RenderParameters& params,
                              const Eigen::Vector3d& model_albedo, double min_contrast) {
  const ShadingParameters<double> s = ShadingParameters<double>::From(params);
  // Rendered light L from I = G (y 1 + c (L - y 1)) + o, y = w . L.
  const Eigen::RowVector3d w(kLuminanceWeights[0], kLuminanceWeights[1], kLuminanceWeights[2]);
  const Eigen::Vector3d target = (observed - s.offsets).cwiseQuotient(s.gains.cwiseMax(1e-6));
  // L_c = (ambient_c + directional_c max(0, n.l)) a_c + directional_c spec: the specular part is the light of
  // a black surface.
  const Eigen::Vector3d with_spec = IlluminateVertex<double>(Eigen::Vector3d::Zero(), normal_cam, point_cam, s);
  const double diffuse = std::max(0.0, normal_cam.dot(s.light));
  const Eigen::Vector3d denominator = (s.ambient + s.directional * diffuse).cwiseMax(1e-6);
  if (std::abs(s.contrast) >= min_contrast) {
    const Eigen::Matrix3d m = s.contrast * Eigen::Matrix3d::Identity() + (1 - s.contrast) * Eigen::Vector3d::Ones() * w;
    const Eigen::Vector3d light = m.inverse() * target;
    return (light - with_spec).cwiseQuotient(denominator);
  }
  // Only the luminance is seen (w . target = y for any contrast, as w sums to 1): a = k a_model with k
  // from y = k w.(denominator a_model) + w.spec.
  const double y_seen = w * target;
  const double y_unit = w * denominator.cwiseProduct(model_albedo);
  const double k = y_unit > 1e-9 ? (y_seen - w * with_spec) / y_unit : 0.0;
  return k * model_albedo;
}

namespace {

double SmoothStep(double lo, double hi, double x) {
  const double t = std::clamp((x - lo) / (hi - lo), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

}  // namespace

ExtractedTexture ExtractTexture(const MorphableModel& model, const std::vector<TextureView>& views,
                                const TextureOptions& options) {
  options.Check();
  if (views.empty()) throw OptionsError("ExtractTexture: no images");
  const int n = model.num_vertices();
  Eigen::Matrix3Xd sum = Eigen::Matrix3Xd::Zero(3, n);
  Eigen::VectorXd weight = Eigen::VectorXd::Zero(n);
  Eigen::Matrix3Xf model_albedo;
  Renderer renderer;
  for (const TextureView& view : views) {
    const FitImagePyramid image(view.image, 1, 1);
    const Instance instance = model.ComputeInstance(view.coefficients);
    if (model_albedo.size() == 0) model_albedo = instance.albedo;
    Eigen::Matrix3Xf normals;
    ComputeVertexNormals(instance.vertices, model.triangles(), &normals);
    RenderOptions ro;
    ro.width = image.width();
    ro.height = image.height();
    RenderedImage render;
    renderer.Render(model, instance, view.render, ro, &render);
    const Eigen::Matrix3d r = RotationFromAngles<double>(view.render.rotation_rad);
    for (int v = 0; v < n; ++v) {
      if (!render.vertex_visible[v]) continue;
      const Eigen::Vector3d q = r * instance.vertices.col(v).cast<double>() + view.render.translation_mm;
      const Eigen::Vector3d nc = r * normals.col(v).cast<double>();
      const double cosine = -nc.dot(q) / q.norm();
      const double w = SmoothStep(options.grazing_cosine, options.full_cosine, cosine);
      if (w <= 0) continue;
      Eigen::Vector3d observed;
      if (!image.Sample(0, render.vertex_image(0, v), render.vertex_image(1, v), &observed, nullptr)) continue;
      const Eigen::Vector3d a =
          InvertShading(observed, nc, q, view.render, instance.albedo.col(v).cast<double>(), options.min_contrast);
      if (!a.allFinite()) continue;
      sum.col(v) += w * a;
      weight[v] += w;
    }
  }
  ExtractedTexture out;
  out.albedo.resize(3, n);
  out.valid.assign(n, 0);
  out.weight = weight.cast<float>();
  for (int v = 0; v < n; ++v) {
    const double w_model = std::max(0.0, 1.0 - weight[v]);
    const Eigen::Vector3d a = (sum.col(v) + w_model * model_albedo.col(v).cast<double>()) / (weight[v] + w_model);
    out.albedo.col(v) = a.cwiseMax(0.0).cast<float>();
    out.valid[v] = weight[v] > 0 ? 1 : 0;
  }
  return out;
}

}  // namespace mm
