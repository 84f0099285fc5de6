// Cylindrical scans (OpenEXR): round trips, determinism, the documented header, and bad input (missing or
// mistyped channels and attributes, other versions, NaN/Inf, truncated and damaged files).
#include "formats/scan.h"

#include <Imath/half.h>
#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfIntAttribute.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <OpenEXR/ImfVecAttribute.h>
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <set>
#include <thread>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/schema.h"
#include "tests/formats/test_util.h"

namespace mm {
namespace {

// A synthetic scan with known values: a cylinder of radius 80 mm bulging towards phi = 0, colours varying
// with row and column, and a missing patch (the "hair" under a bathing cap) in the top rows.
CylindricalScan MakeScan(int rows, int cols) {
  CylindricalScan scan;
  scan.Resize(rows, cols);
  scan.mm_per_h_step = 0.75f;
  scan.radians_per_phi_step = static_cast<float>(2 * M_PI / cols);
  scan.axis_origin_mm = Eigen::Vector3f(1.5f, -20.25f, 3.0f);
  scan.subject_id = "subject-07";
  scan.expression_label = "aa";
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      const std::size_t k = scan.index(i, j);
      const float phi = (j - cols / 2) * scan.radians_per_phi_step;
      scan.valid[k] = (i < rows / 4 && j % 3 == 0) ? 0 : 1;
      scan.radius_mm[k] = 80.0f + 10.0f * std::cos(phi) + 0.01f * i;
      scan.red[k] = static_cast<float>(i) / rows;
      scan.green[k] = static_cast<float>(j) / cols;
      scan.blue[k] = 0.25f + 0.5f * ((i + j) % 2);
    }
  }
  return scan;
}

// Writes an EXR directly with the OpenEXR API: the scan's content, with channel types (a missing name
// means no channel) and attributes of the caller's choosing.
struct RawExr {
  std::map<std::string, Imf::PixelType> channels = {
      {"radius_mm", Imf::FLOAT}, {"R", Imf::FLOAT}, {"G", Imf::FLOAT}, {"B", Imf::FLOAT}, {"valid", Imf::UINT}};
  Imath::V2i data_origin{0, 0};  // the data window is origin .. origin + (width - 1, height - 1)
  std::set<std::string> omit;    // attributes not written (Header::erase of OpenEXR 3.1 leaks the attribute)
  std::function<void(Imf::Header*)> edit_header;
  std::function<void(CylindricalScan*, std::vector<std::uint32_t>*)> edit_values;

  void Write(const CylindricalScan& scan_in, const std::string& path) const {
    CylindricalScan scan = scan_in;
    std::vector<std::uint32_t> valid(scan.valid.begin(), scan.valid.end());
    if (edit_values) edit_values(&scan, &valid);
    const Imath::Box2i window(data_origin, data_origin + Imath::V2i(scan.width - 1, scan.height - 1));
    Imf::Header header(window, window);
    header.compression() = Imf::ZIP_COMPRESSION;
    auto insert = [&](const char* name, const Imf::Attribute& value) {
      if (omit.count(name) == 0) header.insert(name, value);
    };
    insert("mm.format", Imf::StringAttribute("mm-cylindrical-scan"));
    insert("mm.version", Imf::StringAttribute("1.0"));
    insert("mm.mmPerHStep", Imf::FloatAttribute(scan.mm_per_h_step));
    insert("mm.radiansPerPhiStep", Imf::FloatAttribute(scan.radians_per_phi_step));
    insert("mm.axisOriginMm", Imf::V3fAttribute(Imath::V3f(1.5f, -20.25f, 3.0f)));
    insert("mm.subjectId", Imf::StringAttribute(scan.subject_id));
    insert("mm.expressionLabel", Imf::StringAttribute(scan.expression_label));
    if (edit_header) edit_header(&header);
    const std::map<std::string, const std::vector<float>*> values = {
        {"radius_mm", &scan.radius_mm}, {"R", &scan.red}, {"G", &scan.green}, {"B", &scan.blue}};
    std::map<std::string, std::vector<half>> halves;
    std::vector<float> valid_float;
    // OpenEXR addresses pixel (x, y) of the data window at base + x * xstride + y * ystride.
    const std::ptrdiff_t shift = data_origin.x + static_cast<std::ptrdiff_t>(data_origin.y) * scan.width;
    auto at = [&](const auto* data) {
      return reinterpret_cast<char*>(const_cast<void*>(static_cast<const void*>(data - shift)));
    };
    Imf::FrameBuffer fb;
    for (const auto& [name, type] : channels) {
      header.channels().insert(name, Imf::Channel(type));
      if (name == "valid" && type == Imf::UINT) {
        fb.insert(name, Imf::Slice(Imf::UINT, at(valid.data()), 4, 4 * scan.width));
      } else if (name == "valid") {
        valid_float.assign(valid.begin(), valid.end());
        fb.insert(name, Imf::Slice(Imf::FLOAT, at(valid_float.data()), 4, 4 * scan.width));
      } else if (type == Imf::HALF) {
        auto& h = halves[name];
        for (float v : *values.at(name)) h.push_back(half(v));
        fb.insert(name, Imf::Slice(Imf::HALF, at(h.data()), 2, 2 * scan.width));
      } else {
        fb.insert(name, Imf::Slice(Imf::FLOAT, at(values.at(name)->data()), 4, 4 * scan.width));
      }
    }
    Imf::OutputFile out(path.c_str(), header);
    out.setFrameBuffer(fb);
    out.writePixels(scan.height);
  }
};

class ScanTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = testing::TempDir("scan"); }
  std::string dir_;
};

void ExpectSameScan(const CylindricalScan& out, const CylindricalScan& in) {
  ASSERT_EQ(out.height, in.height);
  ASSERT_EQ(out.width, in.width);
  EXPECT_EQ(out.mm_per_h_step, in.mm_per_h_step);
  EXPECT_EQ(out.radians_per_phi_step, in.radians_per_phi_step);
  EXPECT_EQ(out.axis_origin_mm, in.axis_origin_mm);
  EXPECT_EQ(out.subject_id, in.subject_id);
  EXPECT_EQ(out.expression_label, in.expression_label);
  EXPECT_EQ(out.valid, in.valid);
  int mismatches = 0;
  for (std::size_t k = 0; k < in.valid.size(); ++k) {
    const bool v = in.valid[k] != 0;
    // Invalid pixels read as 0 whatever was in memory.
    mismatches += out.radius_mm[k] != (v ? in.radius_mm[k] : 0.0f);
    mismatches += out.red[k] != (v ? in.red[k] : 0.0f);
    mismatches += out.green[k] != (v ? in.green[k] : 0.0f);
    mismatches += out.blue[k] != (v ? in.blue[k] : 0.0f);
  }
  EXPECT_EQ(mismatches, 0);
}

TEST_F(ScanTest, ResizeAllocatesAllChannelsInvalid) {
  CylindricalScan scan;
  scan.Resize(3, 5);
  EXPECT_EQ(scan.height, 3);
  EXPECT_EQ(scan.width, 5);
  for (auto* c : {&scan.radius_mm, &scan.red, &scan.green, &scan.blue}) EXPECT_EQ(c->size(), 15u);
  EXPECT_EQ(scan.valid, std::vector<std::uint8_t>(15, 0));
  EXPECT_EQ(scan.index(2, 4), 14u);
}

TEST_F(ScanTest, RoundTripKeepsEveryField) {
  CylindricalScan in = MakeScan(40, 64);
  in.radius_mm[in.index(0, 0)] = std::nanf("");  // undefined where invalid: written as 0
  ASSERT_EQ(in.valid[in.index(0, 0)], 0);
  const std::string path = dir_ + "/rt.exr";
  WriteScan(in, path);
  ExpectSameScan(ReadScan(path), in);
  ValidateScan(path);
}

TEST_F(ScanTest, RoundTripOfOnePixelAndEmptyLabels) {
  CylindricalScan in;
  in.Resize(1, 1);
  in.valid[0] = 1;
  in.radius_mm[0] = 0;
  in.red[0] = 1;
  const std::string path = dir_ + "/one.exr";
  WriteScan(in, path);
  ExpectSameScan(ReadScan(path), in);
}

TEST_F(ScanTest, WritingIsDeterministic) {
  const CylindricalScan scan = MakeScan(32, 48);
  WriteScan(scan, dir_ + "/a.exr");
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));  // a time stamp would differ by now
  WriteScan(scan, dir_ + "/b.exr");
  const std::string a = ReadFileBytes(dir_ + "/a.exr");
  EXPECT_EQ(a, ReadFileBytes(dir_ + "/b.exr"));
  CylindricalScan other = scan;
  other.radius_mm[100] += 1.0f;
  WriteScan(other, dir_ + "/c.exr");
  EXPECT_NE(a, ReadFileBytes(dir_ + "/c.exr"));
}

TEST_F(ScanTest, HeaderHasTheDocumentedChannelsAttributesAndCompression) {
  const std::string path = dir_ + "/h.exr";
  WriteScan(MakeScan(8, 16), path);
  Imf::InputFile file(path.c_str());
  const Imf::Header& h = file.header();
  EXPECT_EQ(h.compression(), Imf::ZIP_COMPRESSION);
  EXPECT_EQ(h.channels().findChannel("radius_mm")->type, Imf::FLOAT);
  EXPECT_EQ(h.channels().findChannel("R")->type, Imf::FLOAT);
  EXPECT_EQ(h.channels().findChannel("valid")->type, Imf::UINT);
  EXPECT_EQ(h.typedAttribute<Imf::StringAttribute>("mm.format").value(), kScanFormat);
  EXPECT_EQ(h.typedAttribute<Imf::StringAttribute>("mm.version").value(), "1.0");
  EXPECT_EQ(h.typedAttribute<Imf::FloatAttribute>("mm.mmPerHStep").value(), 0.75f);
  EXPECT_EQ(h.typedAttribute<Imf::V3fAttribute>("mm.axisOriginMm").value(), Imath::V3f(1.5f, -20.25f, 3.0f));
  EXPECT_EQ(h.typedAttribute<Imf::StringAttribute>("mm.expressionLabel").value(), "aa");
  // Every channel and attribute of the schema is in the file.
  for (const auto& c : EmbeddedSchema("scan")["exr"]["channels"]) {
    EXPECT_NE(h.channels().findChannel(c["name"].get<std::string>()), nullptr) << c["name"];
  }
  for (const auto& a : EmbeddedSchema("scan")["exr"]["attributes"]) {
    EXPECT_NE(h.find(a["name"].get<std::string>()), h.end()) << a["name"];
  }
}

TEST_F(ScanTest, ReadsAFileWrittenDirectlyWithHalfColours) {
  RawExr raw;
  raw.channels["R"] = raw.channels["G"] = raw.channels["B"] = Imf::HALF;
  const std::string path = dir_ + "/half.exr";
  const CylindricalScan in = MakeScan(12, 20);
  raw.Write(in, path);
  const CylindricalScan out = ReadScan(path);
  for (std::size_t k = 0; k < in.valid.size(); ++k) {
    if (in.valid[k] == 0) continue;
    EXPECT_NEAR(out.red[k], in.red[k], 1e-3);  // half precision
    EXPECT_EQ(out.radius_mm[k], in.radius_mm[k]);
  }
}

TEST_F(ScanTest, ReadsADataWindowAwayFromTheOrigin) {
  RawExr raw;
  raw.data_origin = {-7, 20};
  const std::string path = dir_ + "/window.exr";
  const CylindricalScan in = MakeScan(10, 14);
  raw.Write(in, path);
  ExpectSameScan(ReadScan(path), in);  // row 0, column 0 = the data window's top-left pixel
}

TEST_F(ScanTest, RejectsImagesBeyondTheMaximumExtent) {
  const int too_wide = EmbeddedSchema("scan")["exr"]["max_extent"].get<int>() + 1;
  const std::string path = dir_ + "/wide.exr";
  RawExr().Write(MakeScan(1, too_wide), path);
  testing::ExpectFormatError([&] { ReadScan(path); }, path, "dataWindow", std::to_string(too_wide) + " x 1");
  testing::ExpectFormatError([&] { WriteScan(MakeScan(1, too_wide), path); }, path, "height x width");
}

TEST_F(ScanTest, RejectsMissingOrMistypedChannels) {
  const CylindricalScan scan = MakeScan(8, 8);
  for (const std::string name : {"radius_mm", "R", "G", "B", "valid"}) {
    RawExr raw;
    raw.channels.erase(name);
    const std::string path = dir_ + "/missing-" + name + ".exr";
    raw.Write(scan, path);
    testing::ExpectFormatError([&] { ReadScan(path); }, path, "channel " + name, "missing");
  }
  RawExr half_radius;
  half_radius.channels["radius_mm"] = Imf::HALF;
  std::string path = dir_ + "/half-radius.exr";
  half_radius.Write(scan, path);
  testing::ExpectFormatError([&] { ReadScan(path); }, path, "channel radius_mm", "a HALF channel");
  RawExr float_valid;
  float_valid.channels["valid"] = Imf::FLOAT;
  path = dir_ + "/float-valid.exr";
  float_valid.Write(scan, path);
  testing::ExpectFormatError([&] { ReadScan(path); }, path, "channel valid", "a FLOAT channel");
}

TEST_F(ScanTest, RejectsMissingOrMistypedAttributes) {
  const CylindricalScan scan = MakeScan(8, 8);
  for (const auto& spec : EmbeddedSchema("scan")["exr"]["attributes"]) {
    const std::string name = spec["name"].get<std::string>();
    RawExr raw;
    raw.omit = {name};
    const std::string path = dir_ + "/noattr.exr";
    raw.Write(scan, path);
    testing::ExpectFormatError([&] { ReadScan(path); }, path, "attribute " + name, "missing");
  }
  RawExr wrong;
  wrong.omit = {"mm.mmPerHStep"};
  wrong.edit_header = [](Imf::Header* h) { h->insert("mm.mmPerHStep", Imf::StringAttribute("0.6")); };
  std::string path = dir_ + "/wrongtype.exr";
  wrong.Write(scan, path);
  testing::ExpectFormatError([&] { ReadScan(path); }, path, "attribute mm.mmPerHStep", "string");
  RawExr v3;
  v3.omit = {"mm.axisOriginMm"};
  v3.edit_header = [](Imf::Header* h) { h->insert("mm.axisOriginMm", Imf::IntAttribute(3)); };
  path = dir_ + "/wrongtype2.exr";
  v3.Write(scan, path);
  testing::ExpectFormatError([&] { ReadScan(path); }, path, "attribute mm.axisOriginMm", "int");
}

TEST_F(ScanTest, RejectsOtherFormatsAndMajorVersions) {
  const CylindricalScan scan = MakeScan(8, 8);
  auto with = [&](const std::string& name, const std::string& value) {
    RawExr raw;
    raw.edit_header = [=](Imf::Header* h) { h->insert(name, Imf::StringAttribute(value)); };
    const std::string path = dir_ + "/" + name + "-" + value + ".exr";
    raw.Write(scan, path);
    return path;
  };
  std::string path = with("mm.version", "2.0");
  testing::ExpectFormatError([&] { ReadScan(path); }, path, "attribute mm.version", "2.0");
  path = with("mm.version", "0.9");
  testing::ExpectFormatError([&] { ReadScan(path); }, path, "attribute mm.version", "0.9");
  path = with("mm.version", "one");
  testing::ExpectFormatError([&] { ReadScan(path); }, path, "attribute mm.version", "one");
  path = with("mm.format", "depth-map");
  testing::ExpectFormatError([&] { ReadScan(path); }, path, "attribute mm.format", "depth-map");
  EXPECT_EQ(ReadScan(with("mm.version", "1.4")).width, 8);  // minor versions are compatible
  // An ordinary EXR image without our attributes.
  RawExr plain;
  plain.omit = {"mm.format"};
  path = dir_ + "/plain.exr";
  plain.Write(scan, path);
  testing::ExpectFormatError([&] { ReadScan(path); }, path, "attribute mm.format", "missing");
}

TEST_F(ScanTest, RejectsNanInfAndOutOfRangeValues) {
  const CylindricalScan scan = MakeScan(8, 8);
  ASSERT_EQ(scan.valid[scan.index(0, 0)], 0);
  ASSERT_EQ(scan.valid[scan.index(5, 3)], 1);
  struct Case {
    std::string name, item, found;
    std::function<void(CylindricalScan*, std::vector<std::uint32_t>*)> edit;
  };
  const std::vector<Case> cases = {
      {"nan-invalid", "channel radius_mm, pixel (row 0, column 0)", "nan",
       [](CylindricalScan* s, std::vector<std::uint32_t>*) { s->radius_mm[0] = std::nanf(""); }},
      {"inf-valid", "channel G, pixel (row 5, column 3)", "inf",
       [](CylindricalScan* s, std::vector<std::uint32_t>*) { s->green[s->index(5, 3)] = INFINITY; }},
      {"negative-radius", "channel radius_mm, pixel (row 5, column 3)", "-1",
       [](CylindricalScan* s, std::vector<std::uint32_t>*) { s->radius_mm[s->index(5, 3)] = -1; }},
      {"bright", "channel B, pixel (row 5, column 3)", "1.5",
       [](CylindricalScan* s, std::vector<std::uint32_t>*) { s->blue[s->index(5, 3)] = 1.5f; }},
      {"valid-2", "channel valid, pixel (row 5, column 3)", "2",
       [](CylindricalScan* s, std::vector<std::uint32_t>* v) { (*v)[s->index(5, 3)] = 2; }},
  };
  for (const Case& c : cases) {
    RawExr raw;
    raw.edit_values = c.edit;
    const std::string path = dir_ + "/" + c.name + ".exr";
    raw.Write(scan, path);
    testing::ExpectFormatError([&] { ReadScan(path); }, path, c.item, c.found);
  }
  // Out-of-range colour at an invalid pixel is ignored (undefined there) and reads as 0.
  RawExr ignored;
  ignored.edit_values = [](CylindricalScan* s, std::vector<std::uint32_t>*) { s->red[0] = 7; };
  const std::string path = dir_ + "/ignored.exr";
  ignored.Write(scan, path);
  EXPECT_EQ(ReadScan(path).red[0], 0.0f);
  for (const auto& [attr, value] : std::vector<std::pair<std::string, float>>{
           {"mm.mmPerHStep", NAN}, {"mm.mmPerHStep", 0.0f}, {"mm.radiansPerPhiStep", -0.1f}}) {
    RawExr raw;
    const float v = value;
    const std::string a = attr;
    raw.edit_header = [=](Imf::Header* h) { h->insert(a, Imf::FloatAttribute(v)); };
    const std::string p = dir_ + "/badstep.exr";
    raw.Write(scan, p);
    testing::ExpectFormatError([&] { ReadScan(p); }, p, "attribute " + attr);
  }
  RawExr origin;
  origin.edit_header = [](Imf::Header* h) {
    h->insert("mm.axisOriginMm", Imf::V3fAttribute(Imath::V3f(0, INFINITY, 0)));
  };
  const std::string p = dir_ + "/badorigin.exr";
  origin.Write(scan, p);
  testing::ExpectFormatError([&] { ReadScan(p); }, p, "attribute mm.axisOriginMm[1]", "inf");
}

TEST_F(ScanTest, RejectsEmptyDirectoryRandomAndNonExrFiles) {
  const std::string empty = dir_ + "/empty.exr";
  std::ofstream(empty).close();
  testing::ExpectFormatError([&] { ReadScan(empty); }, empty, "file", "empty");
  testing::ExpectFormatError([&] { ReadScan(dir_); }, dir_, "file", "directory");
  testing::ExpectFormatError([&] { ReadScan(dir_ + "/none.exr"); }, dir_ + "/none.exr", "file");
  std::string noise;
  for (int i = 0; i < 4096; ++i) noise.push_back(static_cast<char>((i * 2654435761u) >> 13));
  const std::string random = dir_ + "/random.exr";
  WriteFileAtomically(random, noise);
  testing::ExpectFormatError([&] { ReadScan(random); }, random, "file signature");
  // Random bytes behind a valid magic number and version.
  const std::string magic = dir_ + "/magic.exr";
  WriteFileAtomically(magic, std::string("\x76\x2f\x31\x01\x02\x00\x00\x00", 8) + noise);
  testing::ExpectFormatError([&] { ReadScan(magic); }, magic, "header", "damage");
}

TEST_F(ScanTest, RejectsEveryTruncationWithoutCrashing) {
  const std::string path = dir_ + "/full.exr";
  WriteScan(MakeScan(24, 32), path);
  const std::string bytes = ReadFileBytes(path);
  int checked = 0;
  for (std::size_t cut = 1; cut < bytes.size(); cut += (cut < 600 ? 1 : 37)) {
    const std::string cut_path = dir_ + "/cut.exr";
    WriteFileAtomically(cut_path, bytes.substr(0, cut));
    EXPECT_THROW(ReadScan(cut_path), FormatError) << "cut at " << cut << " of " << bytes.size();
    ++checked;
  }
  EXPECT_GT(checked, 600);
}

// A hostile header attribute size (1.69 GB in a small file) made OpenEXR allocate 748 MB before it rejected
// the file; the reader now checks every attribute's size against the rest of the file first.
TEST_F(ScanTest, RejectsAttributeSizesBeyondTheFileBeforeAllocating) {
  const std::string path = dir_ + "/full.exr";
  WriteScan(MakeScan(24, 32), path);
  const std::string bytes = ReadFileBytes(path);
  const std::string marker = std::string("mm.subjectId") + '\0' + "string" + '\0';
  const std::size_t at = bytes.find(marker);
  ASSERT_NE(at, std::string::npos);
  for (const std::int32_t size :
       {std::int32_t{1690000000}, std::int32_t{-5}, static_cast<std::int32_t>(bytes.size())}) {
    std::string damaged = bytes;
    for (int k = 0; k < 4; ++k) damaged[at + marker.size() + k] = static_cast<char>((size >> (8 * k)) & 0xff);
    const std::string damaged_path = dir_ + "/huge-attribute.exr";
    WriteFileAtomically(damaged_path, damaged);
    rusage before{};
    getrusage(RUSAGE_SELF, &before);
    testing::ExpectFormatError([&] { ReadScan(damaged_path); }, damaged_path, "attribute mm.subjectId",
                               std::to_string(size) + " bytes");
    rusage after{};
    getrusage(RUSAGE_SELF, &after);
    EXPECT_LT(after.ru_maxrss - before.ru_maxrss, 64 * 1024) << "KiB allocated for a size of " << size;
  }
  // A data window of 1,000,000 x 1,000,000 pixels: OpenEXR sized a 943 MB buffer from it when opening.
  const std::string window = std::string("dataWindow") + '\0' + "box2i" + '\0';
  const std::size_t wat = bytes.find(window);
  ASSERT_NE(wat, std::string::npos);
  std::string huge = bytes;
  const std::int32_t box[4] = {0, 0, 999999, 999999};
  std::memcpy(&huge[wat + window.size() + 4], box, sizeof(box));  // after the size field; little-endian host
  WriteFileAtomically(dir_ + "/huge-window.exr", huge);
  rusage before{};
  getrusage(RUSAGE_SELF, &before);
  testing::ExpectFormatError([&] { ReadScan(dir_ + "/huge-window.exr"); }, dir_ + "/huge-window.exr", "dataWindow",
                             "1000000 x 1000000");
  rusage after{};
  getrusage(RUSAGE_SELF, &after);
  EXPECT_LT(after.ru_maxrss - before.ru_maxrss, 64 * 1024) << "KiB allocated for a huge data window";
  // Multi-part, tiled and deep files (version flags) are not scans.
  std::string tiled = bytes;
  tiled[5] = static_cast<char>(tiled[5] | 0x02);
  WriteFileAtomically(dir_ + "/tiled.exr", tiled);
  testing::ExpectFormatError([&] { ReadScan(dir_ + "/tiled.exr"); }, dir_ + "/tiled.exr", "version field", "0x");
}

TEST_F(ScanTest, RejectsDamagedPixelData) {
  const std::string path = dir_ + "/full.exr";
  WriteScan(MakeScan(24, 32), path);
  const std::string bytes = ReadFileBytes(path);
  // Damage the compressed scan-line blocks (the second half of the file; zlib checks its data).
  for (std::size_t pos = bytes.size() / 2; pos + 8 < bytes.size(); pos += bytes.size() / 16) {
    std::string damaged = bytes;
    for (int k = 0; k < 8; ++k) damaged[pos + k] = static_cast<char>(~damaged[pos + k]);
    const std::string damaged_path = dir_ + "/damaged.exr";
    WriteFileAtomically(damaged_path, damaged);
    EXPECT_THROW(ReadScan(damaged_path), FormatError) << "damage at " << pos;
  }
}

TEST_F(ScanTest, WriterValidatesAndLeavesNoFile) {
  const std::string path = dir_ + "/bad.exr";
  CylindricalScan short_channel = MakeScan(4, 4);
  short_channel.green.pop_back();
  testing::ExpectFormatError([&] { WriteScan(short_channel, path); }, path, "green", "15");
  CylindricalScan empty;
  testing::ExpectFormatError([&] { WriteScan(empty, path); }, path, "height x width", "0 x 0");
  CylindricalScan nan = MakeScan(4, 4);
  nan.blue[nan.index(3, 3)] = std::nanf("");
  testing::ExpectFormatError([&] { WriteScan(nan, path); }, path, "channel B, pixel (row 3, column 3)", "nan");
  CylindricalScan step = MakeScan(4, 4);
  step.radians_per_phi_step = 0;
  testing::ExpectFormatError([&] { WriteScan(step, path); }, path, "radians_per_phi_step", "0");
  CylindricalScan mask = MakeScan(4, 4);
  mask.valid[2] = 3;
  testing::ExpectFormatError([&] { WriteScan(mask, path); }, path, "channel valid", "3");
  EXPECT_FALSE(std::filesystem::exists(path));
  testing::ExpectFormatError([&] { WriteScan(MakeScan(4, 4), dir_); }, dir_, "output", "directory");
}

TEST_F(ScanTest, SummaryReportsSizeValidityAndRanges) {
  CylindricalScan scan;
  scan.Resize(2, 2);
  scan.valid = {1, 0, 1, 0};
  scan.radius_mm = {70, 999, 90, 999};
  scan.red = {0.5f, 0, 1, 0};
  scan.expression_label = "neutral";
  const nlohmann::json s = SummarizeScan(scan);
  EXPECT_EQ(s["height"], 2);
  EXPECT_EQ(s["width"], 2);
  EXPECT_EQ(s["valid_pixels"], 2);
  EXPECT_EQ(s["valid_fraction"], 0.5);
  EXPECT_EQ(s["radius_mm_min"], 70.0);
  EXPECT_EQ(s["radius_mm_max"], 90.0);
  EXPECT_EQ(s["mean_rgb"][0], 0.75);
  EXPECT_EQ(s["expression_label"], "neutral");
}

TEST_F(ScanTest, SchemaVersionMatchesTheCode) {
  const nlohmann::json& schema = EmbeddedSchema("scan");
  EXPECT_EQ(schema["format"], kScanFormat);
  EXPECT_EQ(schema["version"]["major"], kScanMajor);
  EXPECT_EQ(schema["version"]["minor"], kScanMinor);
  EXPECT_EQ(schema["exr"]["compression"], "ZIP");
}

}  // namespace
}  // namespace mm
