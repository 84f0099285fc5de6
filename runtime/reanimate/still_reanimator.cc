#include "runtime/reanimate/still_reanimator.h"

#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "formats/error.h"
#include "formats/options.h"
#include "runtime/composite/background_continuation.h"
#include "runtime/composite/composite.h"
#include "runtime/reanimate/image_detail.h"
#include "runtime/render/camera.h"

namespace mm {
namespace {

using detail::InsideCavity;
using detail::InsideMouth;
using detail::SharesVertex;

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

}  // namespace

void StillReanimationOptions::Check() const {
  const OptionChecker check("StillReanimationOptions");
  check.Require(std::isfinite(stripe_width_mm) && stripe_width_mm > 0, "stripe_width_mm", stripe_width_mm,
                "must be finite and > 0");
  check.Require(std::isfinite(visibility_tolerance_mm) && visibility_tolerance_mm > 0, "visibility_tolerance_mm",
                visibility_tolerance_mm, "must be finite and > 0");
  check.Require(std::isfinite(max_shading_ratio) && max_shading_ratio > 1, "max_shading_ratio", max_shading_ratio,
                "must be finite and > 1");
  check.Require(std::isfinite(cavity_light) && cavity_light > 0 && cavity_light <= 1, "cavity_light", cavity_light,
                "must be in (0, 1]");
  check.Require(std::isfinite(min_blur_motion_px) && min_blur_motion_px >= 0, "min_blur_motion_px", min_blur_motion_px,
                "must be finite and >= 0");
  check.Require(std::isfinite(back_face_cosine) && back_face_cosine >= 0 && back_face_cosine <= 1, "back_face_cosine",
                back_face_cosine, "must be in 0..1");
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
  // The segmentation into face and background (section 3.3): pixels the rasterized face leaves open
  // inside its outline (cracks at grazing triangles) are face, not background: only what the image border
  // reaches outside the face is background. (Left as holes, the continuation would reflect the background
  // into them.)
  {
    cv::Mat outside(original_mask_.rows + 2, original_mask_.cols + 2, CV_8U, cv::Scalar(0));
    original_mask_.copyTo(outside(cv::Rect(1, 1, original_mask_.cols, original_mask_.rows)));
    cv::floodFill(outside, cv::Point(0, 0), cv::Scalar(128));
    original_mask_ = outside(cv::Rect(1, 1, original_mask_.cols, original_mask_.rows)) != 128;
  }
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
  // Without a motion range every vertex may move, and the whole image may change.
  SetMovingVertices(std::vector<std::uint8_t>(static_cast<std::size_t>(model_.num_vertices()), 1), {});
}

void StillReanimator::CheckGamma(const Eigen::VectorXf& gamma) const {
  if (gamma.size() != model_.num_expression() || !gamma.allFinite()) {
    throw OptionsError("StillReanimator: gamma has " + std::to_string(gamma.size()) +
                       " coefficients (or a non-finite one), the model has " + std::to_string(model_.num_expression()));
  }
}

void StillReanimator::Vertices(const Eigen::VectorXf& gamma, Eigen::Matrix3Xf* vertices) const {
  CheckGamma(gamma);
  vertices->resize(3, model_.num_vertices());
  Eigen::Map<Eigen::VectorXf> flat(vertices->data(), vertices->size());
  flat.noalias() = neutral_vertices_;
  if (gamma.size() > 0) flat.noalias() += model_.expression_basis() * gamma;
}

void StillReanimator::SetMotionRange(const std::vector<Eigen::VectorXf>& gammas, double motion_threshold_mm) {
  if (!(std::isfinite(motion_threshold_mm) && motion_threshold_mm >= 0)) {
    throw OptionsError("StillReanimator::SetMotionRange: motion_threshold_mm " + std::to_string(motion_threshold_mm) +
                       ": must be finite and >= 0");
  }
  const int n = model_.num_vertices();
  std::vector<std::uint8_t> moving(static_cast<std::size_t>(n), 0);
  const auto threshold2 = static_cast<float>(motion_threshold_mm * motion_threshold_mm);
  for (const Eigen::VectorXf& gamma : gammas) {
    CheckGamma(gamma);
    // The displacement from the fitted mouth, per vertex.
    const Eigen::VectorXf d = model_.expression_basis() * (gamma - fitted_gamma_);
    for (int v = 0; v < n; ++v) {
      if (d.segment<3>(3 * v).squaredNorm() > threshold2) moving[static_cast<std::size_t>(v)] = 1;
    }
  }
  SetMovingVertices(moving, gammas);
}

void StillReanimator::SetMovingVertices(const std::vector<std::uint8_t>& moving,
                                        const std::vector<Eigen::VectorXf>& gammas) {
  num_moving_ = static_cast<int>(std::count(moving.begin(), moving.end(), 1));
  const bool all_moving = gammas.empty();  // no range: render everything, as a plain render would
  SelectTriangles(moving, all_moving);
  CompactSubset(moving);
  ProjectOntoSpan(gammas);
  FindRegion(gammas);
  PrepareStaticLayer(all_moving);
}

void StillReanimator::SelectTriangles(const std::vector<std::uint8_t>& moving, bool all_moving) {
  const Eigen::Matrix3Xi& triangles = model_.triangles();
  const int n = model_.num_vertices();
  // The subset: every triangle with a moving vertex (so the moving vertices' normals are complete), and
  // its vertices; the static layer: the other triangles.
  std::vector<int> compact(static_cast<std::size_t>(n), -1);
  subset_vertex_ids_.clear();
  subset_triangle_ids_.clear();
  static_triangle_ids_.clear();
  // Triangles facing well away from the camera in the fitted configuration (the back of the head) stay
  // hidden under any mouth: not rendered at all (the mouth's inside is always kept).
  Vertices(fitted_gamma_, &vertices_);
  const Eigen::Matrix3f camera_rotation = RotationFromAngles<double>(params_.rotation_rad).cast<float>();
  const Eigen::Vector3f translation = params_.translation_mm.cast<float>();
  const bool has_segments = !model_.vertex_segments().empty();
  for (int t = 0; t < triangles.cols(); ++t) {
    const Eigen::Vector3f q0 = camera_rotation * vertices_.col(triangles(0, t)) + translation;
    const Eigen::Vector3f normal =
        (camera_rotation * (vertices_.col(triangles(1, t)) - vertices_.col(triangles(0, t))))
            .cross(camera_rotation * (vertices_.col(triangles(2, t)) - vertices_.col(triangles(0, t))));
    const bool mouth = has_segments && InsideMouth(model_.vertex_segments()[static_cast<std::size_t>(triangles(0, t))]);
    if (!all_moving && !mouth &&
        normal.dot(-q0) < -static_cast<float>(options_.back_face_cosine) * normal.norm() * q0.norm())
      continue;
    bool any = false;
    for (int k = 0; k < 3; ++k) any = any || moving[static_cast<std::size_t>(triangles(k, t))] != 0;
    (any ? subset_triangle_ids_ : static_triangle_ids_).push_back(t);
    if (!any) continue;
    for (int k = 0; k < 3; ++k) {
      const int v = triangles(k, t);
      if (compact[static_cast<std::size_t>(v)] < 0) {
        compact[static_cast<std::size_t>(v)] = static_cast<int>(subset_vertex_ids_.size());
        subset_vertex_ids_.push_back(v);
      }
    }
  }
  subset_triangles_.resize(3, static_cast<Eigen::Index>(subset_triangle_ids_.size()));
  for (std::size_t i = 0; i < subset_triangle_ids_.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      subset_triangles_(k, static_cast<Eigen::Index>(i)) =
          compact[static_cast<std::size_t>(triangles(k, subset_triangle_ids_[i]))];
    }
  }
}

void StillReanimator::CompactSubset(const std::vector<std::uint8_t>& moving) {
  const auto m = static_cast<Eigen::Index>(subset_vertex_ids_.size());
  const bool has_segments = !model_.vertex_segments().empty();
  subset_static_.assign(static_cast<std::size_t>(m), 0);
  subset_segments_.assign(static_cast<std::size_t>(m), 0);
  subset_albedo_.resize(3, m);
  subset_neutral_.resize(3 * m);
  subset_basis_.resize(3 * m, model_.num_expression());
  for (Eigen::Index i = 0; i < m; ++i) {
    const int v = subset_vertex_ids_[static_cast<std::size_t>(i)];
    subset_static_[static_cast<std::size_t>(i)] = moving[static_cast<std::size_t>(v)] == 0;
    if (has_segments)
      subset_segments_[static_cast<std::size_t>(i)] = model_.vertex_segments()[static_cast<std::size_t>(v)];
    subset_albedo_.col(i) = albedo_.col(v);
    subset_neutral_.segment<3>(3 * i) = neutral_vertices_.segment<3>(3 * v);
    subset_basis_.middleRows(3 * i, 3) = model_.expression_basis().middleRows(3 * v, 3);
  }
  // The subset's vertices in the fitted configuration: colour (BGR), image position and depth.
  subset_fitted_color_.resize(static_cast<std::size_t>(m));
  subset_fitted_point_.resize(static_cast<std::size_t>(m));
  for (Eigen::Index i = 0; i < m; ++i) {
    const int v = subset_vertex_ids_[static_cast<std::size_t>(i)];
    subset_fitted_color_[static_cast<std::size_t>(i)] =
        cv::Vec3f(original_.vertex_color(2, v), original_.vertex_color(1, v), original_.vertex_color(0, v));
    subset_fitted_point_[static_cast<std::size_t>(i)] =
        cv::Vec4f(original_.vertex_image(0, v), original_.vertex_image(1, v), original_.vertex_depth[v], 0);
  }
}

void StillReanimator::ProjectOntoSpan(const std::vector<Eigen::VectorXf>& gammas) {
  const auto m = static_cast<Eigen::Index>(subset_vertex_ids_.size());
  // The range's mouths span an affine space of at most as many dimensions as there are mouths (16 for a
  // sentence: the visemes and the rest pose, against the model's 34 components): the subset's basis in
  // that span makes each frame's instance cheaper. gamma - fitted is projected onto the span (exact for
  // every mouth of the range and their combinations).
  span_.resize(0, 0);
  if (!gammas.empty()) {
    Eigen::MatrixXf differences(model_.num_expression(), static_cast<Eigen::Index>(gammas.size()));
    for (std::size_t i = 0; i < gammas.size(); ++i)
      differences.col(static_cast<Eigen::Index>(i)) = gammas[i] - fitted_gamma_;
    const Eigen::JacobiSVD<Eigen::MatrixXf> svd(differences, Eigen::ComputeThinU);
    const float largest = svd.singularValues().size() > 0 ? svd.singularValues()[0] : 0.0f;
    Eigen::Index rank = 0;
    while (rank < svd.singularValues().size() && svd.singularValues()[rank] > 1e-6f * largest) ++rank;
    if (rank < model_.num_expression()) {
      span_ = svd.matrixU().leftCols(rank);
      span_basis_ = subset_basis_ * span_;
      span_origin_ = subset_neutral_ + subset_basis_ * fitted_gamma_;
    }
  }
  // The largest displacement (mm) of a moving vertex per unit of coefficient change (Frobenius norm of
  // its 3 rows: an upper bound of their operator norm), and the image scale at the face's nearest point.
  // The vertices of the largest gains are followed exactly (RenderBlurred measures their motion), the
  // others by the largest gain among them.
  const RowMatrixXf& rows = span_.size() > 0 ? span_basis_ : subset_basis_;
  std::vector<std::pair<float, int>> gains;
  for (Eigen::Index i = 0; i < m; ++i) {
    if (subset_static_[static_cast<std::size_t>(i)] == 0) {
      gains.emplace_back(rows.middleRows(3 * i, 3).norm(), static_cast<int>(i));
    }
  }
  const std::size_t followed = std::min<std::size_t>(gains.size(), 2048);
  std::partial_sort(gains.begin(), gains.begin() + static_cast<std::ptrdiff_t>(followed), gains.end(),
                    [](const auto& a, const auto& b) { return a.first > b.first; });
  max_vertex_gain_ = gains.empty() ? 0.0f : gains.front().first;
  rest_vertex_gain_ = followed < gains.size() ? gains[followed].first : 0.0f;
  followed_rows_.resize(static_cast<Eigen::Index>(3 * followed), rows.cols());
  for (std::size_t k = 0; k < followed; ++k) {
    followed_rows_.middleRows(static_cast<Eigen::Index>(3 * k), 3) = rows.middleRows(3 * gains[k].second, 3);
  }
  float nearest_mm = std::numeric_limits<float>::infinity();
  for (std::size_t i = 0; i < original_.depth.size(); ++i) {
    if (original_.mask[i] != 0) nearest_mm = std::min(nearest_mm, original_.depth[i]);
  }
  pixels_per_mm_ = std::isfinite(nearest_mm) ? static_cast<float>(params_.focal_length_px) / nearest_mm : 0.0f;
}

void StillReanimator::FindRegion(const std::vector<Eigen::VectorXf>& gammas) {
  const Eigen::Matrix3Xi& triangles = model_.triangles();
  // The region frames can change: the moving triangles' pixels in the fitted image and wherever the
  // moving vertices go under the range's mouths, 3 px more for the soft edge.
  const int width = image_.cols, height = image_.rows;
  std::vector<std::uint8_t> subset_triangle(static_cast<std::size_t>(triangles.cols()), 0);
  for (int t : subset_triangle_ids_) subset_triangle[static_cast<std::size_t>(t)] = 1;
  double x0 = width, y0 = height, x1 = -1, y1 = -1;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const int t = original_.triangle[static_cast<std::size_t>(y) * width + x];
      if (t < 0 || subset_triangle[static_cast<std::size_t>(t)] == 0) continue;
      x0 = std::min<double>(x0, x), x1 = std::max<double>(x1, x), y0 = std::min<double>(y0, y),
      y1 = std::max<double>(y1, y);
    }
  }
  const Eigen::Matrix3d rotation = RotationFromAngles<double>(params_.rotation_rad);
  const Eigen::Vector2d center = ImageCenter(params_, width, height);
  Eigen::Matrix3Xf positions;
  for (const Eigen::VectorXf& gamma : gammas) {
    SubsetVertices(gamma, &positions);
    for (Eigen::Index i = 0; i < positions.cols(); ++i) {
      const Eigen::Vector3d q = rotation * positions.col(i).cast<double>() + params_.translation_mm;
      if (-q.z() <= render_options_.near_mm) continue;
      const Eigen::Vector3d uvw = ProjectToImage<double>(q, params_.focal_length_px, center.x(), center.y());
      if (uvw.x() < 0 || uvw.y() < 0 || uvw.x() > width - 1 || uvw.y() > height - 1) {
        x0 = std::min(x0, std::max(0.0, uvw.x())), x1 = std::max(x1, std::min(width - 1.0, uvw.x()));
        y0 = std::min(y0, std::max(0.0, uvw.y())), y1 = std::max(y1, std::min(height - 1.0, uvw.y()));
        continue;
      }
      x0 = std::min(x0, uvw.x()), x1 = std::max(x1, uvw.x()), y0 = std::min(y0, uvw.y()), y1 = std::max(y1, uvw.y());
    }
  }
  if (x1 < 0) {
    region_ = cv::Rect(0, 0, 0, 0);  // nothing that moves is visible: frames are the image
  } else {
    const int rx0 = static_cast<int>(std::floor(x0)) - 3, ry0 = static_cast<int>(std::floor(y0)) - 3;
    const int rx1 = static_cast<int>(std::ceil(x1)) + 4, ry1 = static_cast<int>(std::ceil(y1)) + 4;
    region_ = cv::Rect(rx0, ry0, rx1 - rx0, ry1 - ry0) & cv::Rect(0, 0, width, height);
  }
  if (num_moving_ == model_.num_vertices()) region_ = cv::Rect(0, 0, width, height);
}

void StillReanimator::PrepareStaticLayer(bool all_moving) {
  if (region_.empty()) return;
  const Eigen::Matrix3Xi& triangles = model_.triangles();
  const int width = image_.cols, height = image_.rows;
  // Rendering into the region alone: the same projection with the principal point moved.
  region_params_ = params_;
  region_params_.principal_point_px.x() += 0.5 * (width - region_.width) - region_.x;
  region_params_.principal_point_px.y() += 0.5 * (height - region_.height) - region_.y;
  region_options_ = render_options_;
  // With a range, faces turned away from the camera are never seen (the mesh is closed and oriented).
  region_options_.cull_backfaces = !all_moving;
  region_options_.width = region_.width;
  region_options_.height = region_.height;
  if (static_triangle_ids_.empty()) {
    static_layer_ = RenderedImage();
    static_layer_.width = region_.width;
    static_layer_.height = region_.height;
    static_layer_.mask.assign(static_cast<std::size_t>(region_.area()), 0);
    static_layer_.depth.assign(static_cast<std::size_t>(region_.area()), std::numeric_limits<float>::infinity());
    static_layer_.triangle.assign(static_cast<std::size_t>(region_.area()), -1);
  } else {
    Eigen::Matrix3Xi static_triangles(3, static_cast<Eigen::Index>(static_triangle_ids_.size()));
    for (std::size_t i = 0; i < static_triangle_ids_.size(); ++i) {
      static_triangles.col(static_cast<Eigen::Index>(i)) = triangles.col(static_triangle_ids_[i]);
    }
    Vertices(fitted_gamma_, &vertices_);
    renderer_.Render(vertices_, albedo_, static_triangles, model_.vertex_segments(), region_params_, region_options_,
                     &static_layer_);
  }
  // The static part's colour: where the fitted image showed it, the image itself; teeth the image did not
  // show (the upper teeth move with the head), the model's colour lit; hidden skin, the continued
  // background.
  static_color_.create(region_.size(), CV_32FC3);
  static_color_.setTo(cv::Scalar::all(0));
  for (int ry = 0; ry < region_.height; ++ry) {
    for (int rx = 0; rx < region_.width; ++rx) {
      const std::size_t i = static_cast<std::size_t>(ry) * region_.width + rx;
      if (static_layer_.mask[i] == 0) continue;
      const int x = rx + region_.x, y = ry + region_.y;
      const std::size_t full = static_cast<std::size_t>(y) * width + x;
      const int t = static_triangle_ids_[static_cast<std::size_t>(static_layer_.triangle[i])];
      const float* c = &static_layer_.color[3 * i];
      cv::Vec3f out(c[2], c[1], c[0]);
      if (!options_.image_detail) {
        // the rendered colour
      } else if (original_.mask[full] != 0 && SharesVertex(triangles, original_.triangle[full], t)) {
        out = image_f32_.at<cv::Vec3f>(y, x);
      } else if (InsideMouth(static_layer_.segment[i])) {
        if (InsideCavity(static_layer_.segment[i])) out *= static_cast<float>(options_.cavity_light);
      } else {
        out = original_mask_.at<std::uint8_t>(y, x) != 0 ? image_f32_.at<cv::Vec3f>(y, x)
                                                         : background_f32_.at<cv::Vec3f>(y, x);
      }
      static_color_.at<cv::Vec3f>(ry, rx) = out;
    }
  }
}

void StillReanimator::SubsetVertices(const Eigen::VectorXf& gamma, Eigen::Matrix3Xf* vertices) const {
  CheckGamma(gamma);
  vertices->resize(3, static_cast<Eigen::Index>(subset_vertex_ids_.size()));
  Eigen::Map<Eigen::VectorXf> flat(vertices->data(), vertices->size());
  if (span_.size() > 0) {
    flat.noalias() = span_origin_;
    flat.noalias() += span_basis_ * (span_.transpose() * (gamma - fitted_gamma_));
    return;
  }
  flat.noalias() = subset_neutral_;
  if (gamma.size() > 0) flat.noalias() += subset_basis_ * gamma;
}

// The colour of the moving part at region pixel i (image pixel x, y): see the header (image_detail.h).
cv::Vec3f StillReanimator::MovingColor(const detail::OriginalView& view, const RenderedImage& render, std::size_t i,
                                       int x, int y) const {
  const int t_subset = render.triangle[i];
  const int t = subset_triangle_ids_[static_cast<std::size_t>(t_subset)];
  const float* b = &render.barycentric[3 * i];
  // The rendered colour now (static vertices keep their fitted colour: their normals lack the
  // triangles outside the subset), then, and the point's image position and depth then.
  cv::Vec3f rendered(0, 0, 0), before(0, 0, 0);
  cv::Vec4f then(0, 0, 0, 0);
  for (int k = 0; k < 3; ++k) {
    const auto sv = static_cast<std::size_t>(subset_triangles_(k, t_subset));
    rendered += b[k] * now_[sv];
    before += b[k] * subset_fitted_color_[sv];
    then += b[k] * subset_fitted_point_[sv];
  }
  // Hidden skin that now shows: what the image shows at this pixel, continued beyond the old outline; the
  // model's own colour of hidden skin is not the image's (hair over the head's side, say).
  return detail::ImageDetailColor(view, rendered, before, then[0], then[1], then[2], t, render.segment[i], x, y, [&] {
    return original_mask_.at<std::uint8_t>(y, x) != 0 ? image_f32_.at<cv::Vec3f>(y, x)
                                                      : background_f32_.at<cv::Vec3f>(y, x);
  });
}

// One sub-frame over the region: the moving part (`render`, subset ids) in front of the static layer,
// coloured as the header says, composited over the continued background and added to `sum_f32`
// (region size).
void StillReanimator::ComposeFace(const RenderedImage& render, cv::Mat* sum_f32) const {
  const cv::Size size = region_.size();
  // The current colours of the subset's vertices (BGR).
  now_.resize(subset_vertex_ids_.size());
  for (std::size_t sv = 0; sv < now_.size(); ++sv) {
    now_[sv] = subset_static_[sv] ? subset_fitted_color_[sv]
                                  : cv::Vec3f(render.vertex_color(2, static_cast<Eigen::Index>(sv)),
                                              render.vertex_color(1, static_cast<Eigen::Index>(sv)),
                                              render.vertex_color(0, static_cast<Eigen::Index>(sv)));
  }
  detail::OriginalView view;
  view.image_f32 = &image_f32_;
  view.render = &original_;
  view.region = cv::Rect(0, 0, image_.cols, image_.rows);
  view.triangles = &model_.triangles();
  view.image_detail = options_.image_detail;
  view.visibility_tolerance_mm = static_cast<float>(options_.visibility_tolerance_mm);
  view.max_shading_ratio = static_cast<float>(options_.max_shading_ratio);
  view.cavity_light = static_cast<float>(options_.cavity_light);
  cv::Mat& face = face_scratch_;
  cv::Mat& mask = mask_scratch_;
  face.create(size, CV_32FC3);
  mask.create(size, CV_8U);
  mask.setTo(cv::Scalar(0));
  bool any = false;
  for (int ry = 0; ry < size.height; ++ry) {
    for (int rx = 0; rx < size.width; ++rx) {
      const std::size_t i = static_cast<std::size_t>(ry) * size.width + rx;
      const int x = rx + region_.x, y = ry + region_.y;
      const bool moving =
          render.mask[i] != 0 && (static_layer_.mask[i] == 0 || render.depth[i] <= static_layer_.depth[i]);
      cv::Vec3f out;
      if (moving) {
        out = MovingColor(view, render, i, x, y);
      } else if (static_layer_.mask[i] != 0) {
        out = static_color_.at<cv::Vec3f>(ry, rx);  // the static part, as it looks in every frame
      } else {
        continue;
      }
      mask.at<std::uint8_t>(ry, rx) = 255;
      face.at<cv::Vec3f>(ry, rx) = out;
      any = true;
    }
  }
  if (last_face_mask_.empty()) {
    last_face_mask_ = cv::Mat(image_.size(), CV_8U, cv::Scalar(0));
    mask.copyTo(last_face_mask_(region_));
  }
  // Anti-aliased edges over the continued background (the region's border is not an edge), added to
  // the sub-frames' sum.
  const cv::Mat alpha = any ? CoverageFromMask(mask) : cv::Mat(size, CV_32F, cv::Scalar(0));
  for (int ry = 0; ry < size.height; ++ry) {
    const auto* a = alpha.ptr<float>(ry);
    const auto* f = face.ptr<cv::Vec3f>(ry);
    const auto* g = background_f32_.ptr<cv::Vec3f>(ry + region_.y) + region_.x;
    auto* o = sum_f32->ptr<cv::Vec3f>(ry);
    for (int rx = 0; rx < size.width; ++rx) {
      o[rx] += a[rx] > 0 ? cv::Vec3f(a[rx] * f[rx] + (1 - a[rx]) * g[rx]) : g[rx];
    }
  }
}

void StillReanimator::RenderFrame(const Eigen::VectorXf& gamma, cv::Mat* out_bgr8) { RenderBlurred({gamma}, out_bgr8); }

void StillReanimator::RenderBlurred(const std::vector<Eigen::VectorXf>& gammas, cv::Mat* out_bgr8) {
  if (gammas.empty()) throw OptionsError("StillReanimator::RenderBlurred: no sub-frames");
  for (const Eigen::VectorXf& gamma : gammas) CheckGamma(gamma);
  image_.copyTo(*out_bgr8);
  last_face_mask_.release();
  if (region_.empty()) return;
  const auto t0 = std::chrono::steady_clock::now();
  // As many sub-frames as keep neighbouring ones within min_blur_motion_px of each other in the image (a
  // bound from the basis' largest vertex rows), evenly chosen from those given: the mean of sub-frames
  // that differ by less than that is the same picture (a mouth at rest needs one render, not four).
  std::vector<Eigen::VectorXf> chosen;
  const std::vector<Eigen::VectorXf>* subframes = &gammas;
  if (gammas.size() > 1 && max_vertex_gain_ > 0 && options_.min_blur_motion_px > 0) {
    // The path of the fastest vertex over the frame (mm): the followed vertices' own steps, the others'
    // bounded by their largest gain.
    float path = 0;
    for (std::size_t k = 1; k < gammas.size(); ++k) {
      const Eigen::VectorXf step = span_.size() > 0 ? Eigen::VectorXf(span_.transpose() * (gammas[k] - gammas[k - 1]))
                                                    : Eigen::VectorXf(gammas[k] - gammas[k - 1]);
      const Eigen::VectorXf moved = followed_rows_ * step;
      float largest = rest_vertex_gain_ * step.norm();
      for (Eigen::Index v = 0; v + 2 < moved.size(); v += 3) largest = std::max(largest, moved.segment<3>(v).norm());
      path += largest;
    }
    const double motion_px = static_cast<double>(path * pixels_per_mm_);
    const auto needed = static_cast<std::size_t>(std::ceil(motion_px / options_.min_blur_motion_px));
    const std::size_t n = std::clamp<std::size_t>(needed, 1, gammas.size());
    if (n < gammas.size()) {
      for (std::size_t k = 0; k < n; ++k) {
        chosen.push_back(gammas[std::min(gammas.size() - 1, (2 * k + 1) * gammas.size() / (2 * n))]);
      }
      subframes = &chosen;
    }
  }
  if (renders_.size() < subframes->size()) renders_.resize(subframes->size());
  for (std::size_t s = 0; s < subframes->size(); ++s) {
    SubsetVertices((*subframes)[s], &vertices_);
    renderer_.Render(vertices_, subset_albedo_, subset_triangles_, subset_segments_, region_params_, region_options_,
                     &renders_[s]);
  }
  const auto t1 = std::chrono::steady_clock::now();
  timings_.render_s += std::chrono::duration<double>(t1 - t0).count();
  timings_.subframes += static_cast<int>(subframes->size());
  // Outside the region the frame is the image; inside, each sub-frame composed over the continued
  // background, then averaged (motion blur).
  sum_f32_.create(region_.size(), CV_32FC3);
  sum_f32_.setTo(cv::Scalar::all(0));
  for (std::size_t s = 0; s < subframes->size(); ++s) {
    ComposeFace(renders_[s], &sum_f32_);
  }
  cv::Mat roi = (*out_bgr8)(region_);
  sum_f32_.convertTo(roi, CV_8UC3, 255.0 / static_cast<double>(subframes->size()));
  timings_.compose_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
}

}  // namespace mm
