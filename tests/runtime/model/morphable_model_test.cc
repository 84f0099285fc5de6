#include "runtime/model/morphable_model.h"

#include <gtest/gtest.h>

#include "formats/error.h"
#include "tests/runtime/test_models.h"

namespace mm {
namespace {

// A dynamic vector from a list (fixed-size temporaries trip a GCC 12 -Warray-bounds false positive).
Eigen::VectorXf Vec(std::initializer_list<float> values) {
  Eigen::VectorXf v(static_cast<int>(values.size()));
  int i = 0;
  for (float x : values) v[i++] = x;
  return v;
}

ModelFile HeadModelFile(int ks = 4, int kc = 3, int ke = 3) {
  const testing::HeadMesh head = testing::MakeHead(12, 16);
  ModelFile f = testing::MakeModel(head.vertices, head.albedo, head.triangles, ks, kc, ke);
  f.extension.emplace();
  f.extension->expression_examples.push_back({"aa", Eigen::VectorXf::Constant(ke, 0.5f)});
  f.extension->expression_examples.push_back({"open-3", Eigen::VectorXf::LinSpaced(ke, -1.0f, 1.0f)});
  return f;
}

TEST(MorphableModel, InstanceIsEquationFive) {
  const ModelFile f = HeadModelFile();
  const MorphableModel model(f);
  Coefficients c;
  c.shape = Vec({0.5f, -1.0f, 2.0f, 0.25f});
  c.color = Vec({1.0f, 0.0f, -2.0f});
  c.expression = Vec({0.3f, 0.1f, -0.7f});
  const Instance inst = model.ComputeInstance(c);
  // Independently, vertex by vertex from the file's blocks: s_mean + u_mean + S alpha + U gamma.
  for (int v = 0; v < model.num_vertices(); v += 7) {
    for (int r = 0; r < 3; ++r) {
      float s = f.shape.mean[3 * v + r] + f.expression->mean[3 * v + r];
      float t = f.color.mean[3 * v + r];
      for (int j = 0; j < 4; ++j) s += f.shape.basis(3 * v + r, j) * c.shape[j];
      for (int j = 0; j < 3; ++j) s += f.expression->basis(3 * v + r, j) * c.expression[j];
      for (int j = 0; j < 3; ++j) t += f.color.basis(3 * v + r, j) * c.color[j];
      EXPECT_NEAR(inst.vertices(r, v), s, 1e-4f * (1 + std::abs(s)));
      EXPECT_NEAR(inst.albedo(r, v), t, 1e-5f);
    }
  }
  // Empty coefficient vectors are zeros: the mean.
  const Instance mean = model.ComputeInstance(Coefficients{});
  EXPECT_TRUE(mean.vertices.isApprox(Eigen::Map<const Eigen::Matrix3Xf>(f.shape.mean.data(), 3, model.num_vertices())));
}

TEST(MorphableModel, SubsetEqualsFullInstanceColumns) {
  const MorphableModel model(HeadModelFile());
  const Coefficients c = model.RandomCoefficients(7);
  const Instance full = model.ComputeInstance(c);
  const std::vector<int> ids = {5, 0, 100, 5, model.num_vertices() - 1};
  const InstanceSubset sub = model.ComputeInstanceSubset(c, ids);
  ASSERT_EQ(sub.vertices.cols(), 5);
  for (int j = 0; j < 5; ++j) {
    EXPECT_TRUE(sub.vertices.col(j).isApprox(full.vertices.col(ids[j]), 1e-6f)) << j;
    EXPECT_TRUE(sub.albedo.col(j).isApprox(full.albedo.col(ids[j]), 1e-6f)) << j;
  }
  EXPECT_THROW(model.ComputeInstanceSubset(c, {model.num_vertices()}), OptionsError);
}

TEST(MorphableModel, NamedEdits) {
  const MorphableModel model(HeadModelFile());
  Coefficients c = model.RandomCoefficients(3);
  ASSERT_GT(c.expression.norm(), 0);
  const Coefficients neutral = model.Neutral(c);
  EXPECT_EQ(neutral.expression, Eigen::VectorXf::Zero(3));
  EXPECT_EQ(neutral.shape, c.shape);
  EXPECT_EQ(neutral.color, c.color);
  const Coefficients aa = model.WithExpression(c, "aa");
  EXPECT_EQ(aa.expression, Eigen::VectorXf::Constant(3, 0.5f));
  EXPECT_EQ(aa.shape, c.shape);
  EXPECT_EQ(model.WithExpression(c, Vec({1, 2, 3})).expression, Vec({1, 2, 3}));
  EXPECT_EQ(model.ExpressionLabels(), (std::vector<std::string>{"aa", "open-3"}));
  try {
    model.WithExpression(c, "oo");
    FAIL() << "unknown label accepted";
  } catch (const OptionsError& e) {
    EXPECT_NE(std::string(e.what()).find("\"oo\""), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("aa, open-3"), std::string::npos) << e.what();
  }
  EXPECT_THROW(model.WithExpression(c, Vec({1, 2})), OptionsError);
}

TEST(MorphableModel, RandomCoefficientsAreReproducibleAndScaled) {
  const MorphableModel model(HeadModelFile(40, 3, 3));
  const Coefficients a = model.RandomCoefficients(42), b = model.RandomCoefficients(42),
                     d = model.RandomCoefficients(43);
  EXPECT_EQ(a.shape, b.shape);
  EXPECT_EQ(a.color, b.color);
  EXPECT_NE(a.shape, d.shape);
  // Standardised draws alpha_i / sigma_i: mean ~0, variance ~1 over 40 components (loose: 5 sigma).
  const Eigen::ArrayXf z = a.shape.array() / model.shape_stddev().array();
  EXPECT_LT(std::abs(z.mean()), 5.0f / std::sqrt(40.0f));
  const float var = (z - z.mean()).square().sum() / 39.0f;
  EXPECT_GT(var, 0.4f);
  EXPECT_LT(var, 1.8f);
  EXPECT_TRUE(model.RandomCoefficients(42, 1.0f, false).expression.isZero());
}

TEST(MorphableModel, RejectsInconsistentFilesNamingTheItem) {
  auto expect_error = [](ModelFile f, const std::string& item) {
    try {
      MorphableModel m(f, "test.h5");
      FAIL() << "accepted, expected an error about " << item;
    } catch (const FormatError& e) {
      EXPECT_EQ(e.file(), "test.h5");
      EXPECT_EQ(e.item(), item) << e.what();
    }
  };
  ModelFile f = HeadModelFile();
  {
    ModelFile g = f;
    g.color.mean.conservativeResize(g.color.mean.size() - 3);
    expect_error(g, "/color/model/mean");
  }
  {
    ModelFile g = f;
    g.shape.variance[1] = -1;
    expect_error(g, "/shape/model/pcaVariance");
  }
  {
    ModelFile g = f;
    g.shape.cells(1, 3) = 100000;
    expect_error(g, "/shape/representer/cells");
  }
  {
    ModelFile g = f;
    g.expression->basis(0, 0) = std::nanf("");
    expect_error(g, "/expression/model/pcaBasis");
  }
  {
    ModelFile g = f;
    g.extension->vertex_segments.assign(g.shape.num_vertices(), 9);
    expect_error(g, "/reanimate/vertex_segments");
  }
  {
    ModelFile g = f;
    g.extension->expression_examples.push_back({"aa", Eigen::VectorXf::Zero(3)});
    expect_error(g, "/reanimate/expression_examples");
  }
  const MorphableModel model(f);
  Coefficients c;
  c.shape = Eigen::VectorXf::Zero(5);
  EXPECT_THROW(model.ComputeInstance(c), OptionsError);
}

TEST(MorphableModel, VertexNormalsOfASpherePointOutwards) {
  const testing::HeadMesh head = testing::MakeHead(24, 32, false);
  Eigen::Matrix3Xf normals;
  ComputeVertexNormals(head.vertices, head.triangles, &normals);
  for (int v = 0; v < head.vertices.cols(); ++v) {
    // Ellipsoid normal direction: gradient of x^2/a^2 + y^2/b^2 + z^2/c^2.
    const Eigen::Vector3f p = head.vertices.col(v);
    const Eigen::Vector3f g = Eigen::Vector3f(p.x() / 6400, p.y() / 10000, p.z() / 8100).normalized();
    EXPECT_GT(normals.col(v).dot(g), 0.98f) << v;
  }
}

}  // namespace
}  // namespace mm
