#include "runtime/render/rasterizer.h"

#include <gtest/gtest.h>

#include <cmath>

#include "formats/error.h"
#include "runtime/model/morphable_model.h"
#include "tests/runtime/test_models.h"

namespace mm {
namespace {

// Camera at the origin, model at 500 mm, f = 500 px: a point (x, y, 0) of the model plane lands on pixel
// (cx + x, cy - y) (1 mm = 1 px).
RenderParameters PlaneCamera() {
  RenderParameters p;
  p.translation_mm = Eigen::Vector3d(0, 0, -500);
  p.focal_length_px = 500;
  p.specular = 0;
  p.ambient_rgb.setConstant(0.2);
  p.directional_rgb.setConstant(0.8);
  p.light_direction = Eigen::Vector3d(0, 0, 1);
  return p;
}

struct Mesh {
  Eigen::Matrix3Xf vertices, albedo;
  Eigen::Matrix3Xi triangles;
  std::vector<std::uint8_t> segments;
};

// Axis-aligned quad [x0,x1] x [y0,y1] at depth z (model frame), two triangles, front side towards +z.
void AddQuad(Mesh* m, float x0, float x1, float y0, float y1, float z, const Eigen::Vector3f& albedo, Segment seg) {
  const int base = static_cast<int>(m->vertices.cols());
  m->vertices.conservativeResize(3, base + 4);
  m->albedo.conservativeResize(3, base + 4);
  m->vertices.col(base) << x0, y0, z;
  m->vertices.col(base + 1) << x1, y0, z;
  m->vertices.col(base + 2) << x1, y1, z;
  m->vertices.col(base + 3) << x0, y1, z;
  for (int i = 0; i < 4; ++i) {
    m->albedo.col(base + i) = albedo;
    m->segments.push_back(static_cast<std::uint8_t>(seg));
  }
  const int t = static_cast<int>(m->triangles.cols());
  m->triangles.conservativeResize(3, t + 2);
  m->triangles.col(t) << base, base + 1, base + 2;
  m->triangles.col(t + 1) << base, base + 2, base + 3;
}

// Signed distance-like edge test in double, independent of the renderer's fixed-point code.
double EdgeSide(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& p) {
  return ((b - a).x() * (p - a).y() - (b - a).y() * (p - a).x()) / (b - a).norm();
}

TEST(Rasterizer, KnownTrianglePixelsAndColour) {
  Mesh m;
  m.vertices.resize(3, 3);
  m.vertices << -20.3f, 31.7f, 5.2f, -15.6f, -9.1f, 27.45f, 0, 0, 0;
  m.albedo.resize(3, 3);
  m.albedo.colwise() = Eigen::Vector3f(0.5f, 0.4f, 0.3f);
  m.triangles.resize(3, 1);
  m.triangles << 0, 1, 2;
  RenderOptions opt;
  opt.width = 80;
  opt.height = 60;
  const RenderParameters p = PlaneCamera();
  Renderer renderer;
  RenderedImage img;
  renderer.Render(m.vertices, m.albedo, m.triangles, {}, p, opt, &img);
  const double cx = 39.5, cy = 29.5;
  Eigen::Vector2d q[3];
  for (int k = 0; k < 3; ++k) q[k] = Eigen::Vector2d(cx + m.vertices(0, k), cy - m.vertices(1, k));
  const double orient = EdgeSide(q[0], q[1], q[2]) > 0 ? 1 : -1;
  int inside = 0, checked = 0;
  for (int y = 0; y < opt.height; ++y) {
    for (int x = 0; x < opt.width; ++x) {
      const Eigen::Vector2d pix(x, y);
      const double d = std::min(
          {orient * EdgeSide(q[0], q[1], pix), orient * EdgeSide(q[1], q[2], pix), orient * EdgeSide(q[2], q[0], pix)});
      if (std::abs(d) < 0.01) continue;  // within the fixed-point rounding of an edge
      ++checked;
      const std::size_t i = static_cast<std::size_t>(y) * opt.width + x;
      ASSERT_EQ(img.mask[i], d > 0 ? 1 : 0) << x << "," << y;
      if (d > 0) {
        ++inside;
        EXPECT_EQ(img.triangle[i], 0);
        EXPECT_NEAR(img.depth[i], 500.0f, 1e-3f);
        // Frontal light, flat triangle: (ambient + directional) * albedo = 1.0 * albedo.
        EXPECT_TRUE(img.Color(x, y).isApprox(Eigen::Vector3f(0.5f, 0.4f, 0.3f), 1e-5f));
        EXPECT_EQ(img.segment[i], static_cast<std::uint8_t>(Segment::kSkin));
      } else {
        EXPECT_EQ(img.triangle[i], -1);
        EXPECT_TRUE(std::isinf(img.depth[i]));
        EXPECT_EQ(img.segment[i], kNoSegment);
        EXPECT_TRUE(img.Color(x, y).isZero());
      }
    }
  }
  // Area of the triangle in pixels, from the shoelace formula: the count must be close to it.
  const double area = 0.5 * std::abs((q[1] - q[0]).x() * (q[2] - q[0]).y() - (q[1] - q[0]).y() * (q[2] - q[0]).x());
  EXPECT_NEAR(inside, area, 0.1 * area);
  EXPECT_GT(checked, opt.width * opt.height - 20);
  // Vertex image positions.
  for (int k = 0; k < 3; ++k) EXPECT_LT((img.vertex_image.col(k).cast<double>() - q[k]).norm(), 1e-4);
  // A background colour fills exactly the uncovered pixels.
  opt.background_rgb = Eigen::Vector3f(0.1f, 0.2f, 0.3f);
  RenderedImage with_background;
  renderer.Render(m.vertices, m.albedo, m.triangles, {}, p, opt, &with_background);
  for (int y = 0; y < opt.height; ++y) {
    for (int x = 0; x < opt.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * opt.width + x;
      EXPECT_EQ(with_background.Color(x, y), img.mask[i] ? img.Color(x, y) : opt.background_rgb) << x << "," << y;
    }
  }
}

TEST(Rasterizer, BackFacingTrianglesAreDrawnUnlessCulled) {
  // Two overlapping triangles: the nearer one (z = 10) is seen from its back (clockwise on screen), the
  // farther (z = 0) from its front. Without culling the nearer one wins; with culling the farther one.
  Mesh m;
  m.vertices.resize(3, 6);
  m.vertices << -10, -10, 10, -10, 10, -10,  //
      -10, 10, -10, -10, -10, 10,            //
      10, 10, 10, 0, 0, 0;
  m.albedo = Eigen::Matrix3Xf::Ones(3, 6);
  m.triangles.resize(3, 2);
  m.triangles << 0, 3, 1, 4, 2, 5;
  // Triangle 0: (-10,-10), (-10,10), (10,-10): clockwise seen from +z, so its front faces away.
  const Eigen::Vector3f n0 = (m.vertices.col(1) - m.vertices.col(0)).cross(m.vertices.col(2) - m.vertices.col(0));
  ASSERT_LT(n0.z(), 0);
  const Eigen::Vector3f n1 = (m.vertices.col(4) - m.vertices.col(3)).cross(m.vertices.col(5) - m.vertices.col(3));
  ASSERT_GT(n1.z(), 0);
  RenderOptions opt;
  opt.width = 41;
  opt.height = 41;
  Renderer renderer;
  RenderedImage img;
  renderer.Render(m.vertices, m.albedo, m.triangles, {}, PlaneCamera(), opt, &img);
  // Pixel (17, 23) = model (-3, -3): inside both.
  const std::size_t i = 23 * 41 + 17;
  EXPECT_EQ(img.triangle[i], 0);
  EXPECT_NEAR(img.depth[i], 490.0f, 1e-3f);
  opt.cull_backfaces = true;
  renderer.Render(m.vertices, m.albedo, m.triangles, {}, PlaneCamera(), opt, &img);
  EXPECT_EQ(img.triangle[i], 1);
  EXPECT_NEAR(img.depth[i], 500.0f, 1e-3f);
}

TEST(Rasterizer, SharedEdgesCoverEveryPixelExactlyOnce) {
  // A fan of triangles around a centre, with vertices exactly on pixel centres (ties on every edge): the
  // top-left rule must give each pixel of the polygon to exactly one triangle, none twice.
  Mesh fan;
  const int n = 7;
  fan.vertices.resize(3, n + 1);
  fan.vertices.col(0) << 0, 0, 0;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * 3.14159265358979 * i / n;
    fan.vertices.col(i + 1) << static_cast<float>(std::round(20 * std::cos(a))),
        static_cast<float>(std::round(20 * std::sin(a))), 0;
  }
  fan.albedo = Eigen::Matrix3Xf::Ones(3, n + 1);
  RenderOptions opt;
  opt.width = 61;  // odd: centre (30, 30) is a pixel centre, so integer mm are pixel centres
  opt.height = 61;
  opt.compute_visibility = false;
  const RenderParameters p = PlaneCamera();
  std::vector<int> count(opt.width * opt.height, 0);
  Renderer renderer;
  RenderedImage img;
  for (int i = 0; i < n; ++i) {
    Eigen::Matrix3Xi tri(3, 1);
    tri << 0, i + 1, (i + 1) % n + 1;
    renderer.Render(fan.vertices, fan.albedo, tri, {}, p, opt, &img);
    for (std::size_t k = 0; k < count.size(); ++k) count[k] += img.mask[k];
  }
  Eigen::Matrix3Xi all(3, n);
  for (int i = 0; i < n; ++i) all.col(i) << 0, i + 1, (i + 1) % n + 1;
  renderer.Render(fan.vertices, fan.albedo, all, {}, p, opt, &img);
  int interior = 0;
  for (std::size_t k = 0; k < count.size(); ++k) {
    ASSERT_LE(count[k], 1) << "pixel " << k % opt.width << "," << k / opt.width << " drawn twice";
    EXPECT_EQ(count[k], img.mask[k]);
    interior += count[k];
  }
  // The centre pixel lies on all seven edges: exactly one triangle owns it.
  EXPECT_EQ(count[30 * 61 + 30], 1);
  EXPECT_GT(interior, 900);
}

TEST(Rasterizer, PerspectiveCorrectDepthAndBarycentrics) {
  // A plane tilted 50 degrees about y: depth varies across the image, so affine interpolation would be
  // wrong. Expected values from ray-plane intersection.
  Mesh m;
  AddQuad(&m, -60, 60, -40, 40, 0, Eigen::Vector3f(0.5f, 0.5f, 0.5f), Segment::kSkin);
  RenderParameters p = PlaneCamera();
  p.rotation_rad = Eigen::Vector3d(0, 50 * 3.14159265358979 / 180, 0);
  RenderOptions opt;
  opt.width = 120;
  opt.height = 90;
  Renderer renderer;
  RenderedImage img;
  renderer.Render(m.vertices, m.albedo, m.triangles, {}, p, opt, &img);
  const Eigen::Matrix3d r = Eigen::AngleAxisd(p.rotation_rad.y(), Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Vector3d normal = r * Eigen::Vector3d::UnitZ(), origin = p.translation_mm;
  int checked = 0;
  for (int y = 5; y < opt.height; y += 7) {
    for (int x = 3; x < opt.width; x += 5) {
      const std::size_t i = static_cast<std::size_t>(y) * opt.width + x;
      if (!img.mask[i]) continue;
      const Eigen::Vector3d ray((x - 59.5) / 500.0, -(y - 44.5) / 500.0, -1.0);
      const double s = normal.dot(origin) / normal.dot(ray);  // ray point s * ray on the plane
      EXPECT_NEAR(img.depth[i], s, 1e-3 * s);
      // Barycentric interpolation of the model vertices must give the hit point (in the model frame).
      const Eigen::Vector3d hit_model = r.transpose() * (s * ray - origin);
      const int t = img.triangle[i];
      Eigen::Vector3d interp = Eigen::Vector3d::Zero();
      for (int k = 0; k < 3; ++k)
        interp += img.barycentric[3 * i + k] * m.vertices.col(m.triangles(k, t)).cast<double>();
      EXPECT_LT((interp - hit_model).norm(), 2e-3 * s) << x << "," << y;
      ++checked;
    }
  }
  EXPECT_GT(checked, 50);
}

TEST(Rasterizer, LightShadingRatioAndColourTransform) {
  Mesh m;
  AddQuad(&m, -10, 10, -10, 10, 0, Eigen::Vector3f(0.5f, 0.4f, 0.3f), Segment::kSkin);
  RenderOptions opt;
  opt.width = 40;
  opt.height = 40;
  RenderParameters p = PlaneCamera();
  Renderer renderer;
  RenderedImage frontal, oblique, grey;
  renderer.Render(m.vertices, m.albedo, m.triangles, {}, p, opt, &frontal);
  p.light_direction = Eigen::Vector3d(std::sin(1.0471975512), 0, std::cos(1.0471975512)) * 3.0;  // 60 deg, unnormalised
  renderer.Render(m.vertices, m.albedo, m.triangles, {}, p, opt, &oblique);
  // (0.2 + 0.8 cos 60) / (0.2 + 0.8) = 0.6 in every channel.
  const Eigen::Vector3f a = frontal.Color(20, 20), b = oblique.Color(20, 20);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(b[c] / a[c], 0.6f, 1e-5f);
  // Light from behind the surface: ambient only.
  p.light_direction = Eigen::Vector3d(0, 0, -1);
  renderer.Render(m.vertices, m.albedo, m.triangles, {}, p, opt, &oblique);
  EXPECT_TRUE(oblique.Color(20, 20).isApprox(0.2f * Eigen::Vector3f(0.5f, 0.4f, 0.3f), 1e-5f));
  // Contrast 0: luminance y = 0.3 r + 0.59 g + 0.11 b in all channels, then gains and offsets.
  p.light_direction = Eigen::Vector3d(0, 0, 1);
  p.color_contrast = 0;
  p.gains = Eigen::Vector3d(1.0, 0.5, 2.0);
  p.offsets = Eigen::Vector3d(0.1, 0.0, -0.1);
  renderer.Render(m.vertices, m.albedo, m.triangles, {}, p, opt, &grey);
  const float y = 0.3f * 0.5f + 0.59f * 0.4f + 0.11f * 0.3f;
  EXPECT_TRUE(grey.Color(20, 20).isApprox(Eigen::Vector3f(y + 0.1f, 0.5f * y, 2 * y - 0.1f), 1e-5f));
}

TEST(Rasterizer, SpecularHighlightPerVertex) {
  Mesh m;
  AddQuad(&m, -30, 30, -30, 30, 0, Eigen::Vector3f(0.5f, 0.4f, 0.3f), Segment::kSkin);
  RenderParameters p = PlaneCamera();
  p.specular = 0.3;
  p.shininess = 8;
  RenderOptions opt;
  opt.width = 100;
  opt.height = 100;
  Renderer renderer;
  RenderedImage img;
  renderer.Render(m.vertices, m.albedo, m.triangles, {}, p, opt, &img);
  for (int v = 0; v < 4; ++v) {
    // n = l = (0,0,1): reflection r = (0,0,1); view vector v = -q / |q| with q = (x, y, -500).
    const Eigen::Vector3d q = m.vertices.col(v).cast<double>() + p.translation_mm;
    const double s = 500.0 / q.norm();
    const double spec = 0.3 * std::pow(s, 8.0);
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(img.vertex_color(c, v), m.albedo(c, v) * 1.0 + 0.8 * spec, 1e-5) << v << " " << c;
    }
  }
}

TEST(Rasterizer, TeethAndMouthInteriorBehindTheLips) {
  // Lips: a square ring with an opening (|x| < 10, |y| < 5); teeth 8 mm behind, mouth interior 20 mm
  // behind, both larger than the opening. Drawn in both orders: the z-buffer, not the order, decides.
  Mesh m;
  const Eigen::Vector3f red(0.8f, 0.2f, 0.2f), white(0.9f, 0.9f, 0.9f), dark(0.2f, 0.05f, 0.05f);
  AddQuad(&m, -30, 30, 5, 20, 0, red, Segment::kLips);
  AddQuad(&m, -30, 30, -20, -5, 0, red, Segment::kLips);
  AddQuad(&m, -30, -10, -5, 5, 0, red, Segment::kLips);
  AddQuad(&m, 10, 30, -5, 5, 0, red, Segment::kLips);
  AddQuad(&m, -20, 20, 0, 12, -8, white, Segment::kUpperTeeth);
  AddQuad(&m, -25, 25, -15, 15, -20, dark, Segment::kMouthInterior);
  RenderParameters p = PlaneCamera();
  p.light_direction = Eigen::Vector3d(0, 0, 1);
  RenderOptions opt;
  opt.width = 81;
  opt.height = 61;
  Renderer renderer;
  RenderedImage img, reversed;
  renderer.Render(m.vertices, m.albedo, m.triangles, m.segments, p, opt, &img);
  const Eigen::Matrix3Xi rev = m.triangles.rowwise().reverse();
  renderer.Render(m.vertices, m.albedo, rev, m.segments, p, opt, &reversed);
  auto expected = [&](double x, double y) -> int {
    // Independent ray casting: each layer is a set of rectangles at one depth.
    // Image point (px) -> ray; the point of the layer at model depth z is (x, y) * (500 - z) / 500.
    auto in = [](double a, double b, double lo_a, double hi_a, double lo_b, double hi_b) {
      return a > lo_a && a < hi_a && b > lo_b && b < hi_b;
    };
    const double mx = x - 40, my = 30 - y;  // mm on the lips plane
    const bool lips = in(mx, my, -30, 30, 5, 20) || in(mx, my, -30, 30, -20, -5) || in(mx, my, -30, -10, -5, 5) ||
                      in(mx, my, 10, 30, -5, 5);
    if (lips) return static_cast<int>(Segment::kLips);
    const double k8 = 508.0 / 500.0, k20 = 520.0 / 500.0;
    if (in(mx * k8, my * k8, -20, 20, 0, 12)) return static_cast<int>(Segment::kUpperTeeth);
    if (in(mx * k20, my * k20, -25, 25, -15, 15)) return static_cast<int>(Segment::kMouthInterior);
    return kNoSegment;
  };
  int counts[3] = {0, 0, 0};
  for (int y = 0; y < opt.height; ++y) {
    for (int x = 0; x < opt.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * opt.width + x;
      // Skip pixels within half a pixel of any rectangle border (edge rounding is not the point here).
      const int e = expected(x, y);
      bool border = false;
      for (double dx : {-0.5, 0.5}) {
        for (double dy : {-0.5, 0.5}) border |= expected(x + dx, y + dy) != e;
      }
      if (border) continue;
      EXPECT_EQ(img.segment[i], e) << x << "," << y;
      EXPECT_EQ(reversed.segment[i], e) << x << "," << y;
      if (e == static_cast<int>(Segment::kLips)) ++counts[0];
      if (e == static_cast<int>(Segment::kUpperTeeth)) ++counts[1];
      if (e == static_cast<int>(Segment::kMouthInterior)) ++counts[2];
    }
  }
  EXPECT_GT(counts[0], 100);
  EXPECT_GT(counts[1], 50);
  EXPECT_GT(counts[2], 10);
  // Teeth vertices behind the lips are not visible; those seen through the opening are.
  // Teeth quad corners: (-20,0), (20,0), (20,12), (-20,12) at z = -8: all project onto lips -> hidden.
  for (int v = 16; v < 20; ++v) EXPECT_EQ(img.vertex_visible[v], 0) << v;
  for (int v = 0; v < 4; ++v) EXPECT_EQ(img.vertex_visible[v], 1) << v;  // lips corners
}

TEST(Rasterizer, ProfileAtNinetyDegreesShowsNothingOfTheFarSide) {
  const testing::HeadMesh head = testing::MakeHead(40, 60);
  RenderParameters p;
  p.rotation_rad = Eigen::Vector3d(0, 3.14159265358979 / 2, 0);  // turned 90 degrees: the nose points to +x
  p.translation_mm = Eigen::Vector3d(0, 0, -600);
  p.focal_length_px = 300;
  RenderOptions opt;
  opt.width = 120;
  opt.height = 100;
  Renderer renderer;
  RenderedImage img;
  renderer.Render(head.vertices, head.albedo, head.triangles, {}, p, opt, &img);
  // Independent camera-frame vertices: Ry(90 deg) maps (x, y, z) to (z, y, -x).
  Eigen::Matrix3Xd q(3, head.vertices.cols());
  for (int v = 0; v < q.cols(); ++v) {
    const Eigen::Vector3d x = head.vertices.col(v).cast<double>();
    q.col(v) = Eigen::Vector3d(x.z(), x.y(), -x.x()) + p.translation_mm;
  }
  int covered = 0;
  for (int y = 0; y < opt.height; y += 2) {
    for (int x = 0; x < opt.width; x += 2) {
      const Eigen::Vector3d dir((x - 59.5) / 300.0, -(y - 49.5) / 300.0, -1.0);
      double margin = 0;
      const double s = testing::RayCast(q, head.triangles, dir, &margin);
      if (std::abs(margin) < 2e-3) continue;  // ray grazes an edge
      const std::size_t i = static_cast<std::size_t>(y) * opt.width + x;
      ASSERT_EQ(img.mask[i], std::isfinite(s) ? 1 : 0) << x << "," << y;
      if (!std::isfinite(s)) continue;
      ++covered;
      EXPECT_NEAR(img.depth[i], s, 1e-4 * s) << x << "," << y;  // the nearest surface, never a farther one
    }
  }
  EXPECT_GT(covered, 300);
  // The side facing away (model x > 0 goes to camera z = -x - 600, the far depth) has no visible vertex;
  // the side facing the camera (model x < 0) has.
  int far_visible = 0, near_visible = 0;
  for (int v = 0; v < head.vertices.cols(); ++v) {
    if (head.vertices(0, v) > 20) far_visible += img.vertex_visible[v];
    if (head.vertices(0, v) < -20) near_visible += img.vertex_visible[v];
  }
  // The nose (model +z) points to image +x: the rightmost covered pixel of the middle row is on the nose.
  int rightmost = -1;
  for (int x = 0; x < opt.width; ++x) {
    if (img.mask[50 * opt.width + x]) rightmost = x;
  }
  const double nose_tip_u = 59.5 + 300.0 * 115.0 / 600.0;  // (90 + 25 mm) at depth 600 mm
  EXPECT_NEAR(rightmost, nose_tip_u, 2.0);
  EXPECT_EQ(far_visible, 0);
  EXPECT_GT(near_visible, 200);
}

TEST(Rasterizer, AntiAliasingBlendsEdgesAndKeepsCentreSampleGeometry) {
  Mesh m;
  // A quad whose right edge lies at x = 10.0 mm = pixel column (cx + 10) boundary +- 0.5.
  AddQuad(&m, -20.25f, 10.0f, -15, 15, 0, Eigen::Vector3f(1, 1, 1), Segment::kSkin);
  RenderParameters p = PlaneCamera();
  p.ambient_rgb.setConstant(1);
  p.directional_rgb.setZero();
  RenderOptions opt;
  opt.width = 60;
  opt.height = 40;
  Renderer renderer;
  RenderedImage plain, aa;
  renderer.Render(m.vertices, m.albedo, m.triangles, {}, p, opt, &plain);
  opt.antialias = 5;
  renderer.Render(m.vertices, m.albedo, m.triangles, {}, p, opt, &aa);
  EXPECT_EQ(plain.triangle, aa.triangle);
  EXPECT_EQ(plain.mask, aa.mask);
  EXPECT_EQ(plain.segment, aa.segment);
  // cx = 29.5: left edge at u = 9.25 cuts pixel 9 (covering 8.5..9.5) at 0.25 from its right side...
  // pixel 9 covers [8.5, 9.5]; the quad starts at 9.25 -> covered fraction 0.25 (5x5 samples at
  // 8.6, 8.8, 9.0, 9.2, 9.4: one column of five, 0.2). Right edge u = 39.5: pixel 39 half covered
  // (samples 38.6 .. 39.4 all inside: 1.0), pixel 40 none.
  const int row = 20;
  EXPECT_NEAR(aa.coverage[row * 60 + 9], 0.2f, 1e-6f);
  EXPECT_NEAR(aa.Color(9, row)[0], 0.2f, 1e-5f);
  EXPECT_NEAR(aa.coverage[row * 60 + 20], 1.0f, 1e-6f);
  EXPECT_NEAR(aa.Color(20, row)[0], 1.0f, 1e-5f);
  EXPECT_EQ(plain.mask[row * 60 + 9], 0);
  EXPECT_NEAR(plain.coverage[row * 60 + 9], 0.0f, 1e-6f);
}

TEST(Rasterizer, OptionsAreChecked) {
  RenderOptions opt;
  opt.antialias = 4;
  try {
    opt.Check();
    FAIL();
  } catch (const OptionsError& e) {
    EXPECT_NE(std::string(e.what()).find("RenderOptions.antialias: is 4"), std::string::npos) << e.what();
  }
  opt.antialias = 1;
  opt.width = 0;
  EXPECT_NE(opt.Validate().find("RenderOptions.width: is 0"), std::string::npos);
  opt.width = 10;
  opt.near_mm = -1;
  EXPECT_NE(opt.Validate().find("near_mm"), std::string::npos);
  RenderParameters p;
  EXPECT_EQ(ValidateRenderParameters(p), "");
  p.light_direction.setZero();
  EXPECT_NE(ValidateRenderParameters(p).find("RenderParameters.light_direction"), std::string::npos);
  p = RenderParameters();
  p.translation_mm.x() = std::nan("");
  EXPECT_NE(ValidateRenderParameters(p).find("RenderParameters.translation_mm: is not finite"), std::string::npos);
  p = RenderParameters();
  p.focal_length_px = 0;
  EXPECT_NE(ValidateRenderParameters(p).find("focal_length_px: is 0"), std::string::npos);
  Renderer renderer;
  RenderedImage img;
  EXPECT_THROW(renderer.Render(Eigen::Matrix3Xf::Zero(3, 3), Eigen::Matrix3Xf::Zero(3, 3), Eigen::Matrix3Xi::Zero(3, 1),
                               {}, p, RenderOptions(), &img),
               OptionsError);
}

TEST(Rasterizer, RepeatedRenderingIsIdentical) {
  const testing::HeadMesh head = testing::MakeHead(30, 40);
  RenderParameters p = FrameVertices(head.vertices, RenderParameters(), 64, 48);
  RenderOptions opt;
  opt.width = 64;
  opt.height = 48;
  Renderer r1, r2;
  RenderedImage a, b;
  r1.Render(head.vertices, head.albedo, head.triangles, {}, p, opt, &a);
  r1.Render(head.vertices, head.albedo, head.triangles, {}, p, opt, &b);
  EXPECT_EQ(a.color, b.color);
  r2.Render(head.vertices, head.albedo, head.triangles, {}, p, opt, &b);
  EXPECT_EQ(a.color, b.color);
  EXPECT_EQ(a.depth, b.depth);
}

}  // namespace
}  // namespace mm
