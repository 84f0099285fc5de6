// Analytic derivatives against central finite differences, for every coefficient and every rendering
// parameter (Ceres GradientChecker style), and the double-precision evaluation against the float renderer.
#include "runtime/render/render_derivatives.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "formats/error.h"
#include "runtime/render/rasterizer.h"
#include "tests/runtime/test_models.h"

namespace mm {
namespace {

constexpr int kWidth = 160, kHeight = 120;

struct Scene {
  MorphableModel model;
  Coefficients coefficients;
  RenderParameters params;
  RenderedImage image;
  std::vector<std::pair<int, int>> pixels;  // well inside their triangles
};

Scene MakeScene() {
  const testing::HeadMesh head = testing::MakeHead(14, 18);
  Scene s{MorphableModel(testing::MakeModel(head.vertices, head.albedo, head.triangles, 4, 3, 3)), {}, {}, {}, {}};
  s.coefficients = s.model.RandomCoefficients(5, 0.7f);
  RenderParameters p;
  p.rotation_rad = Eigen::Vector3d(0.15, 0.35, -0.08);
  p.focal_length_px = 500;
  p.principal_point_px = Eigen::Vector2d(3.0, -2.0);
  p.ambient_rgb = Eigen::Vector3d(0.3, 0.25, 0.2);
  p.directional_rgb = Eigen::Vector3d(0.7, 0.6, 0.5);
  p.light_direction = Eigen::Vector3d(0.4, 0.5, 0.8) * 1.3;
  p.specular = 0.25;
  p.shininess = 6;
  p.color_contrast = 0.8;
  p.gains = Eigen::Vector3d(1.1, 0.9, 1.0);
  p.offsets = Eigen::Vector3d(0.02, -0.01, 0.03);
  const Instance inst = s.model.ComputeInstance(s.coefficients);
  s.params = FrameVertices(inst.vertices, p, kWidth, kHeight, 0.8);
  RenderOptions opt;
  opt.width = kWidth;
  opt.height = kHeight;
  Renderer renderer;
  renderer.Render(inst.vertices, inst.albedo, s.model.triangles(), s.model.vertex_segments(), s.params, opt, &s.image);
  for (int y = 4; y < kHeight; y += 4) {
    for (int x = 5; x < kWidth; x += 5) {
      const std::size_t i = static_cast<std::size_t>(y) * kWidth + x;
      if (!s.image.mask[i]) continue;
      const float* b = &s.image.barycentric[3 * i];
      if (std::min({b[0], b[1], b[2]}) > 0.1f) s.pixels.emplace_back(x, y);
    }
  }
  return s;
}

// Compares analytic columns with central differences of `eval` (parameter j perturbed by +-h_j).
// Tolerance: 1e-4 relative to the larger of the entry and 1e-3 of the column's largest entry (entries a
// thousand times smaller than the parameter's typical effect are compared against that scale).
void CheckColumns(const std::string& what, const Eigen::MatrixXd& analytic,
                  const std::function<Eigen::VectorXd(int, double)>& eval, const std::function<double(int)>& step,
                  int num_params, bool require_nonzero = true) {
  Eigen::MatrixXd numeric(analytic.rows(), num_params);
  for (int j = 0; j < num_params; ++j) {
    const double h = step(j);
    numeric.col(j) = (eval(j, h) - eval(j, -h)) / (2 * h);
  }
  for (int j = 0; j < num_params; ++j) {
    const double scale = numeric.col(j).cwiseAbs().maxCoeff();
    if (require_nonzero) {
      EXPECT_GT(scale, 1e-7) << what << " parameter " << j << " has no effect: the check is empty";
    }
    for (int r = 0; r < analytic.rows(); ++r) {
      const double a = analytic(r, j), n = numeric(r, j);
      const double tol = 1e-4 * std::max({std::abs(a), std::abs(n), 1e-3 * scale});
      EXPECT_NEAR(a, n, tol) << what << " parameter " << j << " row " << r;
    }
  }
}

// Coefficient vectors are float: perturb in float and divide by the step actually taken.
Coefficients Perturbed(const Coefficients& c, int block, int j, double h, double* taken) {
  Coefficients out = c;
  Eigen::VectorXf& v = block == 0 ? out.shape : block == 1 ? out.color : out.expression;
  const float before = v[j];
  v[j] = static_cast<float>(before + h);
  *taken = static_cast<double>(v[j]) - static_cast<double>(before);
  return out;
}

TEST(RenderDerivatives, PixelColourMatchesTheFloatRenderer) {
  const Scene s = MakeScene();
  ASSERT_GT(s.pixels.size(), 30u);
  for (const auto& [x, y] : s.pixels) {
    const int t = s.image.triangle[static_cast<std::size_t>(y) * kWidth + x];
    const PixelColorJacobian j =
        PixelColorDerivatives(s.model, s.coefficients, s.params, kWidth, kHeight, x, y, t, false);
    EXPECT_LT((j.color - s.image.Color(x, y).cast<double>()).cwiseAbs().maxCoeff(), 5e-5) << x << "," << y;
  }
}

TEST(RenderDerivatives, PixelColourAgainstFiniteDifferencesForEveryParameter) {
  const Scene s = MakeScene();
  const int np = static_cast<int>(s.pixels.size());
  ASSERT_GT(np, 30);
  const MorphableModel& m = s.model;
  // Stack all sampled pixels: rows 3 p + c.
  auto stack = [&](const Coefficients& c, const RenderParameters& p, bool derivs, Eigen::MatrixXd* d_shape,
                   Eigen::MatrixXd* d_color, Eigen::MatrixXd* d_expr, Eigen::MatrixXd* d_render) {
    Eigen::VectorXd colors(3 * np);
    if (derivs) {
      d_shape->resize(3 * np, m.num_shape());
      d_color->resize(3 * np, m.num_color());
      d_expr->resize(3 * np, m.num_expression());
      d_render->resize(3 * np, kNumRenderParameters);
    }
    for (int i = 0; i < np; ++i) {
      const auto [x, y] = s.pixels[i];
      const int t = s.image.triangle[static_cast<std::size_t>(y) * kWidth + x];
      const PixelColorJacobian j = PixelColorDerivatives(m, c, p, kWidth, kHeight, x, y, t, derivs);
      colors.segment<3>(3 * i) = j.color;
      if (derivs) {
        d_shape->middleRows<3>(3 * i) = j.d_shape;
        d_color->middleRows<3>(3 * i) = j.d_color;
        d_expr->middleRows<3>(3 * i) = j.d_expression;
        d_render->middleRows<3>(3 * i) = j.d_render;
      }
    }
    return colors;
  };
  Eigen::MatrixXd d_shape, d_color, d_expr, d_render;
  stack(s.coefficients, s.params, true, &d_shape, &d_color, &d_expr, &d_render);

  for (int block = 0; block < 3; ++block) {
    const Eigen::MatrixXd& analytic = block == 0 ? d_shape : block == 1 ? d_color : d_expr;
    // Central difference with the float steps actually taken (+h and -h may differ slightly).
    Eigen::MatrixXd numeric(analytic.rows(), analytic.cols());
    for (int j = 0; j < analytic.cols(); ++j) {
      double up = 0, down = 0;
      const Coefficients cu = Perturbed(s.coefficients, block, j, 1.0 / 1024, &up);
      const Coefficients cd = Perturbed(s.coefficients, block, j, -1.0 / 1024, &down);
      numeric.col(j) = (stack(cu, s.params, false, nullptr, nullptr, nullptr, nullptr) -
                        stack(cd, s.params, false, nullptr, nullptr, nullptr, nullptr)) /
                       (up - down);
    }
    CheckColumns(
        "coefficient block " + std::to_string(block), analytic,
        [&](int j, double h) -> Eigen::VectorXd { return h > 0 ? numeric.col(j) : Eigen::VectorXd(-numeric.col(j)); },
        [](int) { return 1.0; }, static_cast<int>(analytic.cols()));
  }

  const Eigen::VectorXd rho = PackRenderParameters(s.params);
  CheckColumns(
      "render", d_render,
      [&](int j, double h) {
        Eigen::VectorXd r = rho;
        r[j] += h;
        return stack(s.coefficients, UnpackRenderParameters(r), false, nullptr, nullptr, nullptr, nullptr);
      },
      [&](int j) { return 1e-6 * std::max(1.0, std::abs(rho[j])); }, kNumRenderParameters);
}

// The analytic derivatives describe the float renderer's image too: central differences of rendered
// images (pixels that stay on their triangle in both renders), for the pose, camera and light parameters.
// Float rendering limits the agreement: colour rounding (~1e-7) over the step 2h, plus 1% relative.
TEST(RenderDerivatives, AgreeWithDifferencesOfRenderedImages) {
  const Scene s = MakeScene();
  const Instance inst = s.model.ComputeInstance(s.coefficients);
  RenderOptions opt;
  opt.width = kWidth;
  opt.height = kHeight;
  Renderer renderer;
  const Eigen::VectorXd rho = PackRenderParameters(s.params);
  const std::vector<std::pair<int, double>> params = {{kYaw, 1e-3},    {kTranslationX, 0.05}, {kFocalLength, 0.5},
                                                      {kLightX, 1e-3}, {kGainG, 1e-3},        {kAmbientR, 1e-3}};
  for (const auto& [j, h] : params) {
    RenderedImage up, down;
    Eigen::VectorXd r = rho;
    r[j] += h;
    renderer.Render(inst.vertices, inst.albedo, s.model.triangles(), {}, UnpackRenderParameters(r), opt, &up);
    r[j] -= 2 * h;
    renderer.Render(inst.vertices, inst.albedo, s.model.triangles(), {}, UnpackRenderParameters(r), opt, &down);
    int compared = 0;
    double max_abs = 0;
    for (const auto& [x, y] : s.pixels) {
      const std::size_t i = static_cast<std::size_t>(y) * kWidth + x;
      if (up.triangle[i] != s.image.triangle[i] || down.triangle[i] != s.image.triangle[i]) continue;
      const PixelColorJacobian jac =
          PixelColorDerivatives(s.model, s.coefficients, s.params, kWidth, kHeight, x, y, s.image.triangle[i]);
      const Eigen::Vector3d numeric = (up.Color(x, y) - down.Color(x, y)).cast<double>() / (2 * h);
      for (int c = 0; c < 3; ++c) {
        max_abs = std::max(max_abs, std::abs(jac.d_render(c, j)));
        EXPECT_NEAR(jac.d_render(c, j), numeric[c], 1e-2 * std::abs(jac.d_render(c, j)) + 1e-6 / h)
            << RenderParameterName(j) << " pixel " << x << "," << y << " channel " << c;
      }
      ++compared;
    }
    EXPECT_GT(compared, 20) << RenderParameterName(j);
    EXPECT_GT(max_abs, 1e-3) << RenderParameterName(j);
  }
}

TEST(RenderDerivatives, VertexImagePositionAgainstFiniteDifferences) {
  const Scene s = MakeScene();
  const MorphableModel& m = s.model;
  std::vector<int> vertices;
  for (int v = 0; v < m.num_vertices(); v += 13) {
    if (s.image.vertex_visible[v]) vertices.push_back(v);
  }
  ASSERT_GT(vertices.size(), 5u);
  const int nv = static_cast<int>(vertices.size());
  auto stack = [&](const Coefficients& c, const RenderParameters& p, Eigen::MatrixXd* ds, Eigen::MatrixXd* de,
                   Eigen::MatrixXd* dr) {
    Eigen::VectorXd out(2 * nv);
    if (ds) {
      ds->resize(2 * nv, m.num_shape());
      de->resize(2 * nv, m.num_expression());
      dr->resize(2 * nv, kNumRenderParameters);
    }
    for (int i = 0; i < nv; ++i) {
      const VertexImageJacobian j = VertexImageDerivatives(m, c, p, kWidth, kHeight, vertices[i], ds != nullptr);
      out.segment<2>(2 * i) = j.image_px;
      if (ds) {
        ds->middleRows<2>(2 * i) = j.d_shape;
        de->middleRows<2>(2 * i) = j.d_expression;
        dr->middleRows<2>(2 * i) = j.d_render;
      }
    }
    return out;
  };
  Eigen::MatrixXd ds, de, dr;
  const Eigen::VectorXd positions = stack(s.coefficients, s.params, &ds, &de, &dr);
  // Same positions as the renderer's.
  for (int i = 0; i < nv; ++i) {
    EXPECT_LT((positions.segment<2>(2 * i) - s.image.vertex_image.col(vertices[i]).cast<double>()).norm(), 1e-3);
  }
  for (int block : {0, 2}) {
    const Eigen::MatrixXd& analytic = block == 0 ? ds : de;
    Eigen::MatrixXd numeric(analytic.rows(), analytic.cols());
    for (int j = 0; j < analytic.cols(); ++j) {
      double up = 0, down = 0;
      const Coefficients cu = Perturbed(s.coefficients, block, j, 1.0 / 1024, &up);
      const Coefficients cd = Perturbed(s.coefficients, block, j, -1.0 / 1024, &down);
      numeric.col(j) =
          (stack(cu, s.params, nullptr, nullptr, nullptr) - stack(cd, s.params, nullptr, nullptr, nullptr)) /
          (up - down);
    }
    CheckColumns(
        "vertex block " + std::to_string(block), analytic,
        [&](int j, double h) -> Eigen::VectorXd { return h > 0 ? numeric.col(j) : Eigen::VectorXd(-numeric.col(j)); },
        [](int) { return 1.0; }, static_cast<int>(analytic.cols()));
  }
  const Eigen::VectorXd rho = PackRenderParameters(s.params);
  // Only pose and camera move vertices; the light and colour columns must be exactly zero.
  CheckColumns(
      "vertex render", dr.leftCols(kAmbientR),
      [&](int j, double h) {
        Eigen::VectorXd r = rho;
        r[j] += h;
        return stack(s.coefficients, UnpackRenderParameters(r), nullptr, nullptr, nullptr);
      },
      [&](int j) { return 1e-6 * std::max(1.0, std::abs(rho[j])); }, kAmbientR);
  EXPECT_TRUE(dr.rightCols(kNumRenderParameters - kAmbientR).isZero());
}

TEST(RenderDerivatives, ParameterVectorRoundTripsAndNamesColumns) {
  RenderParameters p;
  p.rotation_rad = Eigen::Vector3d(0.1, 0.2, 0.3);
  p.offsets = Eigen::Vector3d(1, 2, 3);
  p.shininess = 7;
  const Eigen::VectorXd rho = PackRenderParameters(p);
  EXPECT_EQ(rho[kYaw], 0.2);
  EXPECT_EQ(rho[kShininess], 7);
  EXPECT_EQ(rho[kOffsetB], 3);
  EXPECT_EQ(PackRenderParameters(UnpackRenderParameters(rho)), rho);
  EXPECT_STREQ(RenderParameterName(kFocalLength), "focal_length_px");
  EXPECT_STREQ(RenderParameterName(kLightZ), "light_direction[2]");
  EXPECT_THROW(UnpackRenderParameters(Eigen::VectorXd(3)), OptionsError);
}

}  // namespace
}  // namespace mm
