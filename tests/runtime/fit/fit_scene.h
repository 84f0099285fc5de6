// Scenes with known answers for the fitter's tests: an instance of a model (or any mesh in the model's
// correspondence) rendered with known parameters over a textured background, with its 68 iBUG points as
// an annotator would click them (the jaw line on the visible outline).
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>
#include <vector>

#include "runtime/fit/fitter.h"
#include "runtime/render/camera.h"
#include "runtime/render/rasterizer.h"

namespace mm::testing {

struct FitScene {
  cv::Mat image;  // 8-bit BGR
  Eigen::Matrix3Xf vertices;
  RenderParameters render;
  std::vector<FitFeaturePoint> points;  // all 68 the model knows
};

// The test scenes' light and colour transform: ambient and directional light of slightly different
// colours from the upper left, reduced contrast, unequal gains and offsets.
inline void SetSceneLight(RenderParameters* p) {
  p->ambient_rgb = Eigen::Vector3d(0.45, 0.42, 0.4);
  p->directional_rgb = Eigen::Vector3d(0.6, 0.58, 0.55);
  p->light_direction = Eigen::Vector3d(-0.4, 0.5, 0.77).normalized();
  p->color_contrast = 0.9;
  p->gains = Eigen::Vector3d(1.05, 1.0, 0.95);
  p->offsets = Eigen::Vector3d(0.02, 0.0, 0.01);
}

// A smooth random background (sums of sinusoids), 8-bit BGR.
inline cv::Mat TexturedBackground(int width, int height, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  cv::Mat bg(height, width, CV_8UC3);
  double fx[3], fy[3], ph[3], base[3];
  for (int c = 0; c < 3; ++c)
    fx[c] = 0.01 + 0.03 * u(rng), fy[c] = 0.01 + 0.03 * u(rng), ph[c] = 6 * u(rng), base[c] = 0.3 + 0.4 * u(rng);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      cv::Vec3b& p = bg.at<cv::Vec3b>(y, x);
      for (int c = 0; c < 3; ++c) {
        const double v = base[c] + 0.2 * std::sin(fx[c] * x + ph[c]) * std::cos(fy[c] * y + 2 * ph[c]);
        p[c] = cv::saturate_cast<uchar>(255 * v);
      }
    }
  }
  return bg;
}

// The 68 points of `vertices` seen with `params`: each iBUG vertex projected; the jaw line (0..16 but 8)
// on the occluding contour: the visible vertex with |n . v| <= 0.1 nearest in the image to the
// anatomical point's projection, among the vertices within 25 mm of that point; the anatomical point itself
// where no contour vertex is that close (the side facing the camera).
inline std::vector<FitFeaturePoint> TrueFeaturePoints(const MorphableModel& model, const Eigen::Matrix3Xf& vertices,
                                                      const RenderedImage& render, const RenderParameters& params) {
  Eigen::Matrix3Xf normals;
  ComputeVertexNormals(vertices, model.triangles(), &normals);
  const Eigen::Matrix3d r = RotationFromAngles<double>(params.rotation_rad);
  std::vector<FitFeaturePoint> points;
  for (int id = 0; id < 68; ++id) {
    const int v = model.ibug68_vertices()[id];
    if (v < 0) continue;
    FitFeaturePoint p;
    p.ibug_id = id;
    p.image_px = render.vertex_image.col(v).cast<double>();
    if (IsIbugContourPoint(id)) {
      double best = 1e30;
      for (int w = 0; w < model.num_vertices(); ++w) {
        if (!render.vertex_visible[w] || (vertices.col(w) - vertices.col(v)).norm() > 25) continue;
        const Eigen::Vector3d q = r * vertices.col(w).cast<double>() + params.translation_mm;
        const Eigen::Vector3d n = r * normals.col(w).cast<double>();
        if (std::abs(n.dot(q.normalized())) > 0.1) continue;
        const double d = (render.vertex_image.col(w) - render.vertex_image.col(v)).squaredNorm();
        if (d < best) best = d, p.image_px = render.vertex_image.col(w).cast<double>();
      }
    }
    points.push_back(p);
  }
  return points;
}

// Renders `vertices`/`albedo` (model topology) with `params` over `background` (anti-aliased 3 x 3), plus
// Gaussian noise of `noise_sigma` (0..1 colour units).
inline FitScene RenderScene(const MorphableModel& model, const Eigen::Matrix3Xf& vertices,
                            const Eigen::Matrix3Xf& albedo, const RenderParameters& params, const cv::Mat& background,
                            double noise_sigma, unsigned seed) {
  FitScene scene;
  scene.vertices = vertices;
  scene.render = params;
  Renderer renderer;
  RenderOptions ro;
  ro.width = background.cols;
  ro.height = background.rows;
  ro.antialias = 3;
  RenderedImage out;
  renderer.Render(vertices, albedo, model.triangles(), model.vertex_segments(), params, ro, &out);
  scene.image = background.clone();
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0, noise_sigma);
  for (int y = 0; y < ro.height; ++y) {
    for (int x = 0; x < ro.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * ro.width + x;
      cv::Vec3b& p = scene.image.at<cv::Vec3b>(y, x);
      const double cover = out.coverage[i];
      for (int c = 0; c < 3; ++c) {
        // out.color is the sample mean with the (black) background: add the photo's share.
        const double bgc = p[2 - c] / 255.0;
        const double v = out.color[3 * i + c] + (1 - cover) * bgc + noise(rng);
        p[2 - c] = cv::saturate_cast<uchar>(std::lround(255 * std::clamp(v, 0.0, 1.0)));
      }
    }
  }
  scene.points = TrueFeaturePoints(model, vertices, out, params);
  return scene;
}

}  // namespace mm::testing
