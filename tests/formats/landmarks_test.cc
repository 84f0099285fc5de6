// 2D landmarks: .pts and JSON round trips, the 1-based .pts convention, samples and bad input.
#include "formats/landmarks.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>

#include "formats/error.h"
#include "formats/schema.h"
#include "tests/formats/test_util.h"

namespace mm {
namespace {

// A full 68-point set with distinct, non-integer coordinates (exact binary fractions).
Landmarks2D Full68() {
  Landmarks2D l;
  for (int i = 0; i < 68; ++i) {
    l.ids.push_back(i);
    l.points.emplace_back(10.25 + 3.5 * i, 300.75 - 2.125 * i);
  }
  return l;
}

// The curves of schemas/landmarks.md ("Samples"), computed independently of the sample files.
std::vector<Eigen::Vector2d> SampleLayout() {
  const double pi = std::acos(-1.0);
  std::vector<Eigen::Vector2d> p;
  for (int i = 0; i < 17; ++i) {
    const double t = pi - i * pi / 16;
    p.emplace_back(128 + 70 * std::cos(t), 120 + 80 * std::sin(t));
  }
  for (double x0 : {70.0, 141.0}) {
    for (int k = 0; k < 5; ++k) p.emplace_back(x0 + 11.25 * k, 95 - 8 * std::sin(pi * k / 4));
  }
  for (int k = 0; k < 4; ++k) p.emplace_back(128, 105 + 13 * k);
  for (int k = 0; k < 5; ++k) p.emplace_back(113 + 7.5 * k, 152 + 5 * std::sin(pi * k / 4));
  for (double cx : {94.0, 162.0}) {
    for (int k = 0; k < 6; ++k) {
      const double t = pi - k * pi / 3;
      p.emplace_back(cx + 12 * std::cos(t), 110 - 5 * std::sin(t));
    }
  }
  for (int k = 0; k < 12; ++k) {
    const double t = pi - k * pi / 6;
    const double s = std::sin(t);
    p.emplace_back(128 + 24 * std::cos(t), 175 - (s > 0 ? 9 : 11) * s);
  }
  for (int k = 0; k < 8; ++k) {
    const double t = pi - k * pi / 4;
    p.emplace_back(128 + 20 * std::cos(t), 175 - 3 * std::sin(t));
  }
  return p;
}

class LandmarksTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = testing::TempDir("landmarks"); }
  std::string Write(const std::string& name, const std::string& content) {
    const std::string path = dir_ + "/" + name;
    std::ofstream(path, std::ios::binary) << content;
    return path;
  }
  std::string PtsText(int n, const std::string& body_line = "1 2") {
    std::string s = "version: 1\nn_points: " + std::to_string(n) + "\n{\n";
    for (int i = 0; i < n; ++i) s += body_line + "\n";
    return s + "}\n";
  }
  std::string dir_;
};

TEST_F(LandmarksTest, JsonRoundTripIsExactForEveryField) {
  Landmarks2D in;
  in.image_path = "frames/img 001.png";
  in.ids = {36, 45, 30, 48, 54, 8, 0};
  for (size_t i = 0; i < in.ids.size(); ++i) in.points.emplace_back(0.1 * (i + 1) + 100, -0.3 + 1.0 / 3 * i);
  const std::string path = dir_ + "/rt.json";
  WriteLandmarksJson(in, path);
  const Landmarks2D out = ReadLandmarks(path);
  EXPECT_EQ(out.image_path, in.image_path);
  EXPECT_EQ(out.ids, in.ids);
  ASSERT_EQ(out.points.size(), in.points.size());
  for (size_t i = 0; i < in.points.size(); ++i) {
    EXPECT_EQ(out.points[i].x(), in.points[i].x()) << i;
    EXPECT_EQ(out.points[i].y(), in.points[i].y()) << i;
  }
}

TEST_F(LandmarksTest, PtsRoundTripKeepsPointsAndIds) {
  const Landmarks2D in = Full68();
  const std::string path = dir_ + "/rt.pts";
  WritePts(in, path);
  const Landmarks2D out = ReadLandmarks(path);
  EXPECT_EQ(out.ids, in.ids);
  EXPECT_EQ(out.image_path, "");
  ASSERT_EQ(out.points.size(), 68u);
  for (size_t i = 0; i < 68; ++i) {
    EXPECT_EQ(out.points[i], in.points[i]) << i;  // exact for these binary fractions
  }
  // Non-representable decimals survive within the rounding of the +-1 shift.
  Landmarks2D decimals = Full68();
  decimals.points[5] = {0.1, 123.456789};
  WritePts(decimals, path);
  EXPECT_NEAR(ReadLandmarks(path).points[5].x(), 0.1, 1e-12);
  EXPECT_NEAR(ReadLandmarks(path).points[5].y(), 123.456789, 1e-12);
}

TEST_F(LandmarksTest, PtsIsOneBased) {
  Landmarks2D in = Full68();
  in.points[0] = {0, 0};  // centre of the top-left pixel
  const std::string path = dir_ + "/origin.pts";
  WritePts(in, path);
  std::ifstream f(path);
  std::string line;
  for (int i = 0; i < 4; ++i) std::getline(f, line);
  EXPECT_EQ(line, "1 1");
  const Landmarks2D read = ReadLandmarks(Write("one.pts", PtsText(68, "1 1")));
  EXPECT_EQ(read.points[0], Eigen::Vector2d(0, 0));
  EXPECT_EQ(read.points[67], Eigen::Vector2d(0, 0));
}

TEST_F(LandmarksTest, ReadsPtsWithCrLfAndExtraSpaces) {
  std::string text = "version: 1\r\nn_points:  68\r\n{\r\n";
  for (int i = 0; i < 68; ++i) text += "  " + std::to_string(i + 1) + ".5\t 7 \r\n";
  text += "}\r\n\r\n";
  const Landmarks2D l = ReadLandmarks(Write("crlf.pts", text));
  ASSERT_EQ(l.points.size(), 68u);
  EXPECT_EQ(l.points[2], Eigen::Vector2d(2.5, 6));
}

TEST_F(LandmarksTest, SamplesMatchTheDocumentedLayoutAndEachOther) {
  const Landmarks2D json = ReadLandmarks(testing::SamplePath("landmarks/example.json"));
  const Landmarks2D pts = ReadLandmarks(testing::SamplePath("landmarks/example.pts"));
  const std::vector<Eigen::Vector2d> layout = SampleLayout();
  ASSERT_EQ(layout.size(), 68u);
  ASSERT_EQ(json.points.size(), 68u);
  ASSERT_EQ(pts.points.size(), 68u);
  for (int i = 0; i < 68; ++i) {
    EXPECT_EQ(json.ids[i], i);
    EXPECT_LT((json.points[i] - layout[i]).norm(), 0.0075) << i;  // rounded to 0.01 px
    EXPECT_LT((pts.points[i] - json.points[i]).norm(), 1e-9) << i;
  }
  // Plausible anatomy, image coordinates: the chin is lowest, eyes above the nose tip above the mouth.
  EXPECT_EQ(json.points[8], Eigen::Vector2d(128, 200));
  EXPECT_LT(json.points[36].x(), json.points[45].x());
  EXPECT_LT(json.points[37].y(), json.points[30].y());
  EXPECT_LT(json.points[30].y(), json.points[51].y());
  EXPECT_LT(json.points[57].y(), json.points[8].y());
}

TEST_F(LandmarksTest, RejectsEmptyFileDirectoryAndRandomBytes) {
  const std::string empty = Write("empty.pts", "");
  testing::ExpectFormatError([&] { ReadLandmarks(empty); }, empty, "file", "empty");
  testing::ExpectFormatError([&] { ReadLandmarks(dir_); }, dir_, "file", "directory");
  std::string noise;
  for (int i = 0; i < 300; ++i) noise.push_back(static_cast<char>((i * 97 + 1) % 256));
  const std::string random = Write("random.json", noise);
  testing::ExpectFormatError([&] { ReadLandmarks(random); }, random, "content");
  const std::string random_json = Write("random2.json", "{" + noise);
  testing::ExpectFormatError([&] { ReadLandmarks(random_json); }, random_json, "JSON", "parse error");
}

TEST_F(LandmarksTest, RejectsEveryTruncation) {
  const std::string pts_text = PtsText(68, "12.5 40.25");
  for (size_t cut = 1; cut < pts_text.size() - 1; ++cut) {  // "...}" without the final newline is complete
    const std::string path = Write("cut.pts", pts_text.substr(0, cut));
    EXPECT_THROW(ReadLandmarks(path), FormatError) << cut;
  }
  const std::string json_path = dir_ + "/full.json";
  WriteLandmarksJson(Full68(), json_path);
  const std::string json_text = ReadFileBytes(json_path);
  for (size_t cut = 1; cut < json_text.size() - 1; cut += 7) {
    const std::string path = Write("cut.json", json_text.substr(0, cut));
    EXPECT_THROW(ReadLandmarks(path), FormatError) << cut;
  }
}

TEST_F(LandmarksTest, RejectsWrongPtsHeadersAndCounts) {
  std::string path = Write("v2.pts", "version: 2\nn_points: 68\n{\n}\n");
  testing::ExpectFormatError([&] { ReadLandmarks(path); }, path, "line 1: version", "2");
  path = Write("n49.pts", PtsText(49));
  testing::ExpectFormatError([&] { ReadLandmarks(path); }, path, "line 2: n_points", "49");
  std::string fewer = PtsText(68);
  fewer.erase(fewer.find("1 2\n"), 4);
  path = Write("fewer.pts", fewer);
  testing::ExpectFormatError([&] { ReadLandmarks(path); }, path, "points", "67");
  std::string more = PtsText(68);
  more.insert(more.find("}"), "3 4\n");
  path = Write("more.pts", more);
  testing::ExpectFormatError([&] { ReadLandmarks(path); }, path, "points", "69");
  path = Write("nonpts.pts", "version: 1\n{\n}\n");
  testing::ExpectFormatError([&] { ReadLandmarks(path); }, path, "line 2: n_points");
  path = Write("nobrace.pts", "version: 1\nn_points: 68\n1 2\n");
  testing::ExpectFormatError([&] { ReadLandmarks(path); }, path, "line 3", "1 2");
  path = Write("three.pts", PtsText(68, "1 2 3"));
  testing::ExpectFormatError([&] { ReadLandmarks(path); }, path, "line 4", "1 2 3");
  path = Write("trailing.pts", PtsText(68) + "junk\n");
  testing::ExpectFormatError([&] { ReadLandmarks(path); }, path, "line 73", "junk");
  path = Write("word.pts", "version: one\nn_points: 68\n");
  testing::ExpectFormatError([&] { ReadLandmarks(path); }, path, "line 1: version", "one");
}

TEST_F(LandmarksTest, RejectsNanAndInfInPts) {
  for (const char* bad : {"nan 2", "1 inf", "-inf 1", "1 x", "1e400 2"}) {
    std::string text = PtsText(68);
    text.replace(text.find("1 2\n", text.find("{")), 3, bad);
    const std::string path = Write("nan.pts", text);
    testing::ExpectFormatError([&] { ReadLandmarks(path); }, path, "line 4");
  }
}

TEST_F(LandmarksTest, RejectsBadJson) {
  const std::string ok_point = R"({"id": 1, "x": 2, "y": 3})";
  auto doc = [&](const std::string& format, const std::string& version, const std::string& points) {
    return "{\"format\": " + format + ", \"version\": " + version + ", \"points\": [" + points + "]}";
  };
  EXPECT_EQ(ReadLandmarks(Write("ok.json", doc("\"mm-landmarks\"", "\"1.7\"", ok_point))).ids, std::vector<int>{1});
  struct Case {
    std::string text, item, found;
  };
  const std::vector<Case> cases = {
      {doc("\"mm-landmarks\"", "\"2.0\"", ok_point), "version", "2.0"},
      {doc("\"mm-landmarks\"", "\"0.1\"", ok_point), "version", "0.1"},
      {doc("\"mm-landmarks\"", "1.0", ok_point), "version", "number 1.0"},
      {doc("\"mm-landmark\"", "\"1.0\"", ok_point), "format", "mm-landmark"},
      {R"({"version": "1.0", "points": []})", "format", "missing"},
      {R"({"format": "mm-landmarks", "points": []})", "version", "missing"},
      {R"({"format": "mm-landmarks", "version": "1.0"})", "points", "missing"},
      {doc("\"mm-landmarks\"", "\"1.0\"", ""), "points", "0"},
      {doc("\"mm-landmarks\"", "\"1.0\"", R"({"x": 2, "y": 3})"), "points[0].id", "missing"},
      {doc("\"mm-landmarks\"", "\"1.0\"", R"({"id": 1, "y": 3})"), "points[0].x", "missing"},
      {doc("\"mm-landmarks\"", "\"1.0\"", R"({"id": 1, "x": "2", "y": 3})"), "points[0].x", "string"},
      {doc("\"mm-landmarks\"", "\"1.0\"", R"({"id": 1.5, "x": 2, "y": 3})"), "points[0].id", "1.5"},
      {doc("\"mm-landmarks\"", "\"1.0\"", R"({"id": 68, "x": 2, "y": 3})"), "points[0].id", "68"},
      {doc("\"mm-landmarks\"", "\"1.0\"", R"({"id": -1, "x": 2, "y": 3})"), "points[0].id", "-1"},
      {doc("\"mm-landmarks\"", "\"1.0\"", ok_point + "," + ok_point), "points[1].id", "also points[0]"},
      {doc("\"mm-landmarks\"", "\"1.0\"", R"({"id": 1, "x": 1e999, "y": 3})"), "JSON", "overflow"},
      {doc("\"mm-landmarks\"", "\"1.0\"", R"({"id": 1, "x": NaN, "y": 3})"), "JSON", "parse error"},
      {doc("\"mm-landmarks\"", "\"1.0\"", "[1, 2]"), "points[0]", "array"},
      {"[1, 2, 3]", "content", "[1, 2, 3]"},
  };
  for (const Case& c : cases) {
    const std::string path = Write("bad.json", c.text);
    testing::ExpectFormatError([&] { ReadLandmarks(path); }, path, c.item, c.found);
  }
  std::string many;
  for (int i = 0; i < 69; ++i) many += (i ? "," : "") + std::string(R"({"id": 0, "x": 2, "y": 3})");
  const std::string path = Write("many.json", doc("\"mm-landmarks\"", "\"1.0\"", many));
  testing::ExpectFormatError([&] { ReadLandmarks(path); }, path, "points", "69");
}

TEST_F(LandmarksTest, WritersValidateAndLeaveNoFileOnError) {
  const std::string pts = dir_ + "/bad.pts";
  Landmarks2D subset;
  subset.ids = {3, 4};
  subset.points = {{1, 2}, {3, 4}};
  testing::ExpectFormatError([&] { WritePts(subset, pts); }, pts, "points", "2 points");
  Landmarks2D shuffled = Full68();
  std::swap(shuffled.ids[0], shuffled.ids[1]);
  testing::ExpectFormatError([&] { WritePts(shuffled, pts); }, pts, "points", "another order");
  EXPECT_FALSE(std::filesystem::exists(pts));
  const std::string json = dir_ + "/bad.json";
  Landmarks2D nan = subset;
  nan.points[1].y() = std::nan("");
  testing::ExpectFormatError([&] { WriteLandmarksJson(nan, json); }, json, "points[1].y");
  Landmarks2D mismatch = subset;
  mismatch.ids.push_back(5);
  testing::ExpectFormatError([&] { WriteLandmarksJson(mismatch, json); }, json, "ids", "3 ids");
  Landmarks2D duplicate = subset;
  duplicate.ids = {4, 4};
  testing::ExpectFormatError([&] { WriteLandmarksJson(duplicate, json); }, json, "points[1].id");
  EXPECT_FALSE(std::filesystem::exists(json));
}

TEST_F(LandmarksTest, SchemaCarriesTheRulesTheReaderApplies) {
  const nlohmann::json& schema = EmbeddedSchema("landmarks");
  EXPECT_EQ(schema["format"], kLandmarksFormat);
  EXPECT_EQ(schema["version"]["major"], kLandmarksMajor);
  EXPECT_EQ(schema["version"]["minor"], kLandmarksMinor);
  EXPECT_EQ(schema["pts"]["header"][1]["name"], "n_points");
  EXPECT_EQ(schema["pts"]["header"][1]["allowed"], nlohmann::json::array({68}));
}

TEST_F(LandmarksTest, SummaryReportsCountBoxAndCompleteness) {
  const nlohmann::json s = SummarizeLandmarks(Full68());
  EXPECT_EQ(s["count"], 68);
  EXPECT_EQ(s["complete_ibug68"], true);
  EXPECT_EQ(s["bbox_min_px"][0], 10.25);
  EXPECT_EQ(s["bbox_max_px"][0], 10.25 + 3.5 * 67);
  EXPECT_EQ(s["bbox_min_px"][1], 300.75 - 2.125 * 67);
  Landmarks2D subset;
  subset.ids = {30};
  subset.points = {{5, 6}};
  EXPECT_EQ(SummarizeLandmarks(subset)["complete_ibug68"], false);
}

}  // namespace
}  // namespace mm
