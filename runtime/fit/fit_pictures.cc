#include "runtime/fit/fit_pictures.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "runtime/render/camera.h"
#include "runtime/render/rasterizer.h"

namespace mm {

cv::Mat ToBgr8(const cv::Mat& image) {
  cv::Mat out;
  switch (image.type()) {
    case CV_8UC1:
      cv::cvtColor(image, out, cv::COLOR_GRAY2BGR);
      break;
    case CV_8UC4:
      cv::cvtColor(image, out, cv::COLOR_BGRA2BGR);
      break;
    case CV_32FC3: {
      cv::Mat bgr;
      cv::cvtColor(image, bgr, cv::COLOR_RGB2BGR);
      bgr.convertTo(out, CV_8UC3, 255.0);
      break;
    }
    default:
      out = image.clone();
  }
  return out;
}

namespace {

RenderedImage RenderAt(const MorphableModel& model, const Coefficients& c, const RenderParameters& p, int width,
                       int height, const Eigen::Matrix3Xf* albedo, int antialias) {
  Instance instance = model.ComputeInstance(c);
  if (albedo != nullptr) instance.albedo = *albedo;
  RenderOptions ro;
  ro.width = width;
  ro.height = height;
  ro.antialias = antialias;
  Renderer renderer;
  RenderedImage out;
  renderer.Render(model, instance, p, ro, &out);
  return out;
}

}  // namespace

cv::Mat DrawFaceOverImage(const MorphableModel& model, const Coefficients& coefficients, const RenderParameters& render,
                          const cv::Mat& image, const Eigen::Matrix3Xf* albedo) {
  cv::Mat out = ToBgr8(image);
  const RenderedImage r = RenderAt(model, coefficients, render, out.cols, out.rows, albedo, 3);
  for (int y = 0; y < out.rows; ++y) {
    for (int x = 0; x < out.cols; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * out.cols + x;
      const float cover = r.coverage[i];
      if (cover <= 0) continue;
      cv::Vec3b& p = out.at<cv::Vec3b>(y, x);
      for (int c = 0; c < 3; ++c) {
        // r.color is the sample mean with a black background: add the image's share of the pixel.
        const double v = r.color[3 * i + c] + (1 - cover) * p[2 - c] / 255.0;
        p[2 - c] = cv::saturate_cast<uchar>(std::lround(255 * std::clamp(v, 0.0, 1.0)));
      }
    }
  }
  return out;
}

cv::Mat DrawFeaturePoints(const MorphableModel& model, const FitResult& fit, int view, const cv::Mat& image) {
  cv::Mat out = ToBgr8(image);
  const FitViewResult& v = fit.views[view];
  const Instance instance = model.ComputeInstance(fit.CoefficientsOf(view));
  const Eigen::Matrix3d r = RotationFromAngles<double>(v.render.rotation_rad);
  const Eigen::Vector2d c = ImageCenter(v.render, out.cols, out.rows);
  const int size = std::max(2, std::min(out.cols, out.rows) / 150);
  for (const FitLandmark& l : v.landmarks) {
    const cv::Point given(static_cast<int>(std::lround(l.image_px.x())), static_cast<int>(std::lround(l.image_px.y())));
    const Eigen::Vector3d q = r * instance.vertices.col(l.vertex_id).cast<double>() + v.render.translation_mm;
    const Eigen::Vector3d uvw = ProjectToImage<double>(q, v.render.focal_length_px, c.x(), c.y());
    const cv::Point fitted(static_cast<int>(std::lround(uvw.x())), static_cast<int>(std::lround(uvw.y())));
    cv::line(out, given, fitted, cv::Scalar(0, 255, 255), 1, cv::LINE_AA);
    cv::drawMarker(out, given, cv::Scalar(0, 220, 0), cv::MARKER_CROSS, 3 * size, 1, cv::LINE_AA);
    cv::circle(out, fitted, size, cv::Scalar(0, 0, 255), cv::FILLED, cv::LINE_AA);
  }
  return out;
}

cv::Mat DrawResidual(const MorphableModel& model, const Coefficients& coefficients, const RenderParameters& render,
                     const cv::Mat& image) {
  const cv::Mat bgr = ToBgr8(image);
  const RenderedImage r = RenderAt(model, coefficients, render, bgr.cols, bgr.rows, nullptr, 1);
  cv::Mat grey, out;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  cv::Mat heat(bgr.rows, bgr.cols, CV_8UC1, cv::Scalar(0));
  cv::Mat face(bgr.rows, bgr.cols, CV_8UC1, cv::Scalar(0));
  for (int y = 0; y < bgr.rows; ++y) {
    for (int x = 0; x < bgr.cols; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * bgr.cols + x;
      if (r.triangle[i] < 0) continue;
      const cv::Vec3b p = bgr.at<cv::Vec3b>(y, x);
      double d2 = 0;
      for (int c = 0; c < 3; ++c) d2 += std::pow(r.color[3 * i + c] - p[2 - c] / 255.0, 2);
      heat.at<uchar>(y, x) = cv::saturate_cast<uchar>(255 * std::sqrt(d2) / 0.25);
      face.at<uchar>(y, x) = 255;
    }
  }
  cv::Mat colored;
  cv::applyColorMap(heat, colored, cv::COLORMAP_INFERNO);
  cv::cvtColor(grey / 2, out, cv::COLOR_GRAY2BGR);
  colored.copyTo(out, face);
  return out;
}

cv::Mat DrawStageStrip(const MorphableModel& model, const FitResult& fit, int view, const cv::Mat& image,
                       int tile_height_px) {
  std::vector<cv::Mat> tiles;
  const cv::Mat bgr = ToBgr8(image);
  const double scale = static_cast<double>(tile_height_px) / bgr.rows;
  auto add = [&](const cv::Mat& full, const std::string& label) {
    cv::Mat tile;
    cv::resize(full, tile, cv::Size(std::max(1, static_cast<int>(std::lround(bgr.cols * scale))), tile_height_px), 0, 0,
               cv::INTER_AREA);
    cv::putText(tile, label, cv::Point(6, 18), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(255, 255, 255), 2,
                cv::LINE_AA);
    cv::putText(tile, label, cv::Point(6, 18), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    tiles.push_back(tile);
  };
  add(bgr, "input");
  for (const FitResult::Snapshot& s : fit.snapshots) {
    Coefficients c;
    c.shape = s.shape;
    c.color = s.color;
    c.expression = s.expression[view];
    add(DrawFaceOverImage(model, c, s.render[view], image), s.stage);
  }
  cv::Mat strip;
  cv::hconcat(tiles, strip);
  return strip;
}

cv::Mat DrawFitSummary(const MorphableModel& model, const FitResult& fit, int view, const cv::Mat& image,
                       const Eigen::Matrix3Xf* texture, int tile_height_px) {
  const FitViewResult& v = fit.views[view];
  cv::Rect2d box;
  if (!v.landmarks.empty()) {
    double x0 = 1e30, y0 = 1e30, x1 = -1e30, y1 = -1e30;
    for (const FitLandmark& l : v.landmarks) {
      x0 = std::min(x0, l.image_px.x()), x1 = std::max(x1, l.image_px.x());
      y0 = std::min(y0, l.image_px.y()), y1 = std::max(y1, l.image_px.y());
    }
    const double w = x1 - x0, h = y1 - y0;
    box = cv::Rect2d(x0 - 0.5 * w, y0 - 0.7 * h, 2 * w, 2.1 * h);
  } else {
    box = cv::Rect2d(0, 0, image.cols, image.rows);
  }
  const cv::Rect crop = cv::Rect(box) & cv::Rect(0, 0, image.cols, image.rows);
  const Coefficients c = fit.CoefficientsOf(view);
  std::vector<cv::Mat> full = {ToBgr8(image), DrawFaceOverImage(model, c, v.render, image)};
  if (texture != nullptr) full.push_back(DrawFaceOverImage(model, c, v.render, image, texture));
  full.push_back(DrawFeaturePoints(model, fit, view, image));
  std::vector<cv::Mat> tiles;
  for (const cv::Mat& m : full) {
    cv::Mat tile;
    const double scale = static_cast<double>(tile_height_px) / std::max(1, crop.height);
    cv::resize(m(crop), tile, cv::Size(std::max(1, static_cast<int>(std::lround(crop.width * scale))), tile_height_px),
               0, 0, cv::INTER_AREA);
    tiles.push_back(tile);
  }
  cv::Mat row;
  cv::hconcat(tiles, row);
  return row;
}

}  // namespace mm
