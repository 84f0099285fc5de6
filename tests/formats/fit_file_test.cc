// Fit result files (HDF5): round trips of every field, the documented layout, and bad input (missing,
// mistyped or misshapen datasets, other versions, NaN/Inf, enums, truncated and foreign files).
#include "formats/fit_file.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/hdf5_io.h"
#include "formats/schema.h"
#include "tests/formats/test_util.h"

namespace mm {
namespace {

// A fit with every field away from its default and known values.
FitFile MakeFit(int num_vertices = 5) {
  FitFile fit;
  fit.model_path = "models/bfm2019-reanimate.h5";
  fit.model_sha256 = std::string(32, 'a') + "0123456789abcdef0123456789abcdef";
  fit.shape_coefficients = Eigen::VectorXd::LinSpaced(7, -1.5, 2.25);
  fit.color_coefficients = Eigen::VectorXd::LinSpaced(4, 0.1, 0.4);
  fit.expression_coefficients = Eigen::VectorXd::LinSpaced(3, -0.3, 0.3);
  RenderParameters& r = fit.render;
  r.rotation_rad = {0.05, -0.4, 0.01};
  r.translation_mm = {3, -12.5, -850};
  r.focal_length_px = 1234.5;
  r.principal_point_px = {-2.25, 4.5};
  r.ambient_rgb = {0.5, 0.55, 0.6};
  r.directional_rgb = {0.3, 0.35, 0.4};
  r.light_direction = Eigen::Vector3d(1, 2, 2) / 3.0;
  r.specular = 0.2;
  r.shininess = 15;
  r.color_contrast = 0.9;
  r.gains = {1.1, 1.0, 0.95};
  r.offsets = {0.01, -0.02, 0.03};
  fit.image_width = 500;
  fit.image_height = 756;
  fit.landmarks = {{36, 1200, {210.5, 300.25}}, {45, 4400, {290, 301}}, {-1, 77, {250, 420.75}}};
  fit.extracted_texture.resize(3 * num_vertices);
  for (int i = 0; i < 3 * num_vertices; ++i) fit.extracted_texture[i] = 0.01f * i;
  for (int i = 0; i < num_vertices; ++i) fit.texture_valid.push_back(i % 2);
  fit.status = "not_converged";
  fit.message = "stopped after 5000 iterations";
  fit.image_cost = 0.0125;
  return fit;
}

void ExpectSameFit(const FitFile& a, const FitFile& b) {
  EXPECT_EQ(a.model_path, b.model_path);
  EXPECT_EQ(a.model_sha256, b.model_sha256);
  EXPECT_EQ(a.shape_coefficients, b.shape_coefficients);
  EXPECT_EQ(a.color_coefficients, b.color_coefficients);
  EXPECT_EQ(a.expression_coefficients, b.expression_coefficients);
  EXPECT_EQ(a.render.rotation_rad, b.render.rotation_rad);
  EXPECT_EQ(a.render.translation_mm, b.render.translation_mm);
  EXPECT_EQ(a.render.focal_length_px, b.render.focal_length_px);
  EXPECT_EQ(a.render.principal_point_px, b.render.principal_point_px);
  EXPECT_EQ(a.render.ambient_rgb, b.render.ambient_rgb);
  EXPECT_EQ(a.render.directional_rgb, b.render.directional_rgb);
  EXPECT_EQ(a.render.light_direction, b.render.light_direction);
  EXPECT_EQ(a.render.specular, b.render.specular);
  EXPECT_EQ(a.render.shininess, b.render.shininess);
  EXPECT_EQ(a.render.color_contrast, b.render.color_contrast);
  EXPECT_EQ(a.render.gains, b.render.gains);
  EXPECT_EQ(a.render.offsets, b.render.offsets);
  EXPECT_EQ(a.image_width, b.image_width);
  EXPECT_EQ(a.image_height, b.image_height);
  ASSERT_EQ(a.landmarks.size(), b.landmarks.size());
  for (std::size_t i = 0; i < a.landmarks.size(); ++i) {
    EXPECT_EQ(a.landmarks[i].landmark_id, b.landmarks[i].landmark_id) << i;
    EXPECT_EQ(a.landmarks[i].vertex_id, b.landmarks[i].vertex_id) << i;
    EXPECT_EQ(a.landmarks[i].image_px, b.landmarks[i].image_px) << i;
  }
  EXPECT_EQ(a.extracted_texture, b.extracted_texture);
  EXPECT_EQ(a.texture_valid, b.texture_valid);
  EXPECT_EQ(a.status, b.status);
  EXPECT_EQ(a.message, b.message);
  EXPECT_EQ(a.image_cost, b.image_cost);
}

class FitFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::TempDir("fit");
    good_ = dir_ + "/good.h5";
    WriteFitFile(MakeFit(), good_);
  }
  // A copy of the good file with one edit applied through the HDF5 layer.
  std::string Edited(const std::string& name, const std::function<void(h5::File&)>& edit) {
    const std::string path = dir_ + "/" + name + ".h5";
    std::filesystem::copy_file(good_, path, std::filesystem::copy_options::overwrite_existing);
    h5::File f = h5::File::OpenReadWrite(path);
    edit(f);
    f.Close();
    return path;
  }
  std::string dir_, good_;
};

TEST_F(FitFileTest, RoundTripKeepsEveryField) {
  const FitFile in = MakeFit();
  ExpectSameFit(ReadFitFile(good_), in);
  ValidateFitFile(good_);
}

TEST_F(FitFileTest, RoundTripWithoutTextureLandmarksOrExpression) {
  FitFile in = MakeFit();
  in.extracted_texture.resize(0);
  in.texture_valid.clear();
  in.landmarks.clear();
  in.expression_coefficients.resize(0);
  in.status = "failed";
  in.message = "";
  in.image_cost = 0;
  const std::string path = dir_ + "/bare.h5";
  WriteFitFile(in, path);
  ExpectSameFit(ReadFitFile(path), in);
  EXPECT_FALSE(h5::File::OpenRead(path).Exists("/texture"));
}

TEST_F(FitFileTest, LayoutIsTheDocumentedOne) {
  const h5::File f = h5::File::OpenRead(good_);
  EXPECT_EQ(f.ReadString("/format"), "mm-fit");
  EXPECT_EQ(f.ReadIntScalar("/version/majorVersion"), kFitMajor);
  EXPECT_EQ(f.ReadIntScalar("/version/minorVersion"), kFitMinor);
  EXPECT_EQ(f.Info("/coefficients/shape").dtype, h5::DType::kFloat64);
  EXPECT_EQ(f.Info("/coefficients/shape").ShapeString(), "[7]");
  EXPECT_EQ(f.Info("/render/focal_length_px").ShapeString(), "scalar");
  EXPECT_EQ(f.ReadNumberScalar("/render/focal_length_px"), 1234.5);
  EXPECT_EQ(f.Info("/landmarks/image_px").ShapeString(), "[3, 2]");
  EXPECT_EQ(f.ReadFloat64("/landmarks/image_px")[1], 300.25);  // row-major: x, y per landmark
  EXPECT_EQ(f.Info("/texture/rgb").dtype, h5::DType::kFloat32);
  EXPECT_EQ(f.Info("/texture/valid").dtype, h5::DType::kUInt8);
  EXPECT_EQ(f.ReadString("/status/code"), "not_converged");
  // Every node the schema lists is in a full file.
  for (const auto& node : EmbeddedSchema("fit")["hdf5"]["nodes"]) {
    EXPECT_TRUE(f.Exists(node["path"].get<std::string>())) << node["path"];
  }
}

TEST_F(FitFileTest, RejectsEachMissingItem) {
  int checked = 0;
  for (const auto& node : EmbeddedSchema("fit")["hdf5"]["nodes"]) {
    const std::string path = node["path"].get<std::string>();
    if (!node.value("required", true)) continue;  // /texture is optional as a whole
    const std::string file = Edited("missing", [&](h5::File& f) { f.Delete(path); });
    testing::ExpectFormatError([&] { ReadFitFile(file); }, file, path, "missing");
    ++checked;
  }
  EXPECT_GE(checked, 30);
  // Optional /texture: absent is fine, but its members are required when it exists.
  EXPECT_NO_THROW(ReadFitFile(Edited("notexture", [](h5::File& f) { f.Delete("/texture"); })));
}

TEST_F(FitFileTest, RejectsWrongDtypes) {
  std::string file = Edited("f32", [](h5::File& f) {
    f.Delete("/coefficients/shape");
    const float v[7] = {};
    f.WriteFloat32("/coefficients/shape", v, {7});
  });
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/coefficients/shape", "float32");
  file = Edited("width", [](h5::File& f) {
    f.Delete("/image/width");
    const double w = 500;
    f.WriteFloat64("/image/width", &w, {});
  });
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/image/width", "float64");
  file = Edited("status", [](h5::File& f) {
    f.Delete("/status/code");
    f.WriteInt32Scalar("/status/code", 0);
  });
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/status/code", "int32");
  file = Edited("group", [](h5::File& f) {
    f.Delete("/render/specular");
    f.CreateGroup("/render/specular");
  });
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/render/specular", "a group");
}

TEST_F(FitFileTest, RejectsWrongShapes) {
  std::string file = Edited("rot", [](h5::File& f) {
    f.Delete("/render/rotation_rad");
    const double v[2] = {0, 0};
    f.WriteFloat64("/render/rotation_rad", v, {2});
  });
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/render/rotation_rad", "[2]");
  file = Edited("coef2d", [](h5::File& f) {
    f.Delete("/coefficients/color");
    const double v[4] = {};
    f.WriteFloat64("/coefficients/color", v, {2, 2});
  });
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/coefficients/color", "[2, 2]");
  file = Edited("vertexids", [](h5::File& f) {  // one more vertex id than landmark ids (L = 3)
    f.Delete("/landmarks/vertex_id");
    const std::int32_t v[4] = {1, 2, 3, 4};
    f.WriteInt32("/landmarks/vertex_id", v, {4});
  });
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/landmarks/vertex_id", "[4]");
  file = Edited("valid", [](h5::File& f) {  // N = 5 from the texture, 6 flags
    f.Delete("/texture/valid");
    const std::uint8_t v[6] = {};
    f.WriteUInt8("/texture/valid", v, {6});
  });
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/texture/valid", "[6]");
  file = Edited("rgb", [](h5::File& f) {  // not a multiple of 3
    f.Delete("/texture/rgb");
    const float v[16] = {};
    f.WriteFloat32("/texture/rgb", v, {16});
  });
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/texture/rgb", "[16]");
}

TEST_F(FitFileTest, RejectsNanInfAndOutOfRangeValues) {
  auto replace_f64 = [&](const std::string& name, const std::string& path, std::vector<double> v,
                         std::vector<std::int64_t> dims) {
    return Edited(name, [=](h5::File& f) {
      f.Delete(path);
      f.WriteFloat64(path, v.data(), dims);
    });
  };
  std::string file = replace_f64("nan", "/coefficients/shape", {0, 1, NAN, 3, 4, 5, 6}, {7});
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/coefficients/shape[2]", "nan");
  file = replace_f64("inf", "/landmarks/image_px", {1, 2, 3, INFINITY, 5, 6}, {3, 2});
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/landmarks/image_px[3]", "inf");
  file = replace_f64("cost", "/status/image_cost", {-1}, {});
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/status/image_cost");
  file = replace_f64("focal", "/render/focal_length_px", {0}, {});
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/render/focal_length_px", "0");
  file = replace_f64("light", "/render/light_direction", {0, 0, 2}, {3});
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/render/light_direction", "|v| = 2");
  file = Edited("lmid", [](h5::File& f) {
    f.Delete("/landmarks/landmark_id");
    const std::int32_t v[3] = {36, 68, 1};
    f.WriteInt32("/landmarks/landmark_id", v, {3});
  });
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/landmarks/landmark_id[1]", "68");
  file = Edited("flag", [](h5::File& f) {
    f.Delete("/texture/valid");
    const std::uint8_t v[5] = {0, 1, 2, 0, 1};
    f.WriteUInt8("/texture/valid", v, {5});
  });
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/texture/valid[2]", "2");
}

TEST_F(FitFileTest, RejectsOtherFormatsVersionsAndEnums) {
  std::string file = Edited("v2", [](h5::File& f) {
    f.Delete("/version/majorVersion");
    f.WriteInt32Scalar("/version/majorVersion", 2);
    f.Delete("/coefficients");  // a newer layout: reported as a version problem, not a missing item
  });
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/version/majorVersion", "2");
  file = Edited("v0", [](h5::File& f) {
    f.Delete("/version/majorVersion");
    f.WriteInt32Scalar("/version/majorVersion", 0);
  });
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/version/majorVersion", "0");
  file = Edited("minor", [](h5::File& f) {
    f.Delete("/version/minorVersion");
    f.WriteInt32Scalar("/version/minorVersion", 7);
  });
  EXPECT_EQ(ReadFitFile(file).image_width, 500);  // minor versions are compatible
  file = Edited("format", [](h5::File& f) {
    f.Delete("/format");
    f.WriteString("/format", "mm-model");
  });
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/format", "mm-model");
  file = Edited("enum", [](h5::File& f) {
    f.Delete("/status/code");
    f.WriteString("/status/code", "great");
  });
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/status/code", "great");
  file = Edited("sha", [](h5::File& f) {
    f.Delete("/model/sha256");
    f.WriteString("/model/sha256", "ABC");
  });
  testing::ExpectFormatError([&] { ReadFitFile(file); }, file, "/model/sha256", "ABC");
}

TEST_F(FitFileTest, RejectsEmptyDirectoryRandomTruncatedAndForeignFiles) {
  const std::string empty = dir_ + "/empty.h5";
  std::ofstream(empty).close();
  testing::ExpectFormatError([&] { ReadFitFile(empty); }, empty, "file", "empty");
  testing::ExpectFormatError([&] { ReadFitFile(dir_); }, dir_, "file", "directory");
  std::string noise;
  for (int i = 0; i < 4096; ++i) noise.push_back(static_cast<char>((i * 2654435761u) >> 11));
  const std::string random = dir_ + "/random.h5";
  WriteFileAtomically(random, noise);
  testing::ExpectFormatError([&] { ReadFitFile(random); }, random, "file signature");
  const std::string signed_noise = dir_ + "/signed.h5";
  WriteFileAtomically(signed_noise, std::string("\x89HDF\r\n\x1a\n", 8) + noise);
  testing::ExpectFormatError([&] { ReadFitFile(signed_noise); }, signed_noise, "file");
  const std::string bytes = ReadFileBytes(good_);
  for (std::size_t cut = 1; cut < bytes.size(); cut += bytes.size() / 25 + 1) {
    const std::string cut_path = dir_ + "/cut.h5";
    WriteFileAtomically(cut_path, bytes.substr(0, cut));
    EXPECT_THROW(ReadFitFile(cut_path), FormatError) << "cut at " << cut << " of " << bytes.size();
  }
  // An HDF5 file of another kind (here: an empty one).
  const std::string other = dir_ + "/other.h5";
  {
    AtomicFile out(other);
    h5::File f = h5::File::Create(out.temp_path(), other);
    f.CreateGroup("/shape");
    f.Close();
    out.Commit();
  }
  testing::ExpectFormatError([&] { ReadFitFile(other); }, other, "/format", "missing");
}

TEST_F(FitFileTest, WriterRejectsInvalidFitsAndLeavesNoFile) {
  const std::string path = dir_ + "/bad.h5";
  FitFile fit = MakeFit();
  fit.status = "done";
  testing::ExpectFormatError([&] { WriteFitFile(fit, path); }, path, "/status/code", "done");
  fit = MakeFit();
  fit.texture_valid.pop_back();
  testing::ExpectFormatError([&] { WriteFitFile(fit, path); }, path, "/texture/valid", "[4]");
  fit = MakeFit();
  fit.model_sha256 = "";
  testing::ExpectFormatError([&] { WriteFitFile(fit, path); }, path, "/model/sha256");
  fit = MakeFit();
  fit.render.light_direction = {0, 0, 0};
  testing::ExpectFormatError([&] { WriteFitFile(fit, path); }, path, "/render/light_direction");
  fit = MakeFit();
  fit.shape_coefficients[0] = NAN;
  testing::ExpectFormatError([&] { WriteFitFile(fit, path); }, path, "/coefficients/shape[0]");
  fit = MakeFit();
  fit.image_width = 0;
  testing::ExpectFormatError([&] { WriteFitFile(fit, path); }, path, "/image/width");
  EXPECT_FALSE(std::filesystem::exists(path));
  for (const auto& entry : std::filesystem::directory_iterator(dir_)) {
    EXPECT_EQ(entry.path().string().find(".tmp-"), std::string::npos) << entry.path();
  }
  // A good write replaces an existing file only as a whole.
  WriteFitFile(MakeFit(2), good_);
  EXPECT_EQ(ReadFitFile(good_).texture_valid.size(), 2u);
}

TEST_F(FitFileTest, SummaryReportsCountsAndStatus) {
  const nlohmann::json s = SummarizeFit(MakeFit());
  EXPECT_EQ(s["shape_coefficients"], 7);
  EXPECT_EQ(s["color_coefficients"], 4);
  EXPECT_EQ(s["expression_coefficients"], 3);
  EXPECT_EQ(s["landmarks"], 3);
  EXPECT_EQ(s["texture_vertices"], 5);
  EXPECT_EQ(s["texture_extracted_fraction"], 0.4);  // 2 of 5
  EXPECT_EQ(s["status"], "not_converged");
  EXPECT_EQ(s["image_width"], 500);
}

TEST_F(FitFileTest, SchemaVersionMatchesTheCode) {
  const nlohmann::json& schema = EmbeddedSchema("fit");
  EXPECT_EQ(schema["format"], kFitFormat);
  EXPECT_EQ(schema["version"]["major"], kFitMajor);
  EXPECT_EQ(schema["version"]["minor"], kFitMinor);
}

}  // namespace
}  // namespace mm
