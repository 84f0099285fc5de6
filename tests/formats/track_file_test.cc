// Video track files (HDF5): round trips of every field, the documented layout, the frame's rendering
// parameters, and bad input (damaged files, fit files given as tracks, invalid TrackFiles on write).
#include "formats/track_file.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <functional>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/hdf5_io.h"
#include "formats/schema.h"
#include "tests/formats/test_util.h"
#include "tests/formats/track_sample.h"

namespace mm {
namespace {

using testing::MakeTrack;

void ExpectSameRender(const RenderParameters& a, const RenderParameters& b) {
  EXPECT_EQ(a.rotation_rad, b.rotation_rad);
  EXPECT_EQ(a.translation_mm, b.translation_mm);
  EXPECT_EQ(a.focal_length_px, b.focal_length_px);
  EXPECT_EQ(a.principal_point_px, b.principal_point_px);
  EXPECT_EQ(a.ambient_rgb, b.ambient_rgb);
  EXPECT_EQ(a.directional_rgb, b.directional_rgb);
  EXPECT_EQ(a.light_direction, b.light_direction);
  EXPECT_EQ(a.specular, b.specular);
  EXPECT_EQ(a.shininess, b.shininess);
  EXPECT_EQ(a.color_contrast, b.color_contrast);
  EXPECT_EQ(a.gains, b.gains);
  EXPECT_EQ(a.offsets, b.offsets);
}

void ExpectSameTrack(const TrackFile& a, const TrackFile& b) {
  EXPECT_EQ(a.model_path, b.model_path);
  EXPECT_EQ(a.model_sha256, b.model_sha256);
  EXPECT_EQ(a.video_path, b.video_path);
  EXPECT_EQ(a.video_bytes, b.video_bytes);
  EXPECT_EQ(a.video_sha256, b.video_sha256);
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  EXPECT_EQ(a.fps, b.fps);
  EXPECT_EQ(a.shape_coefficients, b.shape_coefficients);
  EXPECT_EQ(a.color_coefficients, b.color_coefficients);
  EXPECT_EQ(a.extracted_texture, b.extracted_texture);
  EXPECT_EQ(a.texture_valid, b.texture_valid);
  ExpectSameRender(a.render, b.render);
  EXPECT_EQ(a.key_frames, b.key_frames);
  EXPECT_EQ(a.num_tracked_expression, b.num_tracked_expression);
  ASSERT_EQ(a.frames.size(), b.frames.size());
  for (std::size_t f = 0; f < a.frames.size(); ++f) {
    EXPECT_EQ(a.frames[f].status, b.frames[f].status) << f;
    EXPECT_EQ(a.frames[f].note, b.frames[f].note) << f;
    EXPECT_EQ(a.frames[f].rotation_rad, b.frames[f].rotation_rad) << f;
    EXPECT_EQ(a.frames[f].translation_mm, b.frames[f].translation_mm) << f;
    EXPECT_EQ(a.frames[f].expression, b.frames[f].expression) << f;
    EXPECT_EQ(a.frames[f].image_cost, b.frames[f].image_cost) << f;
    EXPECT_EQ(a.frames[f].visible_face_pixels, b.frames[f].visible_face_pixels) << f;
  }
}

class TrackFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::TempDir("track");
    good_ = dir_ + "/good.h5";
    WriteTrackFile(MakeTrack(), good_);
  }
  // A copy of the good file with one edit applied through the HDF5 layer.
  std::string Edited(const std::string& name, const std::function<void(h5::File&)>& edit) {
    std::string path = dir_ + "/" + name + ".h5";
    std::filesystem::copy_file(good_, path, std::filesystem::copy_options::overwrite_existing);
    h5::File f = h5::File::OpenReadWrite(path);
    edit(f);
    f.Close();
    return path;
  }
  std::string ReplacedInt32(const std::string& name, const std::string& item, std::vector<std::int32_t> v,
                            std::vector<std::int64_t> dims) {
    return Edited(name, [=](h5::File& f) {
      f.Delete(item);
      f.WriteInt32(item, v.data(), dims);
    });
  }
  std::string ReplacedFloat64(const std::string& name, const std::string& item, std::vector<double> v,
                              std::vector<std::int64_t> dims) {
    return Edited(name, [=](h5::File& f) {
      f.Delete(item);
      f.WriteFloat64(item, v.data(), dims);
    });
  }
  void ExpectNoFileLeft(const std::string& path) {
    EXPECT_FALSE(std::filesystem::exists(path)) << path;
    for (const auto& entry : std::filesystem::directory_iterator(dir_)) {
      EXPECT_EQ(entry.path().string().find(".tmp-"), std::string::npos) << entry.path();
    }
  }
  std::string dir_, good_;
};

TEST_F(TrackFileTest, RoundTripKeepsEveryFieldStatusAndNote) {
  const TrackFile in = MakeTrack();
  const TrackFile out = ReadTrackFile(good_);
  ExpectSameTrack(out, in);
  ValidateTrackFile(good_);
  // Every status survives, and the notes byte for byte (UTF-8, quotes, backslash, newline).
  ASSERT_EQ(out.frames.size(), 5u);
  EXPECT_EQ(out.frames[2].status, TrackStatus::kReinitialized);
  EXPECT_EQ(out.frames[3].status, TrackStatus::kLost);
  EXPECT_EQ(out.frames[3].note, "no face found \xE2\x80\x94 Gesicht verloren");
  EXPECT_EQ(out.frames[4].note, "back\\slash\nsecond line \xF0\x9F\x98\x80");
  EXPECT_EQ(out.video_bytes, 5'000'000'123LL);
}

TEST_F(TrackFileTest, RoundTripOfOneFrameWithoutTextureOrExpression) {
  TrackFile in = MakeTrack();
  in.extracted_texture.resize(0);
  in.texture_valid.clear();
  in.frames.resize(1);
  in.frames[0].expression.resize(0);
  in.frames[0].note = "";
  in.key_frames = {0};
  in.num_tracked_expression = 0;
  in.video_bytes = 0;
  const std::string path = dir_ + "/bare.h5";
  WriteTrackFile(in, path);
  ExpectSameTrack(ReadTrackFile(path), in);
  const h5::File f = h5::File::OpenRead(path);
  EXPECT_FALSE(f.Exists("/person/texture"));
  EXPECT_EQ(f.Info("/frames/expression").ShapeString(), "[1, 0]");
}

TEST_F(TrackFileTest, LayoutIsTheDocumentedOne) {
  const h5::File f = h5::File::OpenRead(good_);
  EXPECT_EQ(f.ReadString("/format"), "mm-track");
  EXPECT_EQ(f.ReadIntScalar("/version/majorVersion"), kTrackMajor);
  EXPECT_EQ(f.ReadIntScalar("/version/minorVersion"), kTrackMinor);
  EXPECT_EQ(f.Info("/video/bytes").dtype, h5::DType::kInt64);
  EXPECT_EQ(f.Info("/video/fps").ShapeString(), "scalar");
  EXPECT_EQ(f.Info("/frames/status").dtype, h5::DType::kInt32);
  EXPECT_EQ(f.ReadInt64("/frames/status"), (std::vector<std::int64_t>{0, 0, 1, 2, 1}));
  EXPECT_EQ(f.Info("/frames/notes").ShapeString(), "[5]");
  EXPECT_EQ(f.Info("/frames/rotation_rad").ShapeString(), "[5, 3]");
  EXPECT_EQ(f.ReadFloat64("/frames/translation_mm")[3], 4.0);  // row-major: frame 1, x = 3 + 1
  EXPECT_EQ(f.Info("/frames/expression").ShapeString(), "[5, 3]");
  EXPECT_EQ(f.ReadFloat64("/frames/expression")[3 * 4], 0.1 * 4);  // frame 4, component 0
  EXPECT_EQ(f.Info("/person/texture/rgb").dtype, h5::DType::kFloat32);
  EXPECT_EQ(f.Info("/person/texture/valid").dtype, h5::DType::kUInt8);
  EXPECT_EQ(f.ReadInt64("/tracking/key_frames"), (std::vector<std::int64_t>{0, 2}));
  for (const auto& node : EmbeddedSchema("track")["hdf5"]["nodes"]) {
    EXPECT_TRUE(f.Exists(node["path"].get<std::string>())) << node["path"];
  }
}

TEST_F(TrackFileTest, RejectsEachMissingItem) {
  int checked = 0;
  for (const auto& node : EmbeddedSchema("track")["hdf5"]["nodes"]) {
    const std::string path = node["path"].get<std::string>();
    if (!node.value("required", true)) continue;  // /person/texture is optional as a whole
    const std::string file = Edited("missing", [&](h5::File& f) { f.Delete(path); });
    testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, path, "missing");
    ++checked;
  }
  EXPECT_GE(checked, 40);
  EXPECT_NO_THROW(ReadTrackFile(Edited("notexture", [](h5::File& f) { f.Delete("/person/texture"); })));
}

TEST_F(TrackFileTest, DamagedFilesGiveOneLineNamingTheItem) {
  // Wrong format name.
  std::string file = Edited("format", [](h5::File& f) {
    f.Delete("/format");
    f.WriteString("/format", "mm-trak");
  });
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/format", "mm-trak");
  // Major version 2 with another layout: a version problem, not a missing item.
  file = Edited("v2", [](h5::File& f) {
    f.Delete("/version/majorVersion");
    f.WriteInt32Scalar("/version/majorVersion", 2);
    f.Delete("/frames");
  });
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/version/majorVersion", "2");
  // A newer minor version is read.
  file = Edited("minor", [](h5::File& f) {
    f.Delete("/version/minorVersion");
    f.WriteInt32Scalar("/version/minorVersion", 3);
  });
  EXPECT_EQ(ReadTrackFile(file).frames.size(), 5u);
  file = Edited("nostatus", [](h5::File& f) { f.Delete("/frames/status"); });
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/frames/status", "missing");
  // Wrong shapes: a pose of 2 components, expression rows for 4 of the 5 frames, 4 notes.
  file = ReplacedFloat64("rot", "/frames/rotation_rad", std::vector<double>(10, 0.0), {5, 2});
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/frames/rotation_rad", "[5, 2]");
  file = ReplacedFloat64("expr", "/frames/expression", std::vector<double>(12, 0.0), {4, 3});
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/frames/expression", "[4, 3]");
  file = Edited("notes", [](h5::File& f) {
    f.Delete("/frames/notes");
    f.WriteStrings("/frames/notes", {"a", "b", "c", "d"});
  });
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/frames/notes", "[4]");
  file = Edited("bytes32", [](h5::File& f) {
    f.Delete("/video/bytes");
    f.WriteInt32Scalar("/video/bytes", 12);
  });
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/video/bytes", "int32");
  // Status code 7 in frame 3.
  file = ReplacedInt32("status7", "/frames/status", {0, 0, 1, 7, 1}, {5});
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/frames/status[3]", "7");
  // Values: NaN in a pose, a negative cost, fps 0, a light direction of length 2, a bad hash.
  file = ReplacedFloat64("nan", "/frames/translation_mm",
                         {0, 0, -800, 0, 0, -800, 0, NAN, -800, 0, 0, -800, 0, 0, -800}, {5, 3});
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/frames/translation_mm[7]", "nan");
  file = ReplacedFloat64("cost", "/frames/image_cost", {0, 0, -0.5, 0, 0}, {5});
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/frames/image_cost[2]");
  file = ReplacedFloat64("fps", "/video/fps", {0}, {});
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/video/fps", "0");
  file = ReplacedFloat64("light", "/render/light_direction", {0, 0, 2}, {3});
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/render/light_direction", "|v| = 2");
  file = Edited("sha", [](h5::File& f) {
    f.Delete("/video/sha256");
    f.WriteString("/video/sha256", "XYZ");
  });
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/video/sha256", "XYZ");
  file = Edited("valid", [](h5::File& f) {  // N = 4 from the texture, 5 flags
    f.Delete("/person/texture/valid");
    const std::uint8_t v[5] = {};
    f.WriteUInt8("/person/texture/valid", v, {5});
  });
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/person/texture/valid", "[5]");
}

TEST_F(TrackFileTest, CrossChecksOfKeyFramesAndTrackedComponents) {
  std::string file = ReplacedInt32("key5", "/tracking/key_frames", {0, 5}, {2});
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/tracking/key_frames[1]", "5");
  file = ReplacedInt32("keyneg", "/tracking/key_frames", {-1}, {1});
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/tracking/key_frames[0]", "-1");
  file = ReplacedInt32("keyorder", "/tracking/key_frames", {2, 1}, {2});
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/tracking/key_frames[1]", "1");
  file = ReplacedInt32("keytwice", "/tracking/key_frames", {2, 2}, {2});
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/tracking/key_frames[1]", "2");
  file = ReplacedInt32("nokeys", "/tracking/key_frames", {}, {0});
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/tracking/key_frames", "none");
  file = Edited("tracked", [](h5::File& f) {  // KE = 3
    f.Delete("/tracking/num_tracked_expression");
    f.WriteInt32Scalar("/tracking/num_tracked_expression", 4);
  });
  testing::ExpectFormatError([&] { ReadTrackFile(file); }, file, "/tracking/num_tracked_expression", "4");
  file = Edited("tracked3", [](h5::File& f) {  // = KE is fine
    f.Delete("/tracking/num_tracked_expression");
    f.WriteInt32Scalar("/tracking/num_tracked_expression", 3);
  });
  EXPECT_EQ(ReadTrackFile(file).num_tracked_expression, 3);
}

TEST_F(TrackFileTest, FitFileIsRejectedAsATrackAndViceVersa) {
  FitFile fit;
  fit.model_path = "m.h5";
  fit.model_sha256 = std::string(64, '0');
  fit.image_width = 10;
  fit.image_height = 10;
  const std::string fit_path = dir_ + "/fit.h5";
  WriteFitFile(fit, fit_path);
  try {
    ReadTrackFile(fit_path);
    ADD_FAILURE() << "a fit file was read as a track";
  } catch (const FormatError& e) {
    EXPECT_EQ(std::string(e.what()), fit_path +
                                         ": /format: expected \"mm-track\" (a track file), found \"mm-fit\" (a fit "
                                         "file, not a track)");
  }
  testing::ExpectFormatError([&] { ValidateTrackFile(fit_path); }, fit_path, "/format", "mm-fit");
  testing::ExpectFormatError([&] { ReadFitFile(good_); }, good_, "/format", "mm-track");
}

TEST_F(TrackFileTest, WriterRejectsInvalidTracksAndLeavesNoFile) {
  const std::string path = dir_ + "/bad.h5";
  TrackFile t = MakeTrack();
  t.frames[2].rotation_rad[1] = NAN;
  testing::ExpectFormatError([&] { WriteTrackFile(t, path); }, path, "/frames/rotation_rad[7]", "nan");
  t = MakeTrack();
  t.frames[1].status = static_cast<TrackStatus>(3);
  testing::ExpectFormatError([&] { WriteTrackFile(t, path); }, path, "/frames/status[1]", "3");
  t = MakeTrack();
  t.frames[4].expression = Eigen::VectorXd::Zero(2);
  testing::ExpectFormatError([&] { WriteTrackFile(t, path); }, path, "/frames/expression", "frame 4 with 2");
  t = MakeTrack();
  t.key_frames = {0, 5};
  testing::ExpectFormatError([&] { WriteTrackFile(t, path); }, path, "/tracking/key_frames[1]", "5");
  t = MakeTrack();
  t.key_frames = {3, 1};
  testing::ExpectFormatError([&] { WriteTrackFile(t, path); }, path, "/tracking/key_frames[1]", "1");
  t = MakeTrack();
  t.num_tracked_expression = 5;
  testing::ExpectFormatError([&] { WriteTrackFile(t, path); }, path, "/tracking/num_tracked_expression", "5");
  t = MakeTrack();
  t.frames.clear();
  t.key_frames.clear();
  testing::ExpectFormatError([&] { WriteTrackFile(t, path); }, path, "/frames/status", "0 frames");
  t = MakeTrack();
  t.frames[0].note = std::string("a\0b", 3);
  testing::ExpectFormatError([&] { WriteTrackFile(t, path); }, path, "/frames/notes[0]", "NUL");
  t = MakeTrack();
  t.frames[1].image_cost = -1;
  testing::ExpectFormatError([&] { WriteTrackFile(t, path); }, path, "/frames/image_cost[1]");
  t = MakeTrack();
  t.frames[1].visible_face_pixels = -1;
  testing::ExpectFormatError([&] { WriteTrackFile(t, path); }, path, "/frames/visible_face_pixels[1]");
  t = MakeTrack();
  t.fps = 0;
  testing::ExpectFormatError([&] { WriteTrackFile(t, path); }, path, "/video/fps", "0");
  t = MakeTrack();
  t.width = 0;
  testing::ExpectFormatError([&] { WriteTrackFile(t, path); }, path, "/video/width");
  t = MakeTrack();
  t.video_sha256 = "";
  testing::ExpectFormatError([&] { WriteTrackFile(t, path); }, path, "/video/sha256");
  t = MakeTrack();
  t.texture_valid.pop_back();
  testing::ExpectFormatError([&] { WriteTrackFile(t, path); }, path, "/person/texture/valid", "[3]");
  t = MakeTrack();
  t.render.light_direction = {0, 0, 0};
  testing::ExpectFormatError([&] { WriteTrackFile(t, path); }, path, "/render/light_direction");
  ExpectNoFileLeft(path);
  // A failed write over an existing file leaves that file as it was; a good one replaces it as a whole.
  t = MakeTrack();
  t.frames[0].translation_mm[2] = INFINITY;
  testing::ExpectFormatError([&] { WriteTrackFile(t, good_); }, good_, "/frames/translation_mm[2]", "inf");
  ExpectSameTrack(ReadTrackFile(good_), MakeTrack());
  WriteTrackFile(MakeTrack(2), good_);
  EXPECT_EQ(ReadTrackFile(good_).texture_valid.size(), 2u);
}

TEST(TrackFile, FrameRenderMergesTheFramePoseIntoTheFirstFitsRender) {
  const TrackFile t = MakeTrack();
  for (int f = 0; f < 5; ++f) {
    const RenderParameters r = t.FrameRender(f);
    EXPECT_EQ(r.rotation_rad, t.frames[f].rotation_rad) << f;
    EXPECT_EQ(r.translation_mm, t.frames[f].translation_mm) << f;
    // Everything else is the first fit's.
    RenderParameters expected = t.render;
    expected.rotation_rad = t.frames[f].rotation_rad;
    expected.translation_mm = t.frames[f].translation_mm;
    ExpectSameRender(r, expected);
  }
  EXPECT_NE(t.FrameRender(4).rotation_rad, t.render.rotation_rad);
  EXPECT_THROW(t.FrameRender(5), std::out_of_range);
  EXPECT_THROW(t.FrameRender(-1), std::out_of_range);
}

TEST(TrackFile, StatusNamesAndParsing) {
  for (TrackStatus s : {TrackStatus::kOk, TrackStatus::kReinitialized, TrackStatus::kLost}) {
    EXPECT_EQ(ParseTrackStatus(TrackStatusName(s)), s);
  }
  EXPECT_STREQ(TrackStatusName(TrackStatus::kOk), "ok");
  EXPECT_STREQ(TrackStatusName(TrackStatus::kReinitialized), "reinitialized");
  EXPECT_STREQ(TrackStatusName(TrackStatus::kLost), "lost");
  EXPECT_EQ(static_cast<int>(ParseTrackStatus("lost")), 2);  // the code stored in /frames/status
  testing::ExpectFormatError([] { ParseTrackStatus("Lost"); }, "(track status)", "status", "Lost");
  testing::ExpectFormatError([] { ParseTrackStatus(""); }, "(track status)", "status");
}

TEST(TrackFile, SummaryCountsStatusesAndCostQuantilesOfTheFramesNotLost) {
  const nlohmann::json s = SummarizeTrack(MakeTrack());
  EXPECT_EQ(s["format"], "mm-track");
  EXPECT_EQ(s["frames"], 5);
  EXPECT_EQ(s["key_frames"], nlohmann::json::array({0, 2}));
  EXPECT_EQ(s["width"], 640);
  EXPECT_EQ(s["video_bytes"], 5'000'000'123LL);
  EXPECT_NEAR(s["duration_s"].get<double>(), 5 / 29.97, 1e-12);
  EXPECT_EQ(s["expression_coefficients"], 3);
  EXPECT_EQ(s["num_tracked_expression"], 2);
  EXPECT_EQ(s["texture_extracted_fraction"], 0.5);  // 2 of 4
  EXPECT_EQ(s["status_counts"]["ok"], 2);
  EXPECT_EQ(s["status_counts"]["reinitialized"], 2);
  EXPECT_EQ(s["status_counts"]["lost"], 1);
  // Costs 0.01, 0.02, 0.03, 0.05 (frame 3, lost, with 0.04, is left out).
  EXPECT_DOUBLE_EQ(s["image_cost"]["min"].get<double>(), 0.01);
  EXPECT_DOUBLE_EQ(s["image_cost"]["median"].get<double>(), 0.025);
  EXPECT_DOUBLE_EQ(s["image_cost"]["p90"].get<double>(), 0.03 + 0.7 * 0.02);  // rank 2.7 of 0..3
  EXPECT_DOUBLE_EQ(s["image_cost"]["max"].get<double>(), 0.05);
  TrackFile all_lost = MakeTrack();
  for (TrackFrame& f : all_lost.frames) f.status = TrackStatus::kLost;
  EXPECT_TRUE(SummarizeTrack(all_lost)["image_cost"].is_null());
}

TEST(TrackFile, SchemaVersionMatchesTheCode) {
  const nlohmann::json& schema = EmbeddedSchema("track");
  EXPECT_EQ(schema["format"], kTrackFormat);
  EXPECT_EQ(schema["version"]["major"], kTrackMajor);
  EXPECT_EQ(schema["version"]["minor"], kTrackMinor);
}

}  // namespace
}  // namespace mm
