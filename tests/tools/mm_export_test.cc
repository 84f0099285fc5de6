// mm-export (and mm-render --mesh FILE.glb) as a user runs them: the glTF file's targets, the two tools
// writing the same mesh for the same instance, and bad inputs as one line with nothing written. The file's
// structure is checked in tests/runtime/model/gltf_export_test.cc.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "formats/fit_file.h"
#include "formats/sha256.h"
#include "runtime/model/instance_io.h"
#include "runtime/model/morphable_model.h"
#include "tests/runtime/test_models.h"
#include "tests/tools/tool_run.h"

namespace mm {
namespace {

using testing::RunTool;
using testing::ToolRun;

const std::string kModel = std::string(MM_SOURCE_ROOT) + "/data-samples/models/tiny-reanimate-1.0.h5";

// The JSON chunk and the BIN chunk of a GLB (empty when the header is not a GLB's).
std::pair<nlohmann::json, std::string> Chunks(const std::string& b) {
  std::uint32_t magic = 0, json_length = 0;
  if (b.size() < 20) return {};
  std::memcpy(&magic, b.data(), 4);
  std::memcpy(&json_length, b.data() + 12, 4);
  if (magic != 0x46546C67u || 28 + std::size_t{json_length} > b.size()) return {};
  return {nlohmann::json::parse(b.substr(20, json_length)), b.substr(28 + json_length)};
}

// A float VEC3 vertex attribute of the first primitive, 3 by count.
Eigen::Matrix3Xf Attribute(const nlohmann::json& j, const std::string& bin, const std::string& name) {
  const nlohmann::json& a = j["accessors"][j["meshes"][0]["primitives"][0]["attributes"][name].get<int>()];
  const nlohmann::json& view = j["bufferViews"][a["bufferView"].get<int>()];
  const int count = a["count"].get<int>();
  const std::size_t offset = view.value("byteOffset", std::size_t{0});
  if (a["componentType"] != 5126 || a["type"] != "VEC3" || offset + 12 * std::size_t(count) > bin.size()) return {};
  Eigen::Matrix3Xf m(3, count);
  std::memcpy(m.data(), bin.data() + offset, 12 * std::size_t(count));
  return m;
}

std::vector<std::string> TargetNames(const nlohmann::json& j) {
  return j["meshes"][0]["extras"]["targetNames"].get<std::vector<std::string>>();
}

TEST(MmExport, ModelWithIdentityComponentsAndTheSameMeshAsMmRender) {
  const std::string dir = testing::TempDir("mm-export");
  const MorphableModel model = MorphableModel::Load(kModel);
  ToolRun r = RunTool("mm-export '" + kModel + "' -o " + dir + "/model.glb --identity-components 2", dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("25 vertices, 32 triangles, 15 morph targets; wrote " + dir + "/model.glb"), std::string::npos)
      << r.out;
  auto [json, bin] = Chunks(testing::Slurp(dir + "/model.glb"));
  ASSERT_TRUE(json.is_object());
  std::vector<std::string> names = TargetNames(json);
  ASSERT_EQ(names.size(), 15u);
  EXPECT_EQ(std::vector<std::string>(names.begin(), names.begin() + 3), model.ExpressionLabels());
  EXPECT_EQ(names[3], "expression_0");
  EXPECT_EQ(names.back(), "identity_1");
  EXPECT_EQ(json["asset"]["generator"].get<std::string>().rfind("mm-export ", 0), 0u);

  // Fewer components, no examples: only those targets.
  r = RunTool("mm-export '" + kModel + "' -o " + dir + "/few.glb --no-examples --expression-components 2", dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(TargetNames(Chunks(testing::Slurp(dir + "/few.glb")).first),
            (std::vector<std::string>{"expression_0", "expression_1"}));

  // One instance through both tools: the same accessors and the same bytes (only the generator differs).
  WriteCoefficientsJson(model.RandomCoefficients(3, 1.0f), dir + "/c.json");
  r = RunTool("mm-export '" + kModel + "' --coefficients " + dir + "/c.json -o " + dir + "/e.glb", dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = RunTool("mm-render '" + kModel + "' --coefficients " + dir + "/c.json --width 64 --height 48 -o " + dir +
                  "/r.png --mesh " + dir + "/r.glb",
              dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto [e_json, e_bin] = Chunks(testing::Slurp(dir + "/e.glb"));
  auto [r_json, r_bin] = Chunks(testing::Slurp(dir + "/r.glb"));
  ASSERT_TRUE(r_json.is_object());
  EXPECT_EQ(r_json["asset"]["generator"].get<std::string>().rfind("mm-render ", 0), 0u);
  e_json["asset"].erase("generator");
  r_json["asset"].erase("generator");
  EXPECT_EQ(e_json, r_json);
  EXPECT_EQ(e_bin, r_bin);
  // ... and another instance changes them (the comparison can fail).
  EXPECT_NE(Chunks(testing::Slurp(dir + "/model.glb")).second.substr(0, 300), e_bin.substr(0, 300));
}

// With a fit, mm-render's mesh is coloured with the fit's extracted texture (linear RGB in COLOR_0).
TEST(MmExport, MmRenderWithAFitExportsTheExtractedTexture) {
  const std::string dir = testing::TempDir("mm-export-fit");
  const MorphableModel model = MorphableModel::Load(kModel);
  FitFile fit;
  fit.model_path = kModel;
  fit.model_sha256 = Sha256FileHex(kModel);
  fit.shape_coefficients = Eigen::VectorXd::Zero(model.num_shape());
  fit.color_coefficients = Eigen::VectorXd::Zero(model.num_color());
  fit.render.translation_mm = Eigen::Vector3d(0, 0, -60);
  fit.image_width = 64;
  fit.image_height = 48;
  fit.extracted_texture.resize(3 * model.num_vertices());
  for (int i = 0; i < fit.extracted_texture.size(); ++i) fit.extracted_texture[i] = float(i % 7) / 6.0f;
  fit.texture_valid.assign(static_cast<std::size_t>(model.num_vertices()), 1);
  WriteFitFile(fit, dir + "/fit.h5");
  const ToolRun r =
      RunTool("mm-render '" + kModel + "' --fit " + dir + "/fit.h5 -o " + dir + "/f.png --mesh " + dir + "/f.glb", dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto [json, bin] = Chunks(testing::Slurp(dir + "/f.glb"));
  ASSERT_TRUE(json.is_object());
  const Eigen::Matrix3Xf colors = Attribute(json, bin, "COLOR_0");
  ASSERT_EQ(colors.cols(), model.num_vertices());
  for (int v = 0; v < model.num_vertices(); ++v) {
    for (int c = 0; c < 3; ++c) {
      const float srgb = fit.extracted_texture[3 * v + c];
      const float linear = srgb <= 0.04045f ? srgb / 12.92f : std::pow((srgb + 0.055f) / 1.055f, 2.4f);
      EXPECT_NEAR(colors(c, v), linear, 1e-6f) << v << " " << c;
    }
  }
}

TEST(MmExport, BadInputsAreOneLineAndWriteNothing) {
  const std::string dir = testing::TempDir("mm-export-bad");
  const std::string out = dir + "/x.glb";
  struct Case {
    std::string args, message;
    int status;
  };
  const Case cases[] = {
      {"'" + kModel + "'", "no output given", 2},
      {"'" + kModel + "' -o " + dir + "/x.gltf", "must end in .glb", 2},
      {"-o " + out, "no MODEL.h5 given", 2},
      {"'" + kModel + "' -o " + out + " --expression-components 11", "11 asked for, the model has 10", 2},
      {"'" + kModel + "' -o " + out + " --identity-components -1", "expected an integer >= 0", 2},
      {dir + "/missing.h5 -o " + out, "missing.h5", 1},
      {"'" + kModel + "' -o " + dir + "/no/such/dir/x.glb", "no/such/dir", 1},
      {"'" + kModel + "' -o " + out + " --coefficients " + dir + "/none.json", "none.json", 1},
  };
  for (const Case& c : cases) {
    const ToolRun r = RunTool("mm-export " + c.args, dir);
    EXPECT_EQ(r.exit_code, c.status) << c.args << ": " << r.err;
    EXPECT_EQ(testing::Lines(r.err), 1) << c.args << ": " << r.err;
    EXPECT_EQ(r.err.rfind("mm-export: ", 0), 0u) << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << c.args << ": " << r.err;
    EXPECT_FALSE(std::filesystem::exists(out)) << c.args;
  }
}

}  // namespace
}  // namespace mm
