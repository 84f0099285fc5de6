#include "runtime/reanimate/still_reanimator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "formats/error.h"
#include "formats/options.h"
#include "runtime/composite/background_continuation.h"
#include "runtime/composite/composite.h"

namespace mm {
namespace {

cv::Mat ToBgr8(const cv::Mat& image) {
  if (image.empty()) throw OptionsError("StillReanimator: the image is empty");
  if (image.depth() != CV_8U) throw OptionsError("StillReanimator: the image must be 8-bit (grey, BGR or BGRA)");
  cv::Mat bgr;
  if (image.channels() == 1) {
    cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, bgr, cv::COLOR_BGRA2BGR);
  } else if (image.channels() == 3) {
    bgr = image.clone();
  } else {
    throw OptionsError("StillReanimator: the image has " + std::to_string(image.channels()) +
                       " channels, expected 1, 3 or 4");
  }
  return bgr;
}

// Bilinear sample of a CV_32FC3 image at (x, y) (pixel centres at integers), clamped to the border.
inline cv::Vec3f Sample(const cv::Mat& image, float x, float y) {
  x = std::clamp(x, 0.0f, static_cast<float>(image.cols - 1));
  y = std::clamp(y, 0.0f, static_cast<float>(image.rows - 1));
  const int x0 = std::min(static_cast<int>(x), image.cols - 2 < 0 ? 0 : image.cols - 2);
  const int y0 = std::min(static_cast<int>(y), image.rows - 2 < 0 ? 0 : image.rows - 2);
  const int x1 = std::min(x0 + 1, image.cols - 1), y1 = std::min(y0 + 1, image.rows - 1);
  const float fx = x - static_cast<float>(x0), fy = y - static_cast<float>(y0);
  const cv::Vec3f& a = image.at<cv::Vec3f>(y0, x0);
  const cv::Vec3f& b = image.at<cv::Vec3f>(y0, x1);
  const cv::Vec3f& c = image.at<cv::Vec3f>(y1, x0);
  const cv::Vec3f& d = image.at<cv::Vec3f>(y1, x1);
  return (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy;
}

// Teeth, the mouth's interior and the lips' inner sides: hidden in a closed mouth, they take the model's
// colour lit by the fitted light when they show.
inline bool InsideMouth(std::uint8_t segment) {
  return segment == static_cast<std::uint8_t>(Segment::kLips) ||
         segment == static_cast<std::uint8_t>(Segment::kMouthInterior) ||
         segment == static_cast<std::uint8_t>(Segment::kUpperTeeth) ||
         segment == static_cast<std::uint8_t>(Segment::kLowerTeeth);
}

// True when triangles a and b (ids, a may be -1) are the same or share a vertex.
inline bool SharesVertex(const Eigen::Matrix3Xi& triangles, int a, int b) {
  if (a < 0) return false;
  if (a == b) return true;
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 3; ++k) {
      if (triangles(i, a) == triangles(k, b)) return true;
    }
  }
  return false;
}

}  // namespace

void StillReanimationOptions::Check() const {
  const OptionChecker check("StillReanimationOptions");
  check.Require(std::isfinite(stripe_width_mm) && stripe_width_mm > 0, "stripe_width_mm", stripe_width_mm,
                "must be finite and > 0");
  check.Require(std::isfinite(visibility_tolerance_mm) && visibility_tolerance_mm > 0, "visibility_tolerance_mm",
                visibility_tolerance_mm, "must be finite and > 0");
  check.Require(std::isfinite(max_shading_ratio) && max_shading_ratio > 1, "max_shading_ratio", max_shading_ratio,
                "must be finite and > 1");
}

StillReanimator::StillReanimator(const MorphableModel& model, const FitFile& fit, const cv::Mat& image,
                                 const StillReanimationOptions& options)
    : model_(model), options_(options), params_(fit.render) {
  options_.Check();
  CheckRenderParameters(params_);
  image_ = ToBgr8(image);
  if (fit.image_width > 0 && (image_.cols != fit.image_width || image_.rows != fit.image_height)) {
    throw OptionsError("StillReanimator: the image is " + std::to_string(image_.cols) + " x " +
                       std::to_string(image_.rows) + " px, the fit was made on " + std::to_string(fit.image_width) +
                       " x " + std::to_string(fit.image_height) + " px");
  }
  Coefficients c;
  c.shape = fit.shape_coefficients.cast<float>();
  c.color = fit.color_coefficients.cast<float>();
  c.expression = fit.expression_coefficients.cast<float>();
  model_.CheckCoefficients(c);  // throws OptionsError for a fit of another model's size
  fitted_gamma_ = c.expression.size() > 0 ? c.expression : Eigen::VectorXf::Zero(model_.num_expression());

  // The person without gamma (eq. 5 with gamma = 0), and the texture.
  Coefficients neutral = c;
  neutral.expression.setZero(model_.num_expression());
  const Instance base = model_.ComputeInstance(neutral);
  neutral_vertices_ = Eigen::Map<const Eigen::VectorXf>(base.vertices.data(), base.vertices.size());
  albedo_ = base.albedo;
  const auto n = model_.num_vertices();
  if (fit.extracted_texture.size() == 3 * static_cast<Eigen::Index>(n)) {
    albedo_ = Eigen::Map<const Eigen::Matrix3Xf>(fit.extracted_texture.data(), 3, n);
  }

  render_options_.width = image_.cols;
  render_options_.height = image_.rows;
  render_options_.compute_visibility = false;
  Vertices(fitted_gamma_, &vertices_);
  renderer_.Render(vertices_, albedo_, model_.triangles(), model_.vertex_segments(), params_, render_options_,
                   &original_);

  original_mask_ = cv::Mat(image_.rows, image_.cols, CV_8U);
  double depth_sum = 0;
  std::size_t covered = 0;
  for (int y = 0; y < image_.rows; ++y) {
    for (int x = 0; x < image_.cols; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * image_.cols + x;
      const bool face = original_.mask[i] != 0;
      original_mask_.at<std::uint8_t>(y, x) = face ? 255 : 0;
      if (face) depth_sum += original_.depth[i], ++covered;
    }
  }
  if (covered == 0) throw OptionsError("StillReanimator: the fitted face covers no pixel of the image");
  original_box_ = cv::boundingRect(original_mask_);
  // Section 3.3: the stripe is 15 mm in the scene, at the face's mean depth.
  stripe_width_px_ = StripeWidthPx(options_.stripe_width_mm, params_.focal_length_px, depth_sum / covered);

  if (options_.continue_background) {
    BackgroundContinuationOptions bg;
    bg.stripe_width_px = stripe_width_px_;
    background_ = ContinueBackground(image_, original_mask_, bg).image;
  } else {
    background_ = image_.clone();
  }
  image_.convertTo(image_f32_, CV_32FC3, 1.0 / 255);
  background_.convertTo(background_f32_, CV_32FC3, 1.0 / 255);
}

void StillReanimator::Vertices(const Eigen::VectorXf& gamma, Eigen::Matrix3Xf* vertices) const {
  if (gamma.size() != model_.num_expression() || !gamma.allFinite()) {
    throw OptionsError("StillReanimator: gamma has " + std::to_string(gamma.size()) +
                       " coefficients (or a non-finite one), the model has " + std::to_string(model_.num_expression()));
  }
  vertices->resize(3, model_.num_vertices());
  Eigen::Map<Eigen::VectorXf> flat(vertices->data(), vertices->size());
  flat.noalias() = neutral_vertices_;
  if (gamma.size() > 0) flat.noalias() += model_.expression_basis() * gamma;
}

cv::Rect StillReanimator::FaceBox(const RenderedImage& render) const {
  // The pixels a frame can change: the new face and the original one (where the background continues).
  int x0 = original_box_.x, y0 = original_box_.y, x1 = original_box_.br().x, y1 = original_box_.br().y;
  for (int y = 0; y < render.height; ++y) {
    const std::uint8_t* m = &render.mask[static_cast<std::size_t>(y) * render.width];
    for (int x = 0; x < render.width; ++x) {
      if (m[x] == 0) continue;
      x0 = std::min(x0, x), x1 = std::max(x1, x + 1), y0 = std::min(y0, y), y1 = std::max(y1, y + 1);
    }
  }
  // Two pixels more for the soft edge.
  const cv::Rect box(x0 - 2, y0 - 2, x1 - x0 + 4, y1 - y0 + 4);
  return box & cv::Rect(0, 0, render.width, render.height);
}

void StillReanimator::ComposeFace(const RenderedImage& render, const cv::Rect& box, cv::Mat* frame_f32) const {
  const int width = image_.cols;
  const Eigen::Matrix3Xi& triangles = model_.triangles();
  const auto tolerance = static_cast<float>(options_.visibility_tolerance_mm);
  const auto max_ratio = static_cast<float>(options_.max_shading_ratio);
  cv::Mat face(box.size(), CV_32FC3, cv::Scalar::all(0));
  cv::Mat mask(box.size(), CV_8U, cv::Scalar(0));
  bool any = false;
  for (int y = box.y; y < box.br().y; ++y) {
    for (int x = box.x; x < box.br().x; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * width + x;
      if (render.mask[i] == 0) continue;
      mask.at<std::uint8_t>(y - box.y, x - box.x) = 255;
      any = true;
      const float* rc = &render.color[3 * i];
      const cv::Vec3f rendered(rc[2], rc[1], rc[0]);  // BGR
      cv::Vec3f out = rendered;
      if (options_.image_detail) {
        // The same surface point in the fitted configuration: its image position and depth there.
        const int t = render.triangle[i];
        const float* b = &render.barycentric[3 * i];
        float px = 0, py = 0, depth = 0;
        cv::Vec3f before(0, 0, 0);
        bool projectable = true;
        for (int k = 0; k < 3; ++k) {
          const int v = triangles(k, t);
          const float vx = original_.vertex_image(0, v), vy = original_.vertex_image(1, v);
          if (!std::isfinite(vx)) projectable = false;
          px += b[k] * vx, py += b[k] * vy, depth += b[k] * original_.vertex_depth[v];
          before += b[k] *
                    cv::Vec3f(original_.vertex_color(2, v), original_.vertex_color(1, v), original_.vertex_color(0, v));
        }
        const int qx = static_cast<int>(std::lround(px)), qy = static_cast<int>(std::lround(py));
        if (projectable && qx >= 0 && qy >= 0 && qx < width && qy < image_.rows) {
          const std::size_t j = static_cast<std::size_t>(qy) * width + qx;
          // Visible there: the same triangle or a neighbour won the z-buffer (exact where nothing moved,
          // also at grazing angles, where depths change by millimetres within a pixel), or the z-buffer's
          // depth is the point's.
          if (original_.mask[j] != 0 && (SharesVertex(triangles, original_.triangle[j], t) ||
                                         std::abs(original_.depth[j] - depth) <= tolerance)) {
            const cv::Vec3f seen = Sample(image_f32_, px, py);
            // The shading change as a ratio of luminances (one factor for the three channels, so the
            // image's hue stays) where the rendered colour is bright enough to divide by, else additive.
            const float y_before = 0.11f * before[0] + 0.59f * before[1] + 0.3f * before[2];
            const float y_now = 0.11f * rendered[0] + 0.59f * rendered[1] + 0.3f * rendered[2];
            if (y_before > 0.1f) {
              out = seen * std::clamp(y_now / y_before, 1.0f / max_ratio, max_ratio);
            } else {
              out = seen + rendered - before;
            }
          } else if (original_.mask[j] == 0) {
            // The point lies just beyond the original face's rasterized outline (a silhouette a pixel
            // wider than before): the image there, not the model's colour, so the outline keeps its look.
            out = Sample(image_f32_, px, py);
          } else if (!InsideMouth(render.segment[i])) {
            // Skin hidden in the original that now shows (behind an inner silhouette that moved by a
            // pixel, the neck under a rising chin): what the image, continued, shows here; the model's own
            // colour of hidden skin is not the image's (hair over the head's side, say).
            out = background_f32_.at<cv::Vec3f>(y, x);
          }
        }
      }
      face.at<cv::Vec3f>(y - box.y, x - box.x) = out;
    }
  }
  if (!any) return;  // the face left the image: the continued background alone
  // Anti-aliased edges over the continued background.
  const cv::Mat alpha = CoverageFromMask(mask);
  for (int y = 0; y < box.height; ++y) {
    const auto* a = alpha.ptr<float>(y);
    const auto* f = face.ptr<cv::Vec3f>(y);
    auto* o = frame_f32->ptr<cv::Vec3f>(y + box.y) + box.x;
    for (int x = 0; x < box.width; ++x) {
      if (a[x] > 0) o[x] = a[x] * f[x] + (1 - a[x]) * o[x];
    }
  }
}

void StillReanimator::RenderFrame(const Eigen::VectorXf& gamma, cv::Mat* out_bgr8) { RenderBlurred({gamma}, out_bgr8); }

void StillReanimator::RenderBlurred(const std::vector<Eigen::VectorXf>& gammas, cv::Mat* out_bgr8) {
  if (gammas.empty()) throw OptionsError("StillReanimator::RenderBlurred: no sub-frames");
  if (renders_.size() < gammas.size()) renders_.resize(gammas.size());
  const auto t0 = std::chrono::steady_clock::now();
  cv::Rect box = original_box_;
  for (std::size_t s = 0; s < gammas.size(); ++s) {
    Vertices(gammas[s], &vertices_);
    renderer_.Render(vertices_, albedo_, model_.triangles(), model_.vertex_segments(), params_, render_options_,
                     &renders_[s]);
    box |= FaceBox(renders_[s]);
  }
  const auto t1 = std::chrono::steady_clock::now();
  timings_.render_s += std::chrono::duration<double>(t1 - t0).count();
  timings_.subframes += static_cast<int>(gammas.size());
  // Outside `box` the frame is the image (the continued background differs from it only inside the
  // original face).
  image_.copyTo(*out_bgr8);
  if (box.empty()) return;
  sum_f32_.create(box.size(), CV_32FC3);
  sum_f32_.setTo(cv::Scalar::all(0));
  for (std::size_t s = 0; s < gammas.size(); ++s) {
    // Each sub-frame composed over the continued background, then averaged (motion blur).
    frame_f32_.create(image_.size(), CV_32FC3);
    background_f32_(box).copyTo(frame_f32_(box));
    ComposeFace(renders_[s], box, &frame_f32_);
    sum_f32_ += frame_f32_(box);
  }
  cv::Mat roi = (*out_bgr8)(box);
  sum_f32_.convertTo(roi, CV_8UC3, 255.0 / static_cast<double>(gammas.size()));
  timings_.compose_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
}

}  // namespace mm
