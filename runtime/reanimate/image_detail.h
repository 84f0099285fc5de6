// The image-detail colour transfer shared by the still and the video reanimators (still_reanimator.h has
// the rules): a surface point of the new face takes the original image's pixel at the point's position in
// the original configuration (the fit of a still, the track of a video frame), times the ratio of the
// rendered luminances now and then, where the original z-buffer shows that point; the rendered colour
// where the original hid it (teeth, the mouth's interior, inner lips); the image beyond the original
// outline and at hidden skin (the rendered colour where the image shows the old mouth at that pixel).
// Internal to mm_runtime_reanimate.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <opencv2/core.hpp>

#include "runtime/model/morphable_model.h"
#include "runtime/render/rasterizer.h"

namespace mm::detail {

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

// Teeth and the mouth's interior: inside the cavity, shaded by the lips in reality.
inline bool InsideCavity(std::uint8_t segment) {
  return segment == static_cast<std::uint8_t>(Segment::kMouthInterior) ||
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

// The original configuration as the transfer sees it.
struct OriginalView {
  const cv::Mat* image_f32 = nullptr;           // the original image (or a part), CV_32FC3 BGR 0..1
  cv::Point image_origin;                       // image_f32's top-left pixel in the image (0, 0: all of it)
  const RenderedImage* render = nullptr;        // the original configuration, rendered over `region`
  cv::Rect region;                              // the render's pixels in the image (the whole image: a full render)
  const Eigen::Matrix3Xi* triangles = nullptr;  // the model's: the render's triangle ids index them
  bool image_detail = true;                     // false: the rendered colour everywhere (the paper)
  float visibility_tolerance_mm = 2;
  float max_shading_ratio = 2;
  float cavity_light = 0.6f;
  // Points that moved by more than a pixel and were not clearly seen take the rendered colour (below).
  bool render_moved_unseen = false;
};

// The colour (BGR, 0..1) of the new face at image pixel (x, y), which shows model triangle `t` of segment
// `segment`: `rendered` its rendered colour now, `before` the same surface point's rendered colour in the
// original configuration, (px, py) its image position there (NaN: not projectable) and `depth_mm` its
// depth. `hidden_skin()` gives the colour of skin the original did not show (called only then).
template <typename HiddenSkin>
cv::Vec3f ImageDetailColor(const OriginalView& o, cv::Vec3f rendered, cv::Vec3f before, float px, float py,
                           float depth_mm, int t, std::uint8_t segment, int x, int y, const HiddenSkin& hidden_skin) {
  const cv::Mat& image = *o.image_f32;
  cv::Vec3f out = rendered;
  if (InsideCavity(segment)) out *= o.cavity_light;
  if (!o.image_detail || !std::isfinite(px)) return out;
  const int qx = static_cast<int>(std::lround(px)), qy = static_cast<int>(std::lround(py));
  const auto ox = static_cast<float>(o.image_origin.x), oy = static_cast<float>(o.image_origin.y);
  if (qx < o.image_origin.x || qy < o.image_origin.y || qx >= o.image_origin.x + image.cols ||
      qy >= o.image_origin.y + image.rows)
    return out;
  // The original render at the point's pixel there (outside its region nothing was rendered).
  const int rx = qx - o.region.x, ry = qy - o.region.y;
  const bool in_region = rx >= 0 && ry >= 0 && rx < o.region.width && ry < o.region.height;
  const std::size_t j = in_region ? static_cast<std::size_t>(ry) * o.region.width + rx : 0;
  const bool covered = in_region && o.render->mask[j] != 0;
  // With render_moved_unseen: a point that moved by more than a pixel and that the original did not show
  // clearly (on or beyond its outline, where the image mixes face and background; in front of the
  // z-buffer, at an inner silhouette; behind it, hidden; another surface there) takes the rendered colour: the image's
  // few pixels there stretch over many now, or belong to another surface (a chin turning to the camera as the mouth
  // closes).
  const bool moved = std::abs(px - static_cast<float>(x)) + std::abs(py - static_cast<float>(y)) > 1.0f;
  if (o.render_moved_unseen && moved) {
    const auto at = [&](int dx, int dy) {
      const int ax = rx + dx, ay = ry + dy;
      return ax >= 0 && ay >= 0 && ax < o.region.width && ay < o.region.height &&
             o.render->mask[static_cast<std::size_t>(ay) * o.region.width + ax] != 0;
    };
    if (!covered || !at(-1, 0) || !at(1, 0) || !at(0, -1) || !at(0, 1)) return out;
    if (!SharesVertex(*o.triangles, o.render->triangle[j], t) &&
        std::abs(o.render->depth[j] - depth_mm) > o.visibility_tolerance_mm)
      return out;
    // Another surface at the same depth (where the chin's underside meets the neck): the original render
    // there is not this point's colour then.
    const float* shown = &o.render->color[3 * j];
    const float y_shown = 0.3f * shown[0] + 0.59f * shown[1] + 0.11f * shown[2];
    const float y_point = 0.11f * before[0] + 0.59f * before[1] + 0.3f * before[2];
    if (std::abs(y_shown - y_point) > 0.08f) return out;
  }
  // Visible there: the same triangle or a neighbour won the z-buffer (exact where nothing moved, also at
  // grazing angles, where depths change by millimetres within a pixel), or the z-buffer's depth is the
  // point's.
  if (covered && (SharesVertex(*o.triangles, o.render->triangle[j], t) ||
                  std::abs(o.render->depth[j] - depth_mm) <= o.visibility_tolerance_mm)) {
    // A point that moved by less than a third of a pixel keeps its own pixel: resampling the image by a
    // sub-pixel shift would make still parts (hair, craquelure) shimmer.
    const bool still = std::abs(px - static_cast<float>(x)) < 0.33f && std::abs(py - static_cast<float>(y)) < 0.33f;
    const cv::Vec3f seen =
        still ? image.at<cv::Vec3f>(y - o.image_origin.y, x - o.image_origin.x) : Sample(image, px - ox, py - oy);
    // The shading change as a ratio of luminances (one factor for the three channels, so the image's hue
    // stays) where the rendered colour is bright enough to divide by, else additive.
    const float y_before = 0.11f * before[0] + 0.59f * before[1] + 0.3f * before[2];
    const float y_now = 0.11f * rendered[0] + 0.59f * rendered[1] + 0.3f * rendered[2];
    return y_before > 0.1f ? seen * std::clamp(y_now / y_before, 1.0f / o.max_shading_ratio, o.max_shading_ratio)
                           : seen + rendered - before;
  }
  if (!covered) {
    // The point lies just beyond the original face's rasterized outline (a silhouette a pixel wider than
    // before): the image there, not the model's colour, so the outline keeps its look.
    return Sample(image, px - ox, py - oy);
  }
  // Skin hidden in the original that now shows (behind an inner silhouette that moved by a pixel, the neck
  // under a rising chin): hidden_skin(), unless the original showed its mouth at this pixel (a chin that
  // rises into where an open mouth was: the image there is lips and teeth); teeth and the inner mouth keep
  // the rendered colour.
  if (InsideMouth(segment)) return out;
  const int hx = x - o.region.x, hy = y - o.region.y;
  if (hx >= 0 && hy >= 0 && hx < o.region.width && hy < o.region.height) {
    const std::size_t h = static_cast<std::size_t>(hy) * o.region.width + hx;
    if (o.render->mask[h] != 0 && InsideMouth(o.render->segment[h])) return out;
  }
  return hidden_skin();
}

}  // namespace mm::detail
