// The mm-render executable: help, one-line errors with exit codes, reproducible images, mesh export,
// fit files.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "formats/fit_file.h"
#include "formats/sha256.h"
#include "runtime/model/instance_io.h"
#include "runtime/model/morphable_model.h"
#include "tests/runtime/test_models.h"

namespace mm {
namespace {

const std::string kTool = std::string(MM_BINARY_DIR) + "/bin/mm-render";
std::string Fixture() { return testing::BaselFixturePath(); }

struct ToolRun {
  int status = -1;
  std::string out, err;
};

ToolRun Execute(const std::string& args, const std::string& dir) {
  const std::string out = dir + "/stdout.txt", err = dir + "/stderr.txt";
  const int raw = std::system((kTool + " " + args + " > '" + out + "' 2> '" + err + "'").c_str());
  ToolRun r;
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  auto slurp = [](const std::string& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  };
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

std::string Bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int CountLinesStartingWith(const std::string& text, const std::string& prefix) {
  std::istringstream in(text);
  std::string line;
  int n = 0;
  while (std::getline(in, line)) n += line.rfind(prefix, 0) == 0;
  return n;
}

TEST(MmRender, HelpAndOneLineErrors) {
  const std::string dir = testing::TempDir("cli");
  ToolRun r = Execute("--help", dir);
  EXPECT_EQ(r.status, 0);
  EXPECT_NE(r.out.find("Usage: mm-render MODEL.h5"), std::string::npos);
  r = Execute("", dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(r.err.rfind("mm-render: ", 0), 0u) << r.err;
  r = Execute("'" + Fixture() + "' --yaw nine", dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--yaw: expected a finite number, found \"nine\""), std::string::npos) << r.err;
  r = Execute(dir + "/missing.h5", dir);
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("missing.h5"), std::string::npos);
  r = Execute("'" + Fixture() + "' --antialias 2 -o " + dir + "/a.png", dir);
  EXPECT_EQ(r.status, 2);  // an option out of its range is bad usage, as in every tool
  EXPECT_NE(r.err.find("RenderOptions.antialias: is 2"), std::string::npos) << r.err;
  r = Execute("'" + Fixture() + "' --expression smile -o " + dir + "/a.png", dir);
  EXPECT_EQ(r.status, 2);  // a label the model lacks: bad usage
  EXPECT_NE(r.err.find("\"smile\" is not in the model"), std::string::npos) << r.err;
  r = Execute("'" + Fixture() + "' -o " + dir + "/a.jpg", dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("must end in .png"), std::string::npos) << r.err;
  r = Execute("'" + Fixture() + "' -o " + dir + "/a.png --mesh " + dir + "/a.stl", dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("must end in .ply, .obj or .glb"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/a.png"));  // checked before anything is written
}

// Values that describe no camera, a blank result and a misspelt key were silent successes (exit 0, a blank
// image or the mean face); each is now one line and a non-zero exit, with nothing written.
TEST(MmRender, OutOfRangeCameraBlankImageAndUnknownKeysAreErrors) {
  const std::string dir = testing::TempDir("hostile");
  const std::string png = dir + "/a.png";
  struct Case {
    std::string args, message;
    int status;
  };
  const Case cases[] = {
      {"--focal 1e-30", "focal_length_px: is 1e-30", 2},
      {"--focal 1e9", "focal_length_px: is 1e+09", 2},
      {"--pitch 1e308", "rotation_rad", 2},
      {"--translation 1e12,0,-700", "translation_mm", 2},
      {"--width 0", "RenderOptions.width: is 0", 2},
      {"--translation 0,0,0", "the face covers none of the 640 x 480 pixels", 1},
      {"--translation 0,0,700", "the face covers none", 1},  // behind the camera
  };
  for (const Case& c : cases) {
    const ToolRun r = Execute("'" + Fixture() + "' " + c.args + " -o " + png, dir);
    EXPECT_EQ(r.status, c.status) << c.args << ": " << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << c.args << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(std::filesystem::exists(png)) << c.args;
  }
  const std::pair<std::string, std::string> files[] = {
      {R"({"shap": [1]})", "key \"shap\""},
      {R"({"shape": [1e300]})", "shape[0]"},
      {R"({"shape": [1, "x"]})", "shape[1]"},
  };
  for (const auto& [json, message] : files) {
    std::ofstream(dir + "/c.json") << json;
    const ToolRun r = Execute("'" + Fixture() + "' --coefficients " + dir + "/c.json -o " + png, dir);
    EXPECT_EQ(r.status, 1) << json << ": " << r.err;
    EXPECT_NE(r.err.find(message), std::string::npos) << json << ": " << r.err;
    EXPECT_FALSE(std::filesystem::exists(png)) << json;
  }
  // In range, the same options render a face.
  const ToolRun ok = Execute("'" + Fixture() + "' --focal 1000 --pitch 10 -o " + png, dir);
  EXPECT_EQ(ok.status, 0) << ok.err;
  EXPECT_TRUE(std::filesystem::exists(png));
}

TEST(MmRender, FixedCoefficientFileGivesIdenticalImagesAndMeshes) {
  const std::string dir = testing::TempDir("repro");
  const MorphableModel model = MorphableModel::Load(Fixture());
  WriteCoefficientsJson(model.RandomCoefficients(11, 0.5f), dir + "/c.json");
  const std::string common = "'" + Fixture() + "' --coefficients " + dir + "/c.json --yaw 20 --width 120 --height 90";
  ToolRun r = Execute(common + " -o " + dir + "/a.png --mesh " + dir + "/a.ply", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  r = Execute(common + " -o " + dir + "/b.png --mesh " + dir + "/b.obj", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string a = Bytes(dir + "/a.png"), b = Bytes(dir + "/b.png");
  ASSERT_GT(a.size(), 100u);
  EXPECT_EQ(a, b);
  // A different pose gives a different image (the comparison above can fail).
  r = Execute(common + " --roll 10 -o " + dir + "/c.png", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(Bytes(dir + "/c.png"), a);
  // Random coefficients: the same seed twice gives the same image.
  Execute("'" + Fixture() + "' --random-seed 4 --width 64 --height 48 -o " + dir + "/r1.png", dir);
  Execute("'" + Fixture() + "' --random-seed 4 --width 64 --height 48 -o " + dir + "/r2.png", dir);
  EXPECT_EQ(Bytes(dir + "/r1.png"), Bytes(dir + "/r2.png"));
  // Meshes: 25 vertices and 32 triangles of the fixture.
  const std::string ply = Bytes(dir + "/a.ply"), obj = Bytes(dir + "/b.obj");
  EXPECT_NE(ply.find("element vertex 25\n"), std::string::npos);
  EXPECT_NE(ply.find("element face 32\n"), std::string::npos);
  EXPECT_EQ(CountLinesStartingWith(ply, "3 "), 32);
  EXPECT_EQ(CountLinesStartingWith(obj, "v "), 25);
  EXPECT_EQ(CountLinesStartingWith(obj, "f "), 32);
  // No temporary files left behind.
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    EXPECT_EQ(entry.path().filename().string().find(".tmp"), std::string::npos) << entry.path();
  }
}

TEST(MmRender, FitFileGivesCoefficientsPoseAndImageSize) {
  const std::string dir = testing::TempDir("fit");
  const MorphableModel model = MorphableModel::Load(Fixture());
  FitFile fit;
  fit.model_path = Fixture();
  fit.model_sha256 = Sha256FileHex(Fixture());
  const Coefficients c = model.RandomCoefficients(2, 0.5f);
  fit.shape_coefficients = c.shape.cast<double>();
  fit.color_coefficients = c.color.cast<double>();
  fit.expression_coefficients = c.expression.cast<double>();
  fit.render.translation_mm = Eigen::Vector3d(0, 0, -40);
  fit.render.focal_length_px = 300;
  fit.image_width = 72;
  fit.image_height = 40;
  WriteFitFile(fit, dir + "/fit.h5");
  WriteCoefficientsJson(c, dir + "/c.json");
  ToolRun r = Execute("'" + Fixture() + "' --fit " + dir + "/fit.h5 --antialias 1 -o " + dir + "/fit.png", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("(72 x 40"), std::string::npos) << r.out;
  // The same from options: identical image.
  r = Execute("'" + Fixture() + "' --coefficients " + dir +
                  "/c.json --translation 0,0,-40 --focal 300 --width 72 "
                  "--height 40 --antialias 1 -o " +
                  dir + "/opt.png",
              dir);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(Bytes(dir + "/fit.png"), Bytes(dir + "/opt.png"));
  EXPECT_EQ(r.err, "");
  // A fit made for another model: rendered, with a warning naming both hashes.
  fit.model_sha256 = std::string(64, 'a');
  WriteFitFile(fit, dir + "/other.h5");
  r = Execute("'" + Fixture() + "' --fit " + dir + "/other.h5 -o " + dir + "/other.png", dir);
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("warning"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(std::string(64, 'a')), std::string::npos) << r.err;
}

}  // namespace
}  // namespace mm
