#include "runtime/render/rasterizer.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <sstream>

#include "formats/error.h"
#include "runtime/model/morphable_model.h"
#include "runtime/render/camera.h"
#include "runtime/render/shading.h"

namespace mm {

namespace {

constexpr int kSubpixelBits = 8;
constexpr float kSubpixelScale = 1 << kSubpixelBits;
constexpr float kGuardBandPx = 100000.0f;  // x 7 samples x 256 stays below 2^31

inline std::int64_t FloorDiv(std::int64_t a, std::int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }
inline std::int64_t CeilDiv(std::int64_t a, std::int64_t b) { return -FloorDiv(-a, b); }

// Edge a -> b of a triangle oriented so that all three edge functions are positive inside.
// E(p) = (p.x - a.x) dy - (p.y - a.y) dx. Top-left rule (y down): a pixel centre exactly on the edge
// belongs to the triangle when the edge is a left edge (dy > 0) or a top edge (dy == 0, dx < 0).
struct Edge {
  std::int64_t dx, dy, bias;
  Edge(std::int64_t ax, std::int64_t ay, std::int64_t bx, std::int64_t by)
      : dx(bx - ax), dy(by - ay), bias((dy > 0 || (dy == 0 && dx < 0)) ? 0 : -1) {}
};

inline float Cross2(float ax, float ay, float bx, float by) { return ax * by - ay * bx; }

// Round half away from zero without a libm call (|x| < 2^31).
inline std::int32_t RoundToInt(float x) { return static_cast<std::int32_t>(x + (x >= 0.0f ? 0.5f : -0.5f)); }

}  // namespace

std::string RenderOptions::Validate() const {
  std::ostringstream e;
  if (width < 1 || width > 16384) {
    e << "RenderOptions.width: is " << width << "; must be in 1..16384";
  } else if (height < 1 || height > 16384) {
    e << "RenderOptions.height: is " << height << "; must be in 1..16384";
  } else if (antialias < 1 || antialias > 7 || antialias % 2 == 0) {
    e << "RenderOptions.antialias: is " << antialias << "; must be 1, 3, 5 or 7 (odd, so a sample is the pixel centre)";
  } else if (!(near_mm > 0) || !std::isfinite(near_mm)) {
    e << "RenderOptions.near_mm: is " << near_mm << "; must be finite and > 0";
  } else if (!background_rgb.allFinite()) {
    e << "RenderOptions.background_rgb: is not finite; must be three finite values";
  } else if (!(visibility_tolerance_mm >= 0) || !std::isfinite(visibility_tolerance_mm)) {
    e << "RenderOptions.visibility_tolerance_mm: is " << visibility_tolerance_mm << "; must be finite and >= 0";
  } else if (static_cast<long long>(width) * height * antialias * antialias > (1LL << 26)) {
    e << "RenderOptions: width * height * antialias^2 is "
      << static_cast<long long>(width) * height * antialias * antialias
      << "; must be at most 2^26 (67,108,864 samples)";
  }
  return e.str();
}

std::string ValidateRenderParameters(const RenderParameters& p) {
  std::ostringstream e;
  auto finite = [&](const char* name, const auto& value) {
    if (e.tellp() == 0 && !value.allFinite()) e << "RenderParameters." << name << ": is not finite; must be finite";
  };
  finite("rotation_rad", p.rotation_rad);
  finite("translation_mm", p.translation_mm);
  finite("principal_point_px", p.principal_point_px);
  finite("ambient_rgb", p.ambient_rgb);
  finite("directional_rgb", p.directional_rgb);
  finite("light_direction", p.light_direction);
  finite("gains", p.gains);
  finite("offsets", p.offsets);
  if (e.tellp() != 0) return e.str();
  if (!(p.focal_length_px >= kMinFocalLengthPx && p.focal_length_px <= kMaxFocalLengthPx)) {
    e << "RenderParameters.focal_length_px: is " << p.focal_length_px << "; must be in " << kMinFocalLengthPx << ".."
      << kMaxFocalLengthPx;
  } else if (p.rotation_rad.cwiseAbs().maxCoeff() > kMaxRotationRad) {
    e << "RenderParameters.rotation_rad: is (" << p.rotation_rad.transpose() << "); each angle must be within +-"
      << kMaxRotationRad << " (two turns)";
  } else if (p.translation_mm.cwiseAbs().maxCoeff() > kMaxTranslationMm) {
    e << "RenderParameters.translation_mm: is (" << p.translation_mm.transpose() << "); must be within +-"
      << kMaxTranslationMm << " mm";
  } else if (!(p.light_direction.norm() > 0)) {
    e << "RenderParameters.light_direction: is (0, 0, 0); must be a non-zero vector";
  } else if (!std::isfinite(p.specular)) {
    e << "RenderParameters.specular: is " << p.specular << "; must be finite";
  } else if (!(p.shininess >= 0) || !std::isfinite(p.shininess)) {
    e << "RenderParameters.shininess: is " << p.shininess << "; must be finite and >= 0";
  } else if (!std::isfinite(p.color_contrast)) {
    e << "RenderParameters.color_contrast: is " << p.color_contrast << "; must be finite";
  }
  return e.str();
}

void CheckRenderParameters(const RenderParameters& p) {
  const std::string message = ValidateRenderParameters(p);
  if (!message.empty()) throw OptionsError(message);
}

void RenderOptions::Check() const {
  const std::string message = Validate();
  if (!message.empty()) throw OptionsError(message);
}

cv::Mat RenderedImage::ToBgr8() const {
  cv::Mat image(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y) {
    auto* row = image.ptr<std::uint8_t>(y);
    for (int x = 0; x < width; ++x) {
      const float* c = &color[3 * (static_cast<std::size_t>(y) * width + x)];
      for (int k = 0; k < 3; ++k) {
        const float v = std::min(1.0f, std::max(0.0f, c[k]));
        row[3 * x + (2 - k)] = static_cast<std::uint8_t>(std::lround(255.0f * v));
      }
    }
  }
  return image;
}

namespace {

void ResizePixelOutputs(int width, int height, RenderedImage* out) {
  const std::size_t num_pixels = static_cast<std::size_t>(width) * height;
  out->color.resize(3 * num_pixels);
  out->depth.resize(num_pixels);
  out->triangle.resize(num_pixels);
  out->barycentric.resize(3 * num_pixels);
  out->segment.resize(num_pixels);
  out->mask.resize(num_pixels);
  out->coverage.resize(num_pixels);
}

void CheckRenderInputs(const Eigen::Matrix3Xf& vertices, const Eigen::Matrix3Xf& albedo,
                       const Eigen::Matrix3Xi& triangles, const std::vector<std::uint8_t>& vertex_segments,
                       const RenderParameters& params, const RenderOptions& options) {
  options.Check();
  const int num_vertices = static_cast<int>(vertices.cols());
  if (albedo.cols() != num_vertices) {
    throw OptionsError("albedo: has " + std::to_string(albedo.cols()) + " columns; must match the " +
                       std::to_string(num_vertices) + " vertices");
  }
  if (!vertex_segments.empty() && static_cast<int>(vertex_segments.size()) != num_vertices) {
    throw OptionsError("vertex_segments: has " + std::to_string(vertex_segments.size()) +
                       " labels; must be empty or one per vertex (" + std::to_string(num_vertices) + ")");
  }
  CheckRenderParameters(params);
  assert(triangles.size() == 0 || (triangles.minCoeff() >= 0 && triangles.maxCoeff() < num_vertices));
  (void)triangles;
}

}  // namespace

// Per sample of the resolve loops: inlined by force (GCC otherwise calls it out of line: ~2% more
// instructions per frame at antialias 3, callgrind).
#define MM_RESOLVE_INLINE [[gnu::always_inline]] inline

// Perspective-correct weights of sample (sx, sy) on triangle t: screen-space weights divided by depth,
// renormalised.
struct Renderer::SampleResolver {
  const int* tri;                // 3 per triangle
  const float* vcolor;           // 3 per vertex, shaded
  const float* screen;           // 3 per vertex: u, v (sample grid), 1/w
  const std::uint8_t* segments;  // per vertex, or nullptr (all skin)

  // Writes the colour to `c`, the weights to `b`; returns the depth 1 / sum(lambda_i / w_i).
  MM_RESOLVE_INLINE float Resolve(int sx, int sy, int t, float* b, float* c) const {
    const int v0 = tri[3 * t], v1 = tri[3 * t + 1], v2 = tri[3 * t + 2];
    const float* s0 = screen + 3 * static_cast<std::size_t>(v0);
    const float* s1 = screen + 3 * static_cast<std::size_t>(v1);
    const float* s2 = screen + 3 * static_cast<std::size_t>(v2);
    const float fx = static_cast<float>(sx), fy = static_cast<float>(sy);
    const float l0 = Cross2(s1[0] - fx, s1[1] - fy, s2[0] - fx, s2[1] - fy);
    const float l1 = Cross2(s2[0] - fx, s2[1] - fy, s0[0] - fx, s0[1] - fy);
    const float l2 = Cross2(s0[0] - fx, s0[1] - fy, s1[0] - fx, s1[1] - fy);
    const float h0 = l0 * s0[2], h1 = l1 * s1[2], h2 = l2 * s2[2];
    const float inv_h = 1.0f / (h0 + h1 + h2);
    b[0] = h0 * inv_h;
    b[1] = h1 * inv_h;
    b[2] = h2 * inv_h;
    const float* c0 = vcolor + 3 * static_cast<std::size_t>(v0);
    const float* c1 = vcolor + 3 * static_cast<std::size_t>(v1);
    const float* c2 = vcolor + 3 * static_cast<std::size_t>(v2);
    for (int k = 0; k < 3; ++k) c[k] = b[0] * c0[k] + b[1] * c1[k] + b[2] * c2[k];
    return (l0 + l1 + l2) * inv_h;
  }
  // The segment of the vertex with the largest weight.
  MM_RESOLVE_INLINE std::uint8_t SegmentOf(int t, const float* b) const {
    if (segments == nullptr) return static_cast<std::uint8_t>(Segment::kSkin);
    const int k = (b[0] >= b[1] && b[0] >= b[2]) ? 0 : (b[1] >= b[2] ? 1 : 2);
    return segments[tri[3 * t + k]];
  }
};

// ---- vertex stage: camera frame, normals, shading, projection ----
void Renderer::TransformAndShadeVertices(const Eigen::Matrix3Xf& vertices, const Eigen::Matrix3Xf& albedo,
                                         const Eigen::Matrix3Xi& triangles, const RenderParameters& params,
                                         const RenderOptions& options, RenderedImage* out) {
  const int num_vertices = static_cast<int>(vertices.cols());
  const int width = options.width, height = options.height, ns = options.antialias;
  const Eigen::Matrix3f rotation = RotationFromAngles<float>(params.rotation_rad.cast<float>());
  const Eigen::Vector3f translation = params.translation_mm.cast<float>();
  ComputeVertexNormals(vertices, triangles, &normals_);
  points_cam_.resize(3, num_vertices);
  points_cam_.noalias() = rotation * vertices;
  points_cam_.colwise() += translation;
  const ShadingParameters<float> shading = ShadingParameters<float>::From(params);
  const Eigen::Vector2d center = ImageCenter(params, width, height);
  const float focal = static_cast<float>(params.focal_length_px);
  const float cx = static_cast<float>(center.x()), cy = static_cast<float>(center.y());
  const float near_mm = static_cast<float>(options.near_mm);
  const float nan = std::numeric_limits<float>::quiet_NaN();

  out->width = width;
  out->height = height;
  out->vertex_color.resize(3, num_vertices);
  out->vertex_image.resize(2, num_vertices);
  out->vertex_depth.resize(num_vertices);
  screen_.resize(3 * static_cast<std::size_t>(num_vertices));
  fixed_.resize(2 * static_cast<std::size_t>(num_vertices));
  for (int v = 0; v < num_vertices; ++v) {
    const Eigen::Vector3f q = points_cam_.col(v);
    const Eigen::Vector3f n = rotation * normals_.col(v);
    out->vertex_color.col(v) = ShadeVertex<float>(albedo.col(v), n, q, shading);
    const float w = -q.z();
    float* s = &screen_[3 * static_cast<std::size_t>(v)];
    out->vertex_depth[v] = w;
    if (w < near_mm) {
      out->vertex_image.col(v).setConstant(nan);
      s[0] = nan;
      continue;
    }
    const float u = cx + focal * q.x() / w, vv = cy - focal * q.y() / w;
    out->vertex_image.col(v) << u, vv;
    if (!(std::abs(u) < kGuardBandPx && std::abs(vv) < kGuardBandPx)) {
      s[0] = nan;
      continue;
    }
    // Sample grid: sample X of pixel x sits at x + (X - n x - (n-1)/2) / n.
    s[0] = ns * u + 0.5f * (ns - 1);
    s[1] = ns * vv + 0.5f * (ns - 1);
    s[2] = 1.0f / w;
    // Fixed point once per vertex, so that triangles sharing a vertex see exactly the same position.
    fixed_[2 * static_cast<std::size_t>(v)] = RoundToInt(s[0] * kSubpixelScale);
    fixed_[2 * static_cast<std::size_t>(v) + 1] = RoundToInt(s[1] * kSubpixelScale);
  }
}

// ---- raster stage: nearest 1/w and triangle id per sample ----
void Renderer::RasterizeVisibility(const Eigen::Matrix3Xi& triangles, const RenderOptions& options) {
  const int sample_width = options.width * options.antialias, sample_height = options.height * options.antialias;
  const std::size_t num_samples = static_cast<std::size_t>(sample_width) * sample_height;
  sample_inv_w_.assign(num_samples, 0.0f);
  sample_triangle_.assign(num_samples, -1);
  const int num_triangles = static_cast<int>(triangles.cols());
  for (int t = 0; t < num_triangles; ++t) {
    const std::size_t i0 = static_cast<std::size_t>(triangles(0, t)), i1 = static_cast<std::size_t>(triangles(1, t)),
                      i2 = static_cast<std::size_t>(triangles(2, t));
    const float* s0 = &screen_[3 * i0];
    const float* s1 = &screen_[3 * i1];
    const float* s2 = &screen_[3 * i2];
    if (std::isnan(s0[0]) || std::isnan(s1[0]) || std::isnan(s2[0])) continue;
    std::int64_t x0 = fixed_[2 * i0], y0 = fixed_[2 * i0 + 1];
    std::int64_t x1 = fixed_[2 * i1], y1 = fixed_[2 * i1 + 1];
    std::int64_t x2 = fixed_[2 * i2], y2 = fixed_[2 * i2 + 1];
    float iw0 = s0[2], iw1 = s1[2], iw2 = s2[2];
    const std::int64_t area2 = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0);
    if (area2 == 0) continue;
    // Counter-clockwise in the model (front side towards the camera) is clockwise in y-down pixels.
    const bool front = area2 < 0;
    if (!front) {
      if (options.cull_backfaces) continue;
      std::swap(x1, x2);
      std::swap(y1, y2);
      std::swap(iw1, iw2);
    }
    std::int64_t xmin = CeilDiv(std::min({x0, x1, x2}), 1 << kSubpixelBits);
    std::int64_t xmax = FloorDiv(std::max({x0, x1, x2}), 1 << kSubpixelBits);
    std::int64_t ymin = CeilDiv(std::min({y0, y1, y2}), 1 << kSubpixelBits);
    std::int64_t ymax = FloorDiv(std::max({y0, y1, y2}), 1 << kSubpixelBits);
    xmin = std::max<std::int64_t>(xmin, 0);
    ymin = std::max<std::int64_t>(ymin, 0);
    xmax = std::min<std::int64_t>(xmax, sample_width - 1);
    ymax = std::min<std::int64_t>(ymax, sample_height - 1);
    if (xmin > xmax || ymin > ymax) continue;

    // Edge opposite vertex i gives barycentric i.
    const Edge e0(x1, y1, x2, y2), e1(x2, y2, x0, y0), e2(x0, y0, x1, y1);
    const std::int64_t px = xmin << kSubpixelBits, py = ymin << kSubpixelBits;
    const std::int64_t f0 = (px - x1) * e0.dy - (py - y1) * e0.dx;
    const std::int64_t f1 = (px - x2) * e1.dy - (py - y2) * e1.dx;
    const std::int64_t f2 = (px - x0) * e2.dy - (py - y0) * e2.dx;
    // 1/w is affine in the image: its plane from the edge functions (their sum is twice the area,
    // |area2|, for either original orientation).
    const double inv_sum = 1.0 / static_cast<double>(front ? -area2 : area2);
    const double step = static_cast<double>(1 << kSubpixelBits);
    const float dz_dx = static_cast<float>(step * (iw0 * e0.dy + iw1 * e1.dy + iw2 * e2.dy) * inv_sum);
    const float dz_dy = static_cast<float>(-step * (iw0 * e0.dx + iw1 * e1.dx + iw2 * e2.dx) * inv_sum);
    float z_row = static_cast<float>(
        (iw0 * static_cast<double>(f0) + iw1 * static_cast<double>(f1) + iw2 * static_cast<double>(f2)) * inv_sum);
    constexpr std::int64_t kOne = 1 << kSubpixelBits;  // one sample step in fixed point
    const std::int64_t sx0 = e0.dy * kOne, sx1 = e1.dy * kOne, sx2 = e2.dy * kOne;
    const std::int64_t sy0 = -e0.dx * kOne, sy1 = -e1.dx * kOne, sy2 = -e2.dx * kOne;
    std::int64_t r0 = f0 + e0.bias, r1 = f1 + e1.bias, r2 = f2 + e2.bias;
    for (std::int64_t y = ymin; y <= ymax; ++y) {
      std::int64_t a0 = r0, a1 = r1, a2 = r2;
      float z = z_row;
      float* zbuf = &sample_inv_w_[static_cast<std::size_t>(y) * sample_width];
      std::int32_t* tbuf = &sample_triangle_[static_cast<std::size_t>(y) * sample_width];
      for (std::int64_t x = xmin; x <= xmax; ++x) {
        if ((a0 | a1 | a2) >= 0 && z > zbuf[x]) {
          zbuf[x] = z;
          tbuf[x] = t;
        }
        a0 += sx0;
        a1 += sx1;
        a2 += sx2;
        z += dz_dx;
      }
      r0 += sy0;
      r1 += sy1;
      r2 += sy2;
      z_row += dz_dy;
    }
  }
}

// ---- resolve stage, one sample per pixel: barycentrics, colour, depth, segment, mask ----
void Renderer::ResolveSingleSample(const SampleResolver& resolver_in, const RenderOptions& options,
                                   RenderedImage* out) {
  // A local copy: the byte stores below (segment, mask) may alias anything reached through a reference,
  // which would make the compiler reload the resolver's pointers at every pixel.
  const SampleResolver resolver = resolver_in;
  const int width = options.width, height = options.height;
  ResizePixelOutputs(width, height, out);
  const float inf = std::numeric_limits<float>::infinity();
  const float bg0 = options.background_rgb[0], bg1 = options.background_rgb[1], bg2 = options.background_rgb[2];
  // The visibility buffer is the output: take its triangle ids, and turn its 1/w into depth in place
  // (the swapped-out vectors are next frame's scratch). One sequential pass writes every output.
  out->triangle.swap(sample_triangle_);
  out->depth.swap(sample_inv_w_);
  std::int32_t* tri_out = out->triangle.data();
  float* depth_out = out->depth.data();
  float* color_out = out->color.data();
  float* bary_out = out->barycentric.data();
  std::uint8_t* seg_out = out->segment.data();
  std::uint8_t* mask_out = out->mask.data();
  float* coverage_out = out->coverage.data();
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const std::size_t pixel = static_cast<std::size_t>(y) * width + x;
      const std::int32_t t = tri_out[pixel];
      float* c = color_out + 3 * pixel;
      float* b = bary_out + 3 * pixel;
      if (t < 0) {
        depth_out[pixel] = inf;
        c[0] = bg0;
        c[1] = bg1;
        c[2] = bg2;
        b[0] = b[1] = b[2] = 0.0f;
        seg_out[pixel] = kNoSegment;
        mask_out[pixel] = 0;
        coverage_out[pixel] = 0.0f;
        continue;
      }
      depth_out[pixel] = resolver.Resolve(x, y, t, b, c);
      seg_out[pixel] = resolver.SegmentOf(t, b);
      mask_out[pixel] = 1;
      coverage_out[pixel] = 1.0f;
    }
  }
}

// ---- resolve stage, n x n samples per pixel: the colour is their mean, the rest from the centre sample ----
void Renderer::ResolveAntialiased(const SampleResolver& resolver_in, const RenderOptions& options, RenderedImage* out) {
  // Local copies of the resolver and of every buffer pointer: the byte stores below (segment, mask) may
  // alias anything reached through a pointer, which would make the compiler reload them at every sample.
  const SampleResolver resolver = resolver_in;
  const int width = options.width, height = options.height, ns = options.antialias;
  const int sample_width = width * ns;
  ResizePixelOutputs(width, height, out);
  const float inf = std::numeric_limits<float>::infinity();
  const float bg0 = options.background_rgb[0], bg1 = options.background_rgb[1], bg2 = options.background_rgb[2];
  std::fill(out->depth.begin(), out->depth.end(), inf);
  std::fill(out->triangle.begin(), out->triangle.end(), -1);
  std::fill(out->barycentric.begin(), out->barycentric.end(), 0.0f);
  std::fill(out->segment.begin(), out->segment.end(), kNoSegment);
  std::fill(out->mask.begin(), out->mask.end(), std::uint8_t{0});
  const float inv_samples = 1.0f / static_cast<float>(ns * ns);
  const int centre = ns / 2;
  const std::int32_t* const sample_triangle = sample_triangle_.data();
  float* const depth_out = out->depth.data();
  std::int32_t* const tri_out = out->triangle.data();
  std::uint8_t* const mask_out = out->mask.data();
  float* const bary_out = out->barycentric.data();
  std::uint8_t* const seg_out = out->segment.data();
  float* const color_out = out->color.data();
  float* const coverage_out = out->coverage.data();
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const std::size_t pixel = static_cast<std::size_t>(y) * width + x;
      float sum[3] = {0.0f, 0.0f, 0.0f};
      int covered = 0;
      for (int j = 0; j < ns; ++j) {
        const int sy = y * ns + j;
        for (int i = 0; i < ns; ++i) {
          const int sx = x * ns + i;
          const std::int32_t t = sample_triangle[static_cast<std::size_t>(sy) * sample_width + sx];
          if (t < 0) {
            sum[0] += bg0;
            sum[1] += bg1;
            sum[2] += bg2;
            continue;
          }
          ++covered;
          float b[3], c[3];
          const float depth = resolver.Resolve(sx, sy, t, b, c);
          sum[0] += c[0];
          sum[1] += c[1];
          sum[2] += c[2];
          if (i == centre && j == centre) {
            depth_out[pixel] = depth;
            tri_out[pixel] = t;
            mask_out[pixel] = 1;
            std::copy(b, b + 3, bary_out + 3 * pixel);
            seg_out[pixel] = resolver.SegmentOf(t, b);
          }
        }
      }
      for (int k = 0; k < 3; ++k) color_out[3 * pixel + k] = sum[k] * inv_samples;
      coverage_out[pixel] = static_cast<float>(covered) * inv_samples;
    }
  }
}

// ---- per-vertex visibility ----
void Renderer::ComputeVertexVisibility(const Eigen::Matrix3Xi& triangles, const RenderOptions& options,
                                       RenderedImage* out) {
  if (!options.compute_visibility) {
    out->vertex_visible.clear();
    return;
  }
  const int num_vertices = static_cast<int>(out->vertex_image.cols());
  const int width = options.width, height = options.height;
  out->vertex_visible.assign(num_vertices, 0);
  const float tolerance = static_cast<float>(options.visibility_tolerance_mm);
  for (int v = 0; v < num_vertices; ++v) {
    const float u = out->vertex_image(0, v), vv = out->vertex_image(1, v);
    if (std::isnan(u)) continue;
    const long px = static_cast<long>(std::floor(u + 0.5f)), py = static_cast<long>(std::floor(vv + 0.5f));
    if (px < 0 || py < 0 || px >= width || py >= height) continue;
    const std::size_t pixel = static_cast<std::size_t>(py) * width + px;
    const std::int32_t t = out->triangle[pixel];
    // Visible unless a surface nearer than the vertex (by more than the tolerance) covers its pixel;
    // an uncovered pixel (a silhouette vertex whose pixel centre the fill rule gave to no triangle) does
    // not occlude.
    const bool own = t >= 0 && (triangles(0, t) == v || triangles(1, t) == v || triangles(2, t) == v);
    if (t < 0 || own || out->vertex_depth[v] <= out->depth[pixel] + tolerance) out->vertex_visible[v] = 1;
  }
}

void Renderer::Render(const MorphableModel& model, const Instance& instance, const RenderParameters& params,
                      const RenderOptions& options, RenderedImage* out) {
  Render(instance.vertices, instance.albedo, model.triangles(), model.vertex_segments(), params, options, out);
}

void Renderer::Render(const Eigen::Matrix3Xf& vertices, const Eigen::Matrix3Xf& albedo,
                      const Eigen::Matrix3Xi& triangles, const std::vector<std::uint8_t>& vertex_segments,
                      const RenderParameters& params, const RenderOptions& options, RenderedImage* out) {
  CheckRenderInputs(vertices, albedo, triangles, vertex_segments, params, options);
  TransformAndShadeVertices(vertices, albedo, triangles, params, options, out);
  RasterizeVisibility(triangles, options);
  const SampleResolver resolver{triangles.data(), out->vertex_color.data(), screen_.data(),
                                vertex_segments.empty() ? nullptr : vertex_segments.data()};
  if (options.antialias == 1) {
    ResolveSingleSample(resolver, options, out);
  } else {
    ResolveAntialiased(resolver, options, out);
  }
  ComputeVertexVisibility(triangles, options, out);
}

#undef MM_RESOLVE_INLINE

RenderParameters FrameVertices(const Eigen::Matrix3Xf& vertices, const RenderParameters& base, int width, int height,
                               double fill) {
  RenderParameters p = base;
  if (vertices.cols() == 0) return p;
  const Eigen::Vector3d lo = vertices.rowwise().minCoeff().cast<double>();
  const Eigen::Vector3d hi = vertices.rowwise().maxCoeff().cast<double>();
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const double radius = std::max(1e-6, 0.5 * (hi - lo).norm());
  const double half_side = 0.5 * std::min(width, height) * std::max(1e-3, std::min(1.0, fill));
  const double distance = std::max(2.0 * radius, base.focal_length_px * radius / half_side);
  const Eigen::Matrix3d rotation = RotationFromAngles<double>(base.rotation_rad);
  p.translation_mm = Eigen::Vector3d(0, 0, -distance) - rotation * centre;
  return p;
}

}  // namespace mm
