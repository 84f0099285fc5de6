// The renderer of the imaging model (seed paper section 3.1): our own z-buffer rasterizer.
//
// Per frame: vertices go to the camera frame and are shaded per vertex (runtime/render/shading.h, area-weighted
// vertex normals); triangles are rasterized into a visibility buffer (nearest 1/w and triangle id per
// sample, watertight fixed-point edge functions with 8 sub-pixel bits and the top-left fill rule); a
// resolve pass then computes per pixel the perspective-correct barycentric coordinates, the colour
// (interpolated vertex colours), the depth, the segment and the mask. Occlusion is by depth only, so teeth
// and the mouth interior behind the lips, and the far side of a turned head, are hidden exactly where
// nearer surface covers them.
//
// Anti-aliasing (RenderOptions::antialias = n > 1, odd): n x n samples per pixel, the colour is their
// mean (background included), `coverage` the covered fraction; depth, triangle id, barycentrics, segment
// and mask come from the centre sample, which is the pixel centre, so they equal the n = 1 result.
//
// Limits: triangles with a vertex closer than near_mm (or behind the camera), or projecting farther than
// 100,000 px from the image, are skipped (no clipping).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "formats/fit_file.h"

namespace mm {

struct RenderOptions {
  int width = 640;              // pixels, 1..16384
  int height = 480;             // pixels, 1..16384
  int antialias = 1;            // samples per pixel along each axis: 1 (off), 3, 5 or 7
  bool cull_backfaces = false;  // skip triangles whose front (counter-clockwise) side faces away
  double near_mm = 1.0;         // > 0: triangles with a vertex at a smaller depth are skipped
  Eigen::Vector3f background_rgb = Eigen::Vector3f::Zero();  // colour of uncovered pixels
  bool compute_visibility = true;                            // fill RenderedImage::vertex_visible
  double visibility_tolerance_mm = 1.0;  // >= 0: a vertex this much behind the z-buffer still counts as visible

  // Empty when valid, else one line naming the field, its value and the rule.
  std::string Validate() const;
  void Check() const;  // throws OptionsError with Validate()'s message
};

// The ranges of RenderParameters that describe a camera at all: a focal length of 1e-30 px, a pitch of
// 1e308 degrees or a face 1000 km away give a blank image, not a picture.
inline constexpr double kMinFocalLengthPx = 1.0;
inline constexpr double kMaxFocalLengthPx = 1e7;
inline constexpr double kMaxRotationRad = 4 * 3.14159265358979323846;  // two turns either way
inline constexpr double kMaxTranslationMm = 1e6;                       // 1 km

// Empty when `p` can be rendered, else one line naming the field, its value and the rule (finite values,
// focal_length_px in kMin..kMaxFocalLengthPx, angles within kMaxRotationRad, translation within
// kMaxTranslationMm, non-zero light_direction, shininess >= 0). Check... throws OptionsError.
std::string ValidateRenderParameters(const RenderParameters& p);
void CheckRenderParameters(const RenderParameters& p);

// Segment value of pixels no triangle covers.
inline constexpr std::uint8_t kNoSegment = 255;

struct RenderedImage {
  int width = 0, height = 0;
  // Per pixel, row-major (index y * width + x).
  std::vector<float> color;            // 3 per pixel, r,g,b (not clamped)
  std::vector<float> depth;            // mm (w = -z in the camera frame); +infinity where uncovered
  std::vector<std::int32_t> triangle;  // triangle id, -1 where uncovered
  std::vector<float> barycentric;      // 3 per pixel, perspective-correct weights of the triangle's vertices
  std::vector<std::uint8_t> segment;   // Segment of the vertex with the largest weight, kNoSegment if uncovered
  std::vector<std::uint8_t> mask;      // 1 where a triangle covers the pixel centre
  std::vector<float> coverage;         // covered fraction of the pixel's samples (0 or 1 without anti-aliasing)
  // Per vertex.
  Eigen::Matrix2Xf vertex_image;             // 2 by #N, image position (px); NaN when not projectable
  Eigen::VectorXf vertex_depth;              // #N, mm
  Eigen::Matrix3Xf vertex_color;             // 3 by #N, shaded colour I of runtime/render/shading.h
  std::vector<std::uint8_t> vertex_visible;  // #N: 1 when in the image and no surface nearer by more than
                                             // visibility_tolerance_mm covers its (rounded) pixel

  Eigen::Vector3f Color(int x, int y) const {
    const float* c = &color[3 * (static_cast<std::size_t>(y) * width + x)];
    return Eigen::Vector3f(c[0], c[1], c[2]);
  }
  // 8-bit BGR for cv::imwrite: round(255 * clamp(c, 0, 1)).
  cv::Mat ToBgr8() const;
};

class MorphableModel;
struct Instance;

// Holds scratch buffers between frames: rendering the same size again allocates nothing. Not thread-safe:
// use one Renderer per thread (a MorphableModel can be shared).
class Renderer {
 public:
  // An instance of `model` (its triangles and segments).
  void Render(const MorphableModel& model, const Instance& instance, const RenderParameters& params,
              const RenderOptions& options, RenderedImage* out);

  // vertices, albedo: 3 by #N (model frame, mm; reflectance). triangles: 3 by #T vertex ids (not checked
  // again here beyond a debug assertion: callers pass a validated mesh). vertex_segments: #N or empty (all
  // skin). Throws OptionsError for invalid options or mismatched sizes.
  void Render(const Eigen::Matrix3Xf& vertices, const Eigen::Matrix3Xf& albedo, const Eigen::Matrix3Xi& triangles,
              const std::vector<std::uint8_t>& vertex_segments, const RenderParameters& params,
              const RenderOptions& options, RenderedImage* out);

 private:
  // The steps of a frame, in order (rasterizer.cc).
  struct SampleResolver;  // perspective-correct barycentrics, colour and segment of one sample
  void TransformAndShadeVertices(const Eigen::Matrix3Xf& vertices, const Eigen::Matrix3Xf& albedo,
                                 const Eigen::Matrix3Xi& triangles, const RenderParameters& params,
                                 const RenderOptions& options, RenderedImage* out);
  void RasterizeVisibility(const Eigen::Matrix3Xi& triangles, const RenderOptions& options);
  void ResolveSingleSample(const SampleResolver& resolver, const RenderOptions& options, RenderedImage* out);
  void ResolveAntialiased(const SampleResolver& resolver, const RenderOptions& options, RenderedImage* out);
  static void ComputeVertexVisibility(const Eigen::Matrix3Xi& triangles, const RenderOptions& options,
                                      RenderedImage* out);

  Eigen::Matrix3Xf normals_, points_cam_;
  std::vector<float> screen_;        // 3 per vertex: u, v (sample grid), 1/w; u = NaN when not projectable
  std::vector<std::int32_t> fixed_;  // 2 per vertex: u, v (sample grid) in 1/256 sample
  std::vector<float> sample_inv_w_;
  std::vector<std::int32_t> sample_triangle_;
  std::vector<float> sample_color_;
};

// Placement helper for tools and tests: a translation that puts the centre of the vertices' bounding box
// on the optical axis, at the distance where its bounding sphere fills `fill` (0..1] of the smaller image
// side, for the given rotation and focal length.
RenderParameters FrameVertices(const Eigen::Matrix3Xf& vertices, const RenderParameters& base, int width, int height,
                               double fill = 0.8);

}  // namespace mm
