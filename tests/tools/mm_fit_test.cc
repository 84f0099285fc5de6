// mm-fit as a user runs it: a rendered face with its 68 points as a .pts file, fitted, the fit file and
// pictures written, mm-render showing the fit; bad inputs each one line and a non-zero exit.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "formats/fit_file.h"
#include "formats/landmarks.h"
#include "formats/model_file.h"
#include "formats/units.h"
#include "tests/runtime/fit/fit_scene.h"
#include "tests/runtime/ict_facekit.h"
#include "tests/runtime/test_models.h"
#include "tests/tools/tool_run.h"

namespace mm {
namespace {

using testing::Lines;
using testing::Slurp;
using testing::ToolRun;

ToolRun RunTool(const std::string& dir, const std::string& command_line) { return testing::RunTool(command_line, dir); }

class MmFitTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!ict::Available()) return;
    dir_ = testing::TempDir("mm-fit");
    ModelFile f = ict::MakeModel(10, {"jawOpen", "mouthSmile_L", "mouthSmile_R", "mouthFunnel"});
    ict::CompleteExtension(&f);
    WriteModelFile(f, dir_ + "/model.h5");
    const MorphableModel model(f, "ict");
    const Instance truth = model.ComputeInstance(model.RandomCoefficients(5, 0.8f, true));
    truth_.rotation_rad = Eigen::Vector3d(DegreesToRadians(5), DegreesToRadians(-20), 0);
    truth_.translation_mm = Eigen::Vector3d(-10, 20, -700);
    truth_.focal_length_px = 1000;
    const testing::FitScene scene = testing::RenderScene(model, truth.vertices, truth.albedo, truth_,
                                                         testing::TexturedBackground(640, 480, 8), 0.01, 2);
    cv::imwrite(dir_ + "/face.png", scene.image);
    Landmarks2D l;
    for (const FitFeaturePoint& p : scene.points) l.points.push_back(p.image_px), l.ids.push_back(p.ibug_id);
    WritePts(l, dir_ + "/face.pts");
  }
  void SetUp() override {
    if (!ict::Available()) GTEST_SKIP() << "ICT-FaceKit subset not found at " << ict::Directory();
  }
  static std::string dir_;
  static RenderParameters truth_;
};
std::string MmFitTest::dir_;
RenderParameters MmFitTest::truth_;

TEST_F(MmFitTest, FitsAnImageAndWritesTheFitAndItsPictures) {
  const ToolRun r =
      RunTool(dir_, "mm-fit " + dir_ + "/face.png --model " + dir_ + "/model.h5 --landmarks " + dir_ + "/face.pts -o " +
                        dir_ + "/fit.h5 --mesh " + dir_ + "/fit.ply --report " + dir_ + "/report.json -q");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const FitFile fit = ReadFitFile(dir_ + "/fit.h5");
  EXPECT_EQ(fit.image_width, 640);
  EXPECT_EQ(fit.texture_valid.size(), fit.extracted_texture.size() / 3);
  const Eigen::AngleAxisd d(RotationFromAngles<double>(fit.render.rotation_rad).transpose() *
                            RotationFromAngles<double>(truth_.rotation_rad));
  EXPECT_LE(d.angle() * 180 / kPi, 2.0);
  for (const char* picture : {"overlay", "texture", "points", "residual", "stages", "summary"}) {
    EXPECT_FALSE(cv::imread(dir_ + "/fit-" + picture + ".png").empty()) << picture;
  }
  EXPECT_TRUE(std::filesystem::exists(dir_ + "/fit.ply"));
  EXPECT_NE(Slurp(dir_ + "/report.json").find("\"stages\""), std::string::npos);
  const ToolRun render =
      RunTool(dir_, "mm-render " + dir_ + "/model.h5 --fit " + dir_ + "/fit.h5 --neutral -o " + dir_ + "/neutral.png");
  EXPECT_EQ(render.exit_code, 0) << render.err;
}

TEST_F(MmFitTest, BadInputsGiveOneLineAndNonZeroExit) {
  const std::string model = " --model " + dir_ + "/model.h5 -o " + dir_ + "/bad.h5 -q";
  std::ofstream(dir_ + "/empty.png").close();
  std::ofstream(dir_ + "/short.pts") << "version: 1\nn_points: 68\n{\n1 1\n}\n";
  const std::pair<std::string, int> cases[] = {
      {"mm-fit " + dir_ + "/missing.png" + model, 1},
      {"mm-fit " + dir_ + "/empty.png" + model, 1},
      {"mm-fit " + dir_ + "/face.png" + model + " --landmarks " + dir_ + "/short.pts", 1},
      {"mm-fit " + dir_ + "/face.png" + model + " --landmarks a.pts,b.pts", 2},
      {"mm-fit " + dir_ + "/face.png --model " + testing::BaselFixturePath() + " -o " + dir_ + "/bad.h5 --landmarks " +
           dir_ + "/face.pts -q",
       2},  // a landmark map is needed for this model: bad usage
      {"mm-fit " + dir_ + "/face.png" + model + " --method newton", 2},
      {"mm-fit " + dir_ + "/face.png --model " + dir_ + "/model.h5 -o " + dir_ + "/bad.png", 2},
  };
  for (const auto& [command, code] : cases) {
    const ToolRun r = RunTool(dir_, command);
    EXPECT_EQ(r.exit_code, code) << command << ": " << r.err;
    EXPECT_EQ(Lines(r.err), 1) << command << ": " << r.err;
    EXPECT_EQ(r.err.rfind("mm-fit: ", 0), 0u) << r.err;
  }
  EXPECT_FALSE(std::filesystem::exists(dir_ + "/bad.h5"));
}

// A Basel Face Model file knows none of the 68 points: a landmark map names its own landmarks.
TEST_F(MmFitTest, ALandmarkMapLetsABaselFileFit) {
  std::ofstream(dir_ + "/map.json") << R"({"36": "69hsGX0vL4", "45": "zUAfXHdZyU", "30": "xSW8ywne0O",
      "48": "69hsGX0vL4", "54": "zUAfXHdZyU"})";
  const ToolRun r =
      RunTool(dir_, "mm-fit " + dir_ + "/face.png --model " + testing::BaselFixturePath() + " --landmarks " + dir_ +
                        "/face.pts --landmark-map " + dir_ + "/map.json -o " + dir_ + "/basel.h5 -q");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NO_THROW(ReadFitFile(dir_ + "/basel.h5"));
}

}  // namespace
}  // namespace mm
