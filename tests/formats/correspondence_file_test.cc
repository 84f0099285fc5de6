// Correspondence files (HDF5): round trips of every field, the documented layout, and bad input (missing,
// mistyped or misshapen datasets, other versions, NaN/Inf, pixels outside a scan, inconsistent derived
// values, truncated and foreign files), plus the writer's refusal to leave an invalid file.
#include "formats/correspondence_file.h"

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

constexpr int kRefHeight = 20, kRefWidth = 30;    // H, W
constexpr int kScanHeight = 24, kScanWidth = 32;  // HS, WS

// A 3 x 2 grid of vertices (N = 6) with 4 triangles, a full flow and an evaluation; every value known.
// Vertex k sits at reference pixel (4 + 2 * (k / 2), 10 + 3 * (k % 2)), moved by (+1.5, -0.25) on the scan.
CorrespondenceFile MakeCorrespondence() {
  CorrespondenceFile c;
  c.reference_path = "scans/reference-open-2.exr";
  c.reference_sha256 = std::string(32, 'b') + "0123456789abcdef0123456789abcdef";
  c.reference_height = kRefHeight;
  c.reference_width = kRefWidth;
  c.scan_path = "scans/subject-07-aa.exr";
  c.scan_sha256 = "fedcba9876543210fedcba9876543210" + std::string(32, 'c');
  c.scan_height = kScanHeight;
  c.scan_width = kScanWidth;
  c.scan_label = "aa";
  c.subject_id = "subject-07";
  const int n = 6;
  c.reference_pixel.resize(2, n);
  c.scan_pixel.resize(2, n);
  c.shape_mm.resize(3, n);
  c.color.resize(3, n);
  for (int k = 0; k < n; ++k) {
    c.reference_pixel.col(k) << 4.0f + 2.0f * static_cast<float>(k / 2), 10.0f + 3.0f * static_cast<float>(k % 2);
    c.scan_pixel.col(k) = c.reference_pixel.col(k) + Eigen::Vector2f(1.5f, -0.25f);
    c.shape_mm.col(k) << -20.0f + static_cast<float>(k), 35.5f - 2.0f * static_cast<float>(k), 90.25f;
    c.color.col(k) << 0.1f * static_cast<float>(k), 0.5f, 1.0f - 0.1f * static_cast<float>(k);
    c.measured.push_back(k == 4 ? 0 : 1);
  }
  c.triangles.resize(3, 4);
  c.triangles << 0, 1, 2, 3,  //
      2, 3, 4, 5,             //
      1, 2, 3, 4;
  const std::size_t pixels = static_cast<std::size_t>(kRefHeight) * kRefWidth;
  for (std::size_t i = 0; i < pixels; ++i) {
    c.flow_d_row.push_back(1.5f + 0.001f * static_cast<float>(i));
    c.flow_d_col.push_back(-0.25f);
    c.flow_confidence.push_back(static_cast<float>(i % 7));
  }
  c.stats.method = "bootstrap";
  c.stats.seconds = 12.75;
  c.stats.final_cost = 0.0375;
  c.stats.measured_fraction = 5.0 / 6.0;
  c.stats.options_json = R"({"radius_weight":0.25,"window_radius":3})";
  c.evaluation = CorrespondenceEvaluation{0.41, 1.25, 5};
  return c;
}

void ExpectSameCorrespondence(const CorrespondenceFile& a, const CorrespondenceFile& b) {
  EXPECT_EQ(a.reference_path, b.reference_path);
  EXPECT_EQ(a.reference_sha256, b.reference_sha256);
  EXPECT_EQ(a.reference_height, b.reference_height);
  EXPECT_EQ(a.reference_width, b.reference_width);
  EXPECT_EQ(a.scan_path, b.scan_path);
  EXPECT_EQ(a.scan_sha256, b.scan_sha256);
  EXPECT_EQ(a.scan_height, b.scan_height);
  EXPECT_EQ(a.scan_width, b.scan_width);
  EXPECT_EQ(a.scan_label, b.scan_label);
  EXPECT_EQ(a.subject_id, b.subject_id);
  EXPECT_EQ(a.reference_pixel, b.reference_pixel);
  EXPECT_EQ(a.scan_pixel, b.scan_pixel);
  EXPECT_EQ(a.shape_mm, b.shape_mm);
  EXPECT_EQ(a.color, b.color);
  EXPECT_EQ(a.measured, b.measured);
  EXPECT_EQ(a.triangles, b.triangles);
  EXPECT_EQ(a.flow_d_row, b.flow_d_row);
  EXPECT_EQ(a.flow_d_col, b.flow_d_col);
  EXPECT_EQ(a.flow_confidence, b.flow_confidence);
  EXPECT_EQ(a.stats.method, b.stats.method);
  EXPECT_EQ(a.stats.seconds, b.stats.seconds);
  EXPECT_EQ(a.stats.final_cost, b.stats.final_cost);
  EXPECT_EQ(a.stats.measured_fraction, b.stats.measured_fraction);
  EXPECT_EQ(a.stats.options_json, b.stats.options_json);
  ASSERT_EQ(a.evaluation.has_value(), b.evaluation.has_value());
  if (a.evaluation) {
    EXPECT_EQ(a.evaluation->mean_mm, b.evaluation->mean_mm);
    EXPECT_EQ(a.evaluation->p95_mm, b.evaluation->p95_mm);
    EXPECT_EQ(a.evaluation->count, b.evaluation->count);
  }
}

class CorrespondenceFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::TempDir("correspondence");
    good_ = dir_ + "/good.h5";
    WriteCorrespondenceFile(MakeCorrespondence(), good_);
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
  std::string ReplacedF32(const std::string& name, const std::string& path, std::vector<float> v,
                          std::vector<std::int64_t> dims) {
    return Edited(name, [=](h5::File& f) {
      f.Delete(path);
      f.WriteFloat32(path, v.data(), dims);
    });
  }
  std::string ReplacedF64(const std::string& name, const std::string& path, double v) {
    return Edited(name, [=](h5::File& f) {
      f.Delete(path);
      f.WriteFloat64(path, &v, {});
    });
  }
  // The good file's float32 dataset with element `index` set to `value`.
  std::string WithF32Element(const std::string& name, const std::string& path, std::size_t index, float value) {
    const h5::File good = h5::File::OpenRead(good_);
    std::vector<float> v = good.ReadFloat32(path);
    const std::vector<std::int64_t> dims = good.Info(path).dims;
    v.at(index) = value;
    return ReplacedF32(name, path, v, dims);
  }
  std::string dir_, good_;
};

TEST_F(CorrespondenceFileTest, RoundTripKeepsEveryField) {
  const CorrespondenceFile read = ReadCorrespondenceFile(good_);
  ExpectSameCorrespondence(read, MakeCorrespondence());
  EXPECT_EQ(read.num_vertices(), 6);
  EXPECT_TRUE(read.has_flow());
  EXPECT_EQ(read.toolkit_version, MM_TOOLKIT_VERSION);
  ValidateCorrespondenceFile(good_);
}

TEST_F(CorrespondenceFileTest, RoundTripWithoutOptionalItems) {
  CorrespondenceFile in = MakeCorrespondence();
  in.triangles.resize(3, 0);
  in.flow_d_row.clear();
  in.flow_d_col.clear();
  in.flow_confidence.clear();
  in.evaluation.reset();
  in.scan_label = "";
  in.subject_id = "";
  in.stats.method = "mm-flow";
  in.stats.options_json = "{}";
  const std::string path = dir_ + "/bare.h5";
  WriteCorrespondenceFile(in, path);
  const CorrespondenceFile read = ReadCorrespondenceFile(path);
  ExpectSameCorrespondence(read, in);
  EXPECT_FALSE(read.has_flow());
  const h5::File f = h5::File::OpenRead(path);
  EXPECT_FALSE(f.Exists("/triangles"));
  EXPECT_FALSE(f.Exists("/flow"));
  EXPECT_FALSE(f.Exists("/evaluation"));
}

TEST_F(CorrespondenceFileTest, LayoutIsTheDocumentedOne) {
  const h5::File f = h5::File::OpenRead(good_);
  EXPECT_EQ(f.ReadString("/format"), "mm-correspondence");
  EXPECT_EQ(f.ReadIntScalar("/version/majorVersion"), kCorrespondenceMajor);
  EXPECT_EQ(f.ReadIntScalar("/version/minorVersion"), kCorrespondenceMinor);
  EXPECT_EQ(f.ReadIntScalar("/reference/height"), kRefHeight);
  EXPECT_EQ(f.ReadIntScalar("/scan/width"), kScanWidth);
  EXPECT_EQ(f.Info("/reference/height").ShapeString(), "scalar");
  EXPECT_EQ(f.Info("/vertices/reference_pixel").dtype, h5::DType::kFloat32);
  EXPECT_EQ(f.Info("/vertices/reference_pixel").ShapeString(), "[6, 2]");
  EXPECT_EQ(f.Info("/vertices/shape_mm").ShapeString(), "[6, 3]");
  EXPECT_EQ(f.Info("/vertices/measured").dtype, h5::DType::kUInt8);
  EXPECT_EQ(f.Info("/vertices/measured").ShapeString(), "[6]");
  EXPECT_EQ(f.Info("/triangles").dtype, h5::DType::kInt32);
  EXPECT_EQ(f.Info("/triangles").ShapeString(), "[4, 3]");
  EXPECT_EQ(f.Info("/flow/d_row").ShapeString(), "[20, 30]");
  EXPECT_EQ(f.Info("/stats/seconds").dtype, h5::DType::kFloat64);
  EXPECT_EQ(f.Info("/evaluation/count").dtype, h5::DType::kInt32);
  // Row-major, one row per vertex: vertex 1 is at reference (4, 13), seen on the scan at (5.5, 12.75).
  const std::vector<float> ref = f.ReadFloat32("/vertices/reference_pixel");
  EXPECT_EQ(ref[2], 4.0f);
  EXPECT_EQ(ref[3], 13.0f);
  const std::vector<float> scan = f.ReadFloat32("/vertices/scan_pixel");
  EXPECT_EQ(scan[2], 5.5f);
  EXPECT_EQ(scan[3], 12.75f);
  // Vertex 2 has x = -18 mm, triangle 1 (the second row) is (1, 3, 2), the flow at pixel (1, 0) is index 30.
  EXPECT_EQ(f.ReadFloat32("/vertices/shape_mm")[6], -18.0f);
  const std::vector<std::int64_t> tri = f.ReadInt64("/triangles");
  EXPECT_EQ((std::vector<std::int64_t>(tri.begin() + 3, tri.begin() + 6)), (std::vector<std::int64_t>{1, 3, 2}));
  EXPECT_FLOAT_EQ(f.ReadFloat32("/flow/d_row")[30], 1.53f);
  EXPECT_EQ(f.ReadString("/stats/method"), "bootstrap");
  // Every node the schema lists is in a full file.
  for (const auto& node : EmbeddedSchema("correspondence")["hdf5"]["nodes"]) {
    EXPECT_TRUE(f.Exists(node["path"].get<std::string>())) << node["path"];
  }
}

TEST_F(CorrespondenceFileTest, RejectsEachMissingItem) {
  int checked = 0;
  for (const auto& node : EmbeddedSchema("correspondence")["hdf5"]["nodes"]) {
    const std::string path = node["path"].get<std::string>();
    if (!node.value("required", true)) continue;  // /triangles, /flow and /evaluation are optional as a whole
    const std::string file = Edited("missing", [&](h5::File& f) { f.Delete(path); });
    testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, path, "missing");
    ++checked;
  }
  EXPECT_GE(checked, 35);
  EXPECT_NO_THROW(ReadCorrespondenceFile(Edited("nooptional", [](h5::File& f) {
    f.Delete("/triangles");
    f.Delete("/flow");
    f.Delete("/evaluation");
  })));
}

TEST_F(CorrespondenceFileTest, RejectsWrongDtypes) {
  std::string file = Edited("f64", [](h5::File& f) {
    f.Delete("/vertices/shape_mm");
    const double v[18] = {};
    f.WriteFloat64("/vertices/shape_mm", v, {6, 3});
  });
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/vertices/shape_mm", "float64");
  file = Edited("measured32", [](h5::File& f) {
    f.Delete("/vertices/measured");
    const std::int32_t v[6] = {1, 1, 1, 1, 0, 1};
    f.WriteInt32("/vertices/measured", v, {6});
  });
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/vertices/measured", "int32");
  file = ReplacedF64("heightf", "/reference/height", 20.0);
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/reference/height", "float64");
  file = Edited("method", [](h5::File& f) {
    f.Delete("/stats/method");
    f.WriteInt32Scalar("/stats/method", 1);
  });
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/stats/method", "int32");
  file = Edited("group", [](h5::File& f) {
    f.Delete("/stats/seconds");
    f.CreateGroup("/stats/seconds");
  });
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/stats/seconds", "a group");
}

TEST_F(CorrespondenceFileTest, RejectsWrongShapes) {
  std::string file = ReplacedF32("scanpx", "/vertices/scan_pixel", std::vector<float>(14, 1.0f), {7, 2});
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/vertices/scan_pixel", "[7, 2]");
  file = ReplacedF32("shape2", "/vertices/shape_mm", std::vector<float>(12, 1.0f), {6, 2});
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/vertices/shape_mm", "[6, 2]");
  file = ReplacedF32("color1d", "/vertices/color", std::vector<float>(18, 0.5f), {18});
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/vertices/color", "[18]");
  // The flow must have the stored reference size, also when all three flow datasets agree among themselves.
  file = Edited("flowsize", [](h5::File& f) {
    const std::vector<float> v(kRefHeight * (kRefWidth + 1), 0.0f);
    for (const char* path : {"/flow/d_row", "/flow/d_col", "/flow/confidence"}) {
      f.Delete(path);
      f.WriteFloat32(path, v.data(), {kRefHeight, kRefWidth + 1});
    }
  });
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/flow/d_row", "[20, 31]");
  file = Edited("tri4", [](h5::File& f) {
    f.Delete("/triangles");
    const std::int32_t v[8] = {0, 1, 2, 3, 2, 3, 4, 5};
    f.WriteInt32("/triangles", v, {2, 4});
  });
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/triangles", "[2, 4]");
  file = Edited("novertices", [](h5::File& f) {
    for (const char* path : {"/vertices/reference_pixel", "/vertices/scan_pixel"}) {
      f.Delete(path);
      f.WriteFloat32(path, nullptr, {0, 2});
    }
    for (const char* path : {"/vertices/shape_mm", "/vertices/color"}) {
      f.Delete(path);
      f.WriteFloat32(path, nullptr, {0, 3});
    }
    f.Delete("/vertices/measured");
    f.WriteUInt8("/vertices/measured", nullptr, {0});
    f.Delete("/triangles");
  });
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/vertices/reference_pixel", "[0, 2]");
}

TEST_F(CorrespondenceFileTest, RejectsNanInfAndOutOfRangeValues) {
  std::string file = WithF32Element("nan", "/vertices/shape_mm", 4, NAN);
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/vertices/shape_mm[4]", "nan");
  file = WithF32Element("inf", "/flow/d_col", 31, INFINITY);
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/flow/d_col[31]", "inf");
  file = WithF32Element("color", "/vertices/color", 5, 1.5f);
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/vertices/color[5]", "1.5");
  file = WithF32Element("confidence", "/flow/confidence", 0, -1.0f);
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/flow/confidence[0]", "-1");
  // Pixel positions: rows in [0, H), columns in [0, W) on the reference; [0, HS), [0, WS) on the scan.
  file = WithF32Element("refrow", "/vertices/reference_pixel", 4, static_cast<float>(kRefHeight));
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/vertices/reference_pixel[4]", "20");
  file = WithF32Element("refcol", "/vertices/reference_pixel", 1, -0.5f);
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/vertices/reference_pixel[1]", "-0.5");
  // Row 21 is outside the reference (H = 20) but inside the scan (HS = 24): accepted on the scan side.
  EXPECT_NO_THROW(ReadCorrespondenceFile(WithF32Element("scanrow", "/vertices/scan_pixel", 0, 21.0f)));
  file = WithF32Element("scancol", "/vertices/scan_pixel", 7, static_cast<float>(kScanWidth));
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/vertices/scan_pixel[7]", "32");
  file = Edited("measured2", [](h5::File& f) {
    f.Delete("/vertices/measured");
    const std::uint8_t v[6] = {1, 1, 2, 1, 0, 1};
    f.WriteUInt8("/vertices/measured", v, {6});
  });
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/vertices/measured[2]", "2");
  auto triangles_with = [&](const std::string& name, std::int32_t value) {
    return Edited(name, [=](h5::File& f) {
      f.Delete("/triangles");
      const std::int32_t v[6] = {0, 1, 2, 3, 4, value};
      f.WriteInt32("/triangles", v, {2, 3});
    });
  };
  file = triangles_with("tri6", 6);  // N = 6
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/triangles[5]", "6");
  file = triangles_with("trineg", -1);
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/triangles[5]", "-1");
  EXPECT_NO_THROW(ReadCorrespondenceFile(triangles_with("tri5", 5)));
  // measured_fraction must be the mean of the flags (5 of 6).
  file = ReplacedF64("fraction", "/stats/measured_fraction", 0.8);
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/stats/measured_fraction", "0.8");
  file = ReplacedF64("fraction2", "/stats/measured_fraction", 1.25);
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/stats/measured_fraction", "1.25");
  file = ReplacedF64("seconds", "/stats/seconds", -1);
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/stats/seconds", "-1");
  file = ReplacedF64("cost", "/stats/final_cost", NAN);
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/stats/final_cost", "nan");
  file = ReplacedF64("p95", "/evaluation/p95_mm", INFINITY);
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/evaluation/p95_mm", "inf");
  file = Edited("count", [](h5::File& f) {
    f.Delete("/evaluation/count");
    f.WriteInt32Scalar("/evaluation/count", 0);
  });
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/evaluation/count", "0");
  file = Edited("height", [](h5::File& f) {
    f.Delete("/scan/height");
    f.WriteInt32Scalar("/scan/height", 0);
  });
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/scan/height", "0");
  file = Edited("options", [](h5::File& f) {
    f.Delete("/stats/options");
    f.WriteString("/stats/options", "radius_weight=0.25");
  });
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/stats/options", "radius_weight=0.25");
  file = Edited("optionsarray", [](h5::File& f) {
    f.Delete("/stats/options");
    f.WriteString("/stats/options", "[1, 2]");
  });
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/stats/options", "[1, 2]");
}

TEST_F(CorrespondenceFileTest, RejectsOtherFormatsVersionsAndEnums) {
  std::string file = Edited("v2", [](h5::File& f) {
    f.Delete("/version/majorVersion");
    f.WriteInt32Scalar("/version/majorVersion", 2);
    f.Delete("/vertices");  // a newer layout: reported as a version problem, not a missing item
  });
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/version/majorVersion", "2");
  try {
    ReadCorrespondenceFile(file);
  } catch (const FormatError& e) {
    EXPECT_NE(e.expected().find("newer than this toolkit"), std::string::npos) << e.what();
  }
  file = Edited("v0", [](h5::File& f) {
    f.Delete("/version/majorVersion");
    f.WriteInt32Scalar("/version/majorVersion", 0);
  });
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/version/majorVersion", "0");
  // A later minor version may add optional items; this reader ignores them.
  file = Edited("minor", [](h5::File& f) {
    f.Delete("/version/minorVersion");
    f.WriteInt32Scalar("/version/minorVersion", 3);
    f.WriteInt32Scalar("/stats/iterations", 40);
  });
  EXPECT_EQ(ReadCorrespondenceFile(file).scan_label, "aa");
  file = Edited("format", [](h5::File& f) {
    f.Delete("/format");
    f.WriteString("/format", "mm-fit");
  });
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/format", "mm-fit");
  file = Edited("enum", [](h5::File& f) {
    f.Delete("/stats/method");
    f.WriteString("/stats/method", "magic");
  });
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/stats/method", "magic");
  file = Edited("sha", [](h5::File& f) {
    f.Delete("/scan/sha256");
    f.WriteString("/scan/sha256", std::string(64, 'A'));
  });
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(file); }, file, "/scan/sha256", "AAAA");
}

TEST_F(CorrespondenceFileTest, RejectsEmptyDirectoryRandomTruncatedAndForeignFiles) {
  const std::string empty = dir_ + "/empty.h5";
  std::ofstream(empty).close();
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(empty); }, empty, "file", "empty");
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(dir_); }, dir_, "file", "directory");
  std::string noise;
  for (int i = 0; i < 4096; ++i) noise.push_back(static_cast<char>((i * 2654435761u) >> 11));
  const std::string random = dir_ + "/random.h5";
  WriteFileAtomically(random, noise);
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(random); }, random, "file signature");
  const std::string signed_noise = dir_ + "/signed.h5";
  WriteFileAtomically(signed_noise, std::string("\x89HDF\r\n\x1a\n", 8) + noise);
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(signed_noise); }, signed_noise, "file");
  const std::string bytes = ReadFileBytes(good_);
  int cuts = 0;
  for (std::size_t cut = 1; cut < bytes.size(); cut += bytes.size() / 25 + 1) {
    const std::string cut_path = dir_ + "/cut.h5";
    WriteFileAtomically(cut_path, bytes.substr(0, cut));
    EXPECT_THROW(ReadCorrespondenceFile(cut_path), FormatError) << "cut at " << cut << " of " << bytes.size();
    ++cuts;
  }
  EXPECT_GE(cuts, 20);
  // An HDF5 file of another kind (no /format).
  const std::string other = dir_ + "/other.h5";
  {
    AtomicFile out(other);
    h5::File f = h5::File::Create(out.temp_path(), other);
    f.CreateGroup("/shape");
    f.Close();
    out.Commit();
  }
  testing::ExpectFormatError([&] { ReadCorrespondenceFile(other); }, other, "/format", "missing");
}

TEST_F(CorrespondenceFileTest, WriterRejectsInvalidCorrespondencesAndLeavesNoFile) {
  const std::string path = dir_ + "/bad.h5";
  CorrespondenceFile c = MakeCorrespondence();
  c.stats.method = "optical-flow";
  testing::ExpectFormatError([&] { WriteCorrespondenceFile(c, path); }, path, "/stats/method", "optical-flow");
  c = MakeCorrespondence();
  c.measured.pop_back();
  testing::ExpectFormatError([&] { WriteCorrespondenceFile(c, path); }, path, "/vertices/measured", "[5]");
  c = MakeCorrespondence();
  c.shape_mm.conservativeResize(3, 5);
  testing::ExpectFormatError([&] { WriteCorrespondenceFile(c, path); }, path, "/vertices/shape_mm", "[5, 3]");
  c = MakeCorrespondence();
  c.flow_confidence.pop_back();
  testing::ExpectFormatError([&] { WriteCorrespondenceFile(c, path); }, path, "/flow/confidence", "599 values");
  c = MakeCorrespondence();
  c.flow_d_col.clear();  // a partial flow is not "no flow"
  testing::ExpectFormatError([&] { WriteCorrespondenceFile(c, path); }, path, "/flow/d_col", "0 values");
  c = MakeCorrespondence();
  c.reference_height = 0;
  testing::ExpectFormatError([&] { WriteCorrespondenceFile(c, path); }, path, "/reference/height");
  c = MakeCorrespondence();
  c.scan_pixel(1, 3) = 40.0f;  // WS = 32
  testing::ExpectFormatError([&] { WriteCorrespondenceFile(c, path); }, path, "/vertices/scan_pixel[7]", "40");
  c = MakeCorrespondence();
  c.color(2, 0) = NAN;
  testing::ExpectFormatError([&] { WriteCorrespondenceFile(c, path); }, path, "/vertices/color[2]", "nan");
  c = MakeCorrespondence();
  c.stats.measured_fraction = 1.0;  // vertex 4 is not measured
  testing::ExpectFormatError([&] { WriteCorrespondenceFile(c, path); }, path, "/stats/measured_fraction", "1");
  c = MakeCorrespondence();
  c.reference_sha256 = "";
  testing::ExpectFormatError([&] { WriteCorrespondenceFile(c, path); }, path, "/reference/sha256");
  c = MakeCorrespondence();
  c.stats.options_json = "";
  testing::ExpectFormatError([&] { WriteCorrespondenceFile(c, path); }, path, "/stats/options");
  c = MakeCorrespondence();
  c.evaluation->count = 0;
  testing::ExpectFormatError([&] { WriteCorrespondenceFile(c, path); }, path, "/evaluation/count", "0");
  EXPECT_FALSE(std::filesystem::exists(path));
  for (const auto& entry : std::filesystem::directory_iterator(dir_)) {
    EXPECT_EQ(entry.path().string().find(".tmp-"), std::string::npos) << entry.path();
  }
  // A good write replaces an existing file only as a whole.
  c = MakeCorrespondence();
  c.scan_label = "open-3";
  WriteCorrespondenceFile(c, good_);
  EXPECT_EQ(ReadCorrespondenceFile(good_).scan_label, "open-3");
}

TEST_F(CorrespondenceFileTest, WrapColumnStaysInsideTheScan) {
  EXPECT_EQ(WrapColumn(3.5f, 32), 3.5f);
  EXPECT_EQ(WrapColumn(33.0f, 32), 1.0f);
  EXPECT_EQ(WrapColumn(-1.0f, 32), 31.0f);
  EXPECT_EQ(WrapColumn(32.0f, 32), 0.0f);
  const float tiny = WrapColumn(-1e-7f, 32);  // -1e-7 + 32 rounds to 32 in float
  EXPECT_GE(tiny, 0.0f);
  EXPECT_LT(tiny, 32.0f);
  EXPECT_TRUE(std::isnan(WrapColumn(NAN, 32)));  // left for the validator
  // A wrapped position passes the writer's check.
  CorrespondenceFile c = MakeCorrespondence();
  c.scan_pixel(1, 0) = WrapColumn(-1e-7f, kScanWidth);
  c.scan_pixel(1, 1) = WrapColumn(-2.5f, kScanWidth);
  WriteCorrespondenceFile(c, dir_ + "/wrapped.h5");
  EXPECT_EQ(ReadCorrespondenceFile(dir_ + "/wrapped.h5").scan_pixel(1, 1), 29.5f);
}

TEST_F(CorrespondenceFileTest, DetectsItsOwnFormatOnly) {
  EXPECT_TRUE(IsCorrespondenceFile(h5::File::OpenRead(good_)));
  const std::string other = Edited("notcorr", [](h5::File& f) {
    f.Delete("/format");
    f.WriteString("/format", "mm-fit");
  });
  EXPECT_FALSE(IsCorrespondenceFile(h5::File::OpenRead(other)));
  const std::string numeric = Edited("numericformat", [](h5::File& f) {
    f.Delete("/format");
    f.WriteInt32Scalar("/format", 7);
  });
  EXPECT_FALSE(IsCorrespondenceFile(h5::File::OpenRead(numeric)));
  const std::string none = Edited("noformat", [](h5::File& f) { f.Delete("/format"); });
  EXPECT_FALSE(IsCorrespondenceFile(h5::File::OpenRead(none)));
}

TEST_F(CorrespondenceFileTest, SummaryReportsCountsAndStats) {
  const nlohmann::json s = SummarizeCorrespondence(ReadCorrespondenceFile(good_));
  EXPECT_EQ(s["format"], "mm-correspondence");
  EXPECT_EQ(s["vertices"], 6);
  EXPECT_EQ(s["triangles"], 4);
  EXPECT_EQ(s["measured_vertices"], 5);
  EXPECT_EQ(s["measured_fraction"], 5.0 / 6.0);
  EXPECT_EQ(s["reference_size"], nlohmann::json::array({20, 30}));
  EXPECT_EQ(s["scan_size"], nlohmann::json::array({24, 32}));
  EXPECT_EQ(s["scan_label"], "aa");
  EXPECT_EQ(s["method"], "bootstrap");
  EXPECT_EQ(s["flow_stored"], true);
  EXPECT_EQ(s["evaluation"]["count"], 5);
  EXPECT_EQ(s["evaluation"]["mean_mm"], 0.41);
  EXPECT_EQ(s["toolkit_version"], MM_TOOLKIT_VERSION);
  CorrespondenceFile bare = MakeCorrespondence();
  bare.evaluation.reset();
  bare.flow_d_row.clear();
  bare.flow_d_col.clear();
  bare.flow_confidence.clear();
  const nlohmann::json b = SummarizeCorrespondence(bare);
  EXPECT_FALSE(b.contains("evaluation"));
  EXPECT_EQ(b["flow_stored"], false);
}

TEST_F(CorrespondenceFileTest, SchemaVersionMatchesTheCode) {
  const nlohmann::json& schema = EmbeddedSchema("correspondence");
  EXPECT_EQ(schema["format"], kCorrespondenceFormat);
  EXPECT_EQ(schema["version"]["major"], kCorrespondenceMajor);
  EXPECT_EQ(schema["version"]["minor"], kCorrespondenceMinor);
}

}  // namespace
}  // namespace mm
