// The glTF 2.0 export (runtime/model/gltf_export.h) read back by a reader of its own here: the container
// (header, chunk types, lengths and 4-byte alignment), every buffer view and accessor within its bounds,
// accessor min/max against the data, counts, target names, and the decoded positions and morph targets
// against the model's own instances (metres = mm / 1000). Then the Khronos validator (npm gltf-validator,
// tools/clients/) on the same file when node and the package are installed (tools/install-deps.sh --clients).
#include "runtime/model/gltf_export.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "formats/error.h"
#include "tests/runtime/test_models.h"

namespace mm {
namespace {

const std::string kModel = std::string(MM_SOURCE_ROOT) + "/data-samples/models/tiny-reanimate-1.0.h5";

std::string Bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::uint32_t U32(const std::string& b, std::size_t at) {
  std::uint32_t v = 0;
  std::memcpy(&v, b.data() + at, 4);
  return v;
}

// A GLB split into its JSON and BIN chunks, with the container's rules checked on the way.
struct Glb {
  nlohmann::json json;
  std::string bin;
};

Glb ParseContainer(const std::string& b) {
  Glb g;
  EXPECT_GE(b.size(), 20u);
  if (b.size() < 20) return g;
  EXPECT_EQ(U32(b, 0), 0x46546C67u);  // "glTF"
  EXPECT_EQ(U32(b, 4), 2u);
  EXPECT_EQ(U32(b, 8), b.size());
  const std::uint32_t json_length = U32(b, 12);
  EXPECT_EQ(U32(b, 16), 0x4E4F534Au);  // "JSON"
  EXPECT_EQ(json_length % 4, 0u);
  EXPECT_LE(20 + std::size_t{json_length}, b.size());
  g.json = nlohmann::json::parse(b.substr(20, json_length));
  const std::size_t bin_at = 20 + std::size_t{json_length};
  EXPECT_EQ(bin_at % 4, 0u);
  EXPECT_LE(bin_at + 8, b.size());
  if (bin_at + 8 > b.size()) return g;
  const std::uint32_t bin_length = U32(b, bin_at);
  EXPECT_EQ(U32(b, bin_at + 4), 0x004E4942u);  // "BIN\0"
  EXPECT_EQ(bin_length % 4, 0u);
  EXPECT_EQ(bin_at + 8 + bin_length, b.size());  // no chunk after BIN
  g.bin = b.substr(bin_at + 8, bin_length);
  return g;
}

int ComponentSize(int type) { return type == 5126 || type == 5125 ? 4 : type == 5123 ? 2 : 0; }
int ComponentsOf(const std::string& type) { return type == "VEC3" ? 3 : type == "SCALAR" ? 1 : 0; }

// Accessor `index` decoded as doubles (count by components), after checking that it lies within its view
// and the view within the buffer.
Eigen::MatrixXd Decode(const Glb& g, int index) {
  const nlohmann::json& a = g.json["accessors"][index];
  const nlohmann::json& view = g.json["bufferViews"][a["bufferView"].get<int>()];
  const int type = a["componentType"].get<int>();
  const int components = ComponentsOf(a["type"].get<std::string>());
  const std::size_t count = a["count"].get<std::size_t>(), size = ComponentSize(type);
  const std::size_t view_offset = view.value("byteOffset", 0), view_length = view["byteLength"].get<std::size_t>();
  const std::size_t offset = a.value("byteOffset", 0);
  EXPECT_GT(size * components, 0u) << a.dump();
  EXPECT_EQ(view_offset % 4, 0u);
  EXPECT_LE(view_offset + view_length, g.json["buffers"][0]["byteLength"].get<std::size_t>());
  EXPECT_LE(offset + count * components * size, view_length) << a.dump();
  Eigen::MatrixXd out(components, static_cast<Eigen::Index>(count));
  if (size * components == 0 || view_offset + view_length > g.bin.size()) return Eigen::MatrixXd();
  const char* p = g.bin.data() + view_offset + offset;
  for (std::size_t i = 0; i < count * components; ++i) {
    double v = 0;
    if (type == 5126) {
      float f;
      std::memcpy(&f, p + 4 * i, 4);
      v = f;
    } else if (type == 5125) {
      std::uint32_t u;
      std::memcpy(&u, p + 4 * i, 4);
      v = u;
    } else {
      std::uint16_t u;
      std::memcpy(&u, p + 2 * i, 2);
      v = u;
    }
    out(static_cast<Eigen::Index>(i % components), static_cast<Eigen::Index>(i / components)) = v;
  }
  return out;
}

// min and max, where given, equal the data's (the validator's ACCESSOR_MIN_MISMATCH / MAX_MISMATCH).
void ExpectBounds(const Glb& g, int index, bool required) {
  const nlohmann::json& a = g.json["accessors"][index];
  EXPECT_EQ(a.contains("min") && a.contains("max"), required || a.contains("min")) << a.dump();
  if (!a.contains("min")) return;
  const Eigen::MatrixXd d = Decode(g, index);
  for (Eigen::Index c = 0; c < d.rows(); ++c) {
    EXPECT_EQ(a["min"][c].get<double>(), d.row(c).minCoeff()) << "accessor " << index;
    EXPECT_EQ(a["max"][c].get<double>(), d.row(c).maxCoeff()) << "accessor " << index;
  }
}

Eigen::Matrix3Xf ToMetres(const Eigen::Matrix3Xf& mm) { return mm * 0.001f; }

class GltfExportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    model_ = std::make_unique<MorphableModel>(MorphableModel::Load(kModel));
    dir_ = testing::TempDir("gltf-export");
    path_ = dir_ + "/face.glb";
    options_.identity_components = 2;
    instance_ = model_->ComputeInstance(model_->RandomCoefficients(7, 1.0f));
    WriteGlb(*model_, instance_, options_, path_);
    bytes_ = Bytes(path_);
    glb_ = ParseContainer(bytes_);
  }
  const nlohmann::json& Primitive() const { return glb_.json["meshes"][0]["primitives"][0]; }

  std::unique_ptr<MorphableModel> model_;
  std::string dir_, path_, bytes_;
  GltfExportOptions options_;
  Instance instance_;
  Glb glb_;
};

TEST_F(GltfExportTest, ContainerViewsAccessorsAndCounts) {
  const nlohmann::json& j = glb_.json;
  EXPECT_EQ(j["asset"]["version"], "2.0");
  const std::size_t buffer_length = j["buffers"][0]["byteLength"].get<std::size_t>();
  EXPECT_LE(buffer_length, glb_.bin.size());
  EXPECT_GT(buffer_length + 4, glb_.bin.size());  // at most 3 bytes of padding
  const nlohmann::json& p = Primitive();
  const int n = model_->num_vertices();
  for (const char* attribute : {"POSITION", "NORMAL", "COLOR_0"}) {
    const int a = p["attributes"][attribute].get<int>();
    EXPECT_EQ(j["accessors"][a]["count"].get<int>(), n) << attribute;
    ExpectBounds(glb_, a, std::string(attribute) == "POSITION");
  }
  const int indices = p["indices"].get<int>();
  EXPECT_EQ(j["accessors"][indices]["count"].get<int>(), 3 * model_->num_triangles());
  ExpectBounds(glb_, indices, false);
  const Eigen::MatrixXd idx = Decode(glb_, indices);
  ASSERT_EQ(idx.size(), model_->triangles().size());
  for (Eigen::Index i = 0; i < idx.size(); ++i) EXPECT_EQ(idx(i), model_->triangles()(i)) << i;

  const int expected_targets = 3 + model_->num_expression() + 2;  // 3 labelled examples in the sample model
  ASSERT_EQ(p["targets"].size(), static_cast<std::size_t>(expected_targets));
  for (const nlohmann::json& t : p["targets"]) {
    ExpectBounds(glb_, t["POSITION"].get<int>(), true);
    ExpectBounds(glb_, t["NORMAL"].get<int>(), false);
    EXPECT_EQ(j["accessors"][t["POSITION"].get<int>()]["count"].get<int>(), n);
  }
  EXPECT_EQ(j["meshes"][0]["weights"].size(), p["targets"].size());
  std::vector<std::string> names = j["meshes"][0]["extras"]["targetNames"];
  std::vector<std::string> expected = model_->ExpressionLabels();
  ASSERT_EQ(expected.size(), 3u);
  for (int k = 0; k < model_->num_expression(); ++k) expected.push_back("expression_" + std::to_string(k));
  expected.insert(expected.end(), {"identity_0", "identity_1"});
  EXPECT_EQ(names, expected);
}

TEST_F(GltfExportTest, DecodedDataIsTheModelsInMetres) {
  const nlohmann::json& p = Primitive();
  const Eigen::MatrixXd positions = Decode(glb_, p["attributes"]["POSITION"].get<int>());
  const Eigen::Matrix3Xf base = ToMetres(instance_.vertices);
  ASSERT_EQ(positions.cols(), base.cols());
  EXPECT_LT((positions - base.cast<double>()).cwiseAbs().maxCoeff(), 1e-9);
  const Eigen::MatrixXd normals = Decode(glb_, p["attributes"]["NORMAL"].get<int>());
  for (Eigen::Index v = 0; v < normals.cols(); ++v) EXPECT_NEAR(normals.col(v).norm(), 1.0, 1e-5) << v;
  const Eigen::MatrixXd colors = Decode(glb_, p["attributes"]["COLOR_0"].get<int>());
  EXPECT_GE(colors.minCoeff(), 0.0);
  EXPECT_LE(colors.maxCoeff(), 1.0);

  // base + weight 1 of each target = the model's instance with that expression or +1 sigma of the component.
  const Coefficients c0 = model_->RandomCoefficients(7, 1.0f);
  auto expect_target = [&](int target, const Coefficients& c) {
    const Eigen::MatrixXd delta = Decode(glb_, p["targets"][target]["POSITION"].get<int>());
    const Eigen::Matrix3Xf want = ToMetres(model_->ComputeInstance(c).vertices);
    EXPECT_LT((positions + delta - want.cast<double>()).cwiseAbs().maxCoeff(), 1e-6) << "target " << target;
  };
  const std::vector<std::string> labels = model_->ExpressionLabels();
  for (std::size_t i = 0; i < labels.size(); ++i) {
    Coefficients c = c0;
    c.expression += model_->ExpressionCoefficients(labels[i]);
    expect_target(static_cast<int>(i), c);
  }
  const int first_component = static_cast<int>(labels.size());
  for (int k = 0; k < model_->num_expression(); ++k) {
    Coefficients c = c0;
    c.expression[k] += model_->expression_stddev()[k];
    expect_target(first_component + k, c);
  }
  for (int k = 0; k < 2; ++k) {
    Coefficients c = c0;
    c.shape[k] += model_->shape_stddev()[k];
    expect_target(first_component + model_->num_expression() + k, c);
  }
}

TEST_F(GltfExportTest, BadOptionsAndPathsAreOneLineErrors) {
  GltfExportOptions o;
  o.expression_components = model_->num_expression() + 1;
  EXPECT_THROW(ModelMorphTargets(*model_, o), OptionsError);
  o.expression_components = -2;
  EXPECT_THROW(o.Check(), OptionsError);
  o = GltfExportOptions();
  o.identity_components = model_->num_shape() + 1;
  EXPECT_THROW(ModelMorphTargets(*model_, o), OptionsError);
  EXPECT_THROW(WriteGlb(*model_, instance_, GltfExportOptions(), dir_), FormatError);  // a directory
  Instance nan = instance_;
  nan.vertices(1, 3) = std::nanf("");
  EXPECT_THROW(EncodeGlb(nan, model_->triangles(), {}, GltfExportOptions()), OptionsError);
  // Without targets: no targets, weights or extras, still a valid container.
  o = GltfExportOptions();
  o.expression_examples = false;
  o.expression_components = 0;
  const Glb g = ParseContainer(EncodeGlb(instance_, model_->triangles(), ModelMorphTargets(*model_, o), o));
  EXPECT_FALSE(g.json["meshes"][0]["primitives"][0].contains("targets"));
}

// The Khronos glTF validator on the file: zero errors (warnings and infos are printed, not failed).
TEST_F(GltfExportTest, KhronosValidatorFindsNoError) {
  const std::string clients = std::string(MM_SOURCE_ROOT) + "/tools/clients";
  if (std::system("node --version > /dev/null 2>&1") != 0 ||
      !std::filesystem::exists(clients + "/node_modules/gltf-validator")) {
    GTEST_SKIP() << "node or gltf-validator not installed (tools/install-deps.sh --clients)";
  }
  const std::string report = dir_ + "/report.json";
  const std::string command = "node '" + clients + "/validate.mjs' '" + path_ + "' --json '" + report + "'";
  EXPECT_EQ(std::system(command.c_str()), 0) << command;
  const nlohmann::json r = nlohmann::json::parse(Bytes(report));
  EXPECT_EQ(r["issues"]["numErrors"].get<int>(), 0) << r["issues"].dump(1);
  EXPECT_EQ(r["info"]["totalVertexCount"].get<int>(), model_->num_vertices());
  EXPECT_EQ(r["info"]["totalTriangleCount"].get<int>(), model_->num_triangles());
}

}  // namespace
}  // namespace mm
