// Cylindrical scans in OpenEXR (OpenEXR 3.1 C++ API). The channel and attribute lists, pixel types and
// value rules come from schemas/scan.schema.json (EmbeddedSchema("scan")), so the document and the check
// cannot drift apart.
#include <OpenEXR/Iex.h>
#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <OpenEXR/ImfVecAttribute.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/scan.h"
#include "formats/schema.h"

namespace mm {

namespace {

const nlohmann::json& ExrSchema() { return EmbeddedSchema("scan")["exr"]; }

// Names the reader maps onto CylindricalScan fields; the schema must list each of them.
constexpr const char* kRadius = "radius_mm";
constexpr const char* kRed = "R";
constexpr const char* kGreen = "G";
constexpr const char* kBlue = "B";
constexpr const char* kValid = "valid";
constexpr const char* kAttrFormat = "mm.format";
constexpr const char* kAttrVersion = "mm.version";
constexpr const char* kAttrMmPerH = "mm.mmPerHStep";
constexpr const char* kAttrRadPerPhi = "mm.radiansPerPhiStep";
constexpr const char* kAttrOrigin = "mm.axisOriginMm";
constexpr const char* kAttrSubject = "mm.subjectId";
constexpr const char* kAttrExpression = "mm.expressionLabel";

std::string PixelTypeName(Imf::PixelType type) {
  switch (type) {
    case Imf::UINT:
      return "UINT";
    case Imf::HALF:
      return "HALF";
    case Imf::FLOAT:
      return "FLOAT";
    default:
      return "an unknown pixel type";
  }
}

std::string Number(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  std::ostringstream ss;
  ss.precision(9);
  ss << v;
  return ss.str();
}

std::string Pixel(int row, int col) {
  return "pixel (row " + std::to_string(row) + ", column " + std::to_string(col) + ")";
}

std::string JoinOr(const nlohmann::json& list) {
  std::string s;
  for (const auto& v : list) s += (s.empty() ? "" : " or ") + (v.is_string() ? v.get<std::string>() : v.dump());
  return s;
}

bool ParseVersion(const std::string& text, int* major) {
  const auto dot = text.find('.');
  if (dot == std::string::npos || dot == 0 || dot + 1 == text.size() || dot > 6 || text.size() - dot > 7) return false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (i != dot && (text[i] < '0' || text[i] > '9')) return false;
  }
  *major = std::stoi(text.substr(0, dot));
  return true;
}

// Checks one float value against "finite", "min_exclusive" of a schema item.
void CheckFloatRule(double v, const nlohmann::json& spec, const std::string& source, const std::string& item) {
  if (spec.value("finite", false) && !std::isfinite(v)) throw FormatError(source, item, "a finite number", Number(v));
  if (spec.contains("min_exclusive") && !(v > spec["min_exclusive"].get<double>())) {
    throw FormatError(source, item, "a number > " + spec["min_exclusive"].dump(), Number(v));
  }
}

const nlohmann::json& AttributeSpec(const std::string& name) {
  for (const auto& spec : ExrSchema()["attributes"]) {
    if (spec["name"] == name) return spec;
  }
  throw std::logic_error("scan.schema.json lists no attribute " + name);
}

const nlohmann::json& ChannelSpec(const std::string& name) {
  for (const auto& spec : ExrSchema()["channels"]) {
    if (spec["name"] == name) return spec;
  }
  throw std::logic_error("scan.schema.json lists no channel " + name);
}

// Header checks: attributes first (so that another major version is reported as such), then the data
// window, then the channels.
void CheckHeader(const Imf::Header& header, const std::string& path) {
  for (const auto& spec : ExrSchema()["attributes"]) {
    const std::string name = spec["name"].get<std::string>();
    const std::string type = spec["type"].get<std::string>();
    const std::string item = "attribute " + name;
    const auto it = header.find(name);
    if (it == header.end()) {
      if (spec.value("required", true)) {
        throw FormatError(path, item, "a " + std::string(type == "version" ? "string" : type) + " attribute",
                          "nothing (missing)");
      }
      continue;
    }
    const Imf::Attribute& attr = it.attribute();
    if (type == "string" || type == "version") {
      const auto* s = dynamic_cast<const Imf::StringAttribute*>(&attr);
      if (s == nullptr) throw FormatError(path, item, "a string attribute", std::string("a ") + attr.typeName());
      const std::string value = s->value();
      if (spec.contains("allowed") &&
          std::find(spec["allowed"].begin(), spec["allowed"].end(), value) == spec["allowed"].end()) {
        throw FormatError(path, item, JoinOr(spec["allowed"]), "\"" + value + "\"");
      }
      if (type == "version") {
        const int supported = EmbeddedSchema("scan")["version"]["major"].get<int>();
        int major = 0;
        if (!ParseVersion(value, &major)) throw FormatError(path, item, "\"MAJOR.MINOR\"", "\"" + value + "\"");
        if (major != supported) {
          throw FormatError(path, item, "version " + std::to_string(supported) + ".x", "\"" + value + "\"");
        }
      }
    } else if (type == "float") {
      const auto* f = dynamic_cast<const Imf::FloatAttribute*>(&attr);
      if (f == nullptr) throw FormatError(path, item, "a float attribute", std::string("a ") + attr.typeName());
      CheckFloatRule(f->value(), spec, path, item);
    } else if (type == "v3f") {
      const auto* v = dynamic_cast<const Imf::V3fAttribute*>(&attr);
      if (v == nullptr) throw FormatError(path, item, "a v3f attribute", std::string("a ") + attr.typeName());
      for (int k = 0; k < 3; ++k) CheckFloatRule(v->value()[k], spec, path, item + "[" + std::to_string(k) + "]");
    } else {
      throw std::logic_error("scan.schema.json: unknown attribute type " + type);
    }
  }
  const Imath::Box2i& dw = header.dataWindow();
  const long long width = static_cast<long long>(dw.max.x) - dw.min.x + 1;
  const long long height = static_cast<long long>(dw.max.y) - dw.min.y + 1;
  const long long max_extent = ExrSchema()["max_extent"].get<long long>();
  if (width < 1 || height < 1 || width > max_extent || height > max_extent) {
    throw FormatError(path, "dataWindow", "1.." + std::to_string(max_extent) + " columns and rows",
                      std::to_string(width) + " x " + std::to_string(height));
  }
  for (const auto& spec : ExrSchema()["channels"]) {
    const std::string name = spec["name"].get<std::string>();
    const std::string item = "channel " + name;
    const Imf::Channel* channel = header.channels().findChannel(name);
    const std::string wanted = "a " + JoinOr(spec["pixel_type"]) + " channel";
    if (channel == nullptr) throw FormatError(path, item, wanted, "nothing (missing)");
    const std::string found = PixelTypeName(channel->type);
    bool ok = false;
    for (const auto& t : spec["pixel_type"]) ok = ok || t == found;
    if (!ok) throw FormatError(path, item, wanted, "a " + found + " channel");
    if (channel->xSampling != 1 || channel->ySampling != 1) {
      throw FormatError(path, item, "sampling 1 x 1 (one value per pixel)",
                        std::to_string(channel->xSampling) + " x " + std::to_string(channel->ySampling));
    }
  }
}

// Pixel value rules ("finite", "min_where_valid", "max_where_valid", "allowed") for the channels read.
void CheckPixels(const CylindricalScan& scan, const std::vector<std::uint32_t>* raw_valid, const std::string& source) {
  const std::size_t n = static_cast<std::size_t>(scan.height) * scan.width;
  const nlohmann::json& valid_spec = ChannelSpec(kValid);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t v = raw_valid != nullptr ? (*raw_valid)[i] : scan.valid[i];
    bool allowed = false;
    for (const auto& a : valid_spec["allowed"]) allowed = allowed || a.get<std::uint32_t>() == v;
    if (!allowed) {
      throw FormatError(source, std::string("channel ") + kValid + ", " + Pixel(i / scan.width, i % scan.width),
                        JoinOr(valid_spec["allowed"]), std::to_string(v));
    }
  }
  const std::pair<const char*, const std::vector<float>*> channels[] = {
      {kRadius, &scan.radius_mm}, {kRed, &scan.red}, {kGreen, &scan.green}, {kBlue, &scan.blue}};
  for (const auto& [name, values] : channels) {
    const nlohmann::json& spec = ChannelSpec(name);
    const bool finite = spec.value("finite", false);
    const double lo = spec.value("min_where_valid", -std::numeric_limits<double>::infinity());
    const double hi = spec.value("max_where_valid", std::numeric_limits<double>::infinity());
    for (std::size_t i = 0; i < n; ++i) {
      const float v = (*values)[i];
      const bool valid = scan.valid[i] != 0;
      // In a file every value must be finite; in memory only the valid ones matter (the writer stores 0).
      const bool check_finite = finite && (raw_valid != nullptr || valid);
      if ((check_finite && !std::isfinite(v)) || (valid && (v < lo || v > hi))) {
        std::string expected = check_finite ? "a finite value" : "a value";
        if (valid) expected += " in [" + Number(lo) + ", " + Number(hi) + "] (a valid pixel)";
        throw FormatError(source, std::string("channel ") + name + ", " + Pixel(i / scan.width, i % scan.width),
                          expected, Number(v));
      }
    }
  }
}

// Walks the header's attributes (name, type name, int32 size, value) before OpenEXR reads them: a hostile
// attribute size (1.69 GB in a small file) made OpenEXR allocate 748 MB before it rejected the file. Every
// size must fit in what is left of the file; only single-part scan-line images (what WriteScan writes) pass.
void CheckHeaderSizes(const std::string& path, std::size_t file_bytes) {
  std::ifstream in(path, std::ios::binary);
  unsigned char head[8] = {};
  in.read(reinterpret_cast<char*>(head), 8);
  static const unsigned char kMagic[4] = {0x76, 0x2f, 0x31, 0x01};
  if (in.gcount() != 8 || std::memcmp(head, kMagic, 4) != 0) {
    throw FormatError(path, "file signature", "an OpenEXR file (bytes 76 2f 31 01)", "other bytes");
  }
  const unsigned flags = head[5] | (head[6] << 8) | (head[7] << 16);  // version field's bits 8..31
  const bool long_names = (flags & 0x4) != 0;                         // bit 10
  if ((flags & ~0x4u) != 0 || head[4] != 2) {  // tiled (bit 9), deep (11), multi-part (12), other versions
    throw FormatError(
        path, "version field", "a single-part scan-line OpenEXR 2 image", "flags 0x" + [&] {
          std::ostringstream hex;
          hex << std::hex << (static_cast<unsigned>(head[4]) | (flags << 8));
          return hex.str();
        }());
  }
  const std::size_t max_name = long_names ? 255 : 31;
  std::size_t offset = 8;
  auto read_name = [&](const char* what) {
    std::string name;
    for (;;) {
      const int c = in.get();
      if (c == EOF) throw FormatError(path, "header", "a complete header", "the file ends inside an attribute");
      ++offset;
      if (c == 0) return name;
      if (name.size() == max_name) {
        throw FormatError(
            path, "header",
            std::string("an attribute ") + what + " of at most " + std::to_string(max_name) + " characters",
            "a longer one");
      }
      name.push_back(static_cast<char>(c));
    }
  };
  for (int attributes = 0;; ++attributes) {
    const std::string name = read_name("name");
    if (name.empty()) return;  // the header's end
    if (attributes == 1000) throw FormatError(path, "header", "at most 1000 attributes", "more");
    read_name("type name");
    unsigned char size_bytes[4] = {};
    in.read(reinterpret_cast<char*>(size_bytes), 4);
    if (in.gcount() != 4) throw FormatError(path, "attribute " + name, "a size", "the end of the file");
    offset += 4;
    const std::int32_t size = static_cast<std::int32_t>(
        static_cast<std::uint32_t>(size_bytes[0]) | (static_cast<std::uint32_t>(size_bytes[1]) << 8) |
        (static_cast<std::uint32_t>(size_bytes[2]) << 16) | (static_cast<std::uint32_t>(size_bytes[3]) << 24));
    if (size < 0 || static_cast<std::size_t>(size) > file_bytes - offset) {
      throw FormatError(path, "attribute " + name,
                        "a size within the file (at most " + std::to_string(file_bytes - offset) + " bytes)",
                        std::to_string(size) + " bytes");
    }
    if (name == "dataWindow" && size == 16) {
      // OpenEXR sizes its line buffers from the data window when the file is opened (943 MB for a hostile
      // window): the schema's extent is checked first.
      unsigned char box[16] = {};
      in.read(reinterpret_cast<char*>(box), 16);
      if (in.gcount() != 16) throw FormatError(path, "attribute dataWindow", "16 bytes", "the end of the file");
      std::int64_t v[4];
      for (int k = 0; k < 4; ++k) {
        v[k] = static_cast<std::int32_t>(
            static_cast<std::uint32_t>(box[4 * k]) | (static_cast<std::uint32_t>(box[4 * k + 1]) << 8) |
            (static_cast<std::uint32_t>(box[4 * k + 2]) << 16) | (static_cast<std::uint32_t>(box[4 * k + 3]) << 24));
      }
      const std::int64_t width = v[2] - v[0] + 1, height = v[3] - v[1] + 1;
      const std::int64_t max_extent = ExrSchema()["max_extent"].get<std::int64_t>();
      if (width < 1 || height < 1 || width > max_extent || height > max_extent) {
        throw FormatError(path, "dataWindow", "1.." + std::to_string(max_extent) + " columns and rows",
                          std::to_string(width) + " x " + std::to_string(height));
      }
    } else {
      in.seekg(size, std::ios::cur);
    }
    offset += static_cast<std::size_t>(size);
  }
}

CylindricalScan Read(const std::string& path) {
  const std::size_t file_bytes = CheckReadableFile(path);
  CheckHeaderSizes(path, file_bytes);
  CylindricalScan scan;
  std::vector<std::uint32_t> raw_valid;
  std::string stage = "header";  // names the item when OpenEXR throws
  try {
    Imf::InputFile file(path.c_str());
    const Imf::Header& header = file.header();
    CheckHeader(header, path);
    if (!file.isComplete()) {
      throw FormatError(path, "pixels", "a complete file (all scan lines present)", "missing scan lines (truncated?)");
    }
    const Imath::Box2i dw = header.dataWindow();
    scan.Resize(dw.max.y - dw.min.y + 1, dw.max.x - dw.min.x + 1);
    raw_valid.assign(scan.radius_mm.size(), 0);
    // Slices are addressed relative to the data window's origin (OpenEXR takes base + x*xs + y*ys).
    const std::size_t xs = sizeof(float), ys = sizeof(float) * scan.width;
    const std::ptrdiff_t origin =
        static_cast<std::ptrdiff_t>(dw.min.x) + static_cast<std::ptrdiff_t>(dw.min.y) * scan.width;
    auto base = [&](auto* data) { return reinterpret_cast<char*>(data - origin); };
    Imf::FrameBuffer fb;
    fb.insert(kRadius, Imf::Slice(Imf::FLOAT, base(scan.radius_mm.data()), xs, ys));
    fb.insert(kRed, Imf::Slice(Imf::FLOAT, base(scan.red.data()), xs, ys));
    fb.insert(kGreen, Imf::Slice(Imf::FLOAT, base(scan.green.data()), xs, ys));
    fb.insert(kBlue, Imf::Slice(Imf::FLOAT, base(scan.blue.data()), xs, ys));
    fb.insert(kValid,
              Imf::Slice(Imf::UINT, base(raw_valid.data()), sizeof(std::uint32_t), sizeof(std::uint32_t) * scan.width));
    file.setFrameBuffer(fb);
    stage = "pixel data";
    file.readPixels(dw.min.y, dw.max.y);
    scan.mm_per_h_step = header.typedAttribute<Imf::FloatAttribute>(kAttrMmPerH).value();
    scan.radians_per_phi_step = header.typedAttribute<Imf::FloatAttribute>(kAttrRadPerPhi).value();
    const Imath::V3f origin_mm = header.typedAttribute<Imf::V3fAttribute>(kAttrOrigin).value();
    scan.axis_origin_mm = Eigen::Vector3f(origin_mm.x, origin_mm.y, origin_mm.z);
    scan.subject_id = header.typedAttribute<Imf::StringAttribute>(kAttrSubject).value();
    scan.expression_label = header.typedAttribute<Imf::StringAttribute>(kAttrExpression).value();
  } catch (const FormatError&) {
    throw;
  } catch (const std::bad_alloc&) {
    throw FormatError(path, stage, "an OpenEXR file of plausible size", "a header asking for too much memory");
  } catch (const std::exception& e) {  // Iex::BaseExc derives from std::exception
    throw FormatError(path, stage, "a complete, readable OpenEXR file", std::string("damage: ") + e.what());
  }
  for (std::size_t i = 0; i < raw_valid.size(); ++i) scan.valid[i] = raw_valid[i] != 0 ? 1 : 0;
  CheckPixels(scan, &raw_valid, path);
  for (std::size_t i = 0; i < raw_valid.size(); ++i) {
    if (scan.valid[i] == 0) scan.radius_mm[i] = scan.red[i] = scan.green[i] = scan.blue[i] = 0;
  }
  return scan;
}

Imf::Compression CompressionFromSchema() {
  static const std::map<std::string, Imf::Compression> kByName = {{"NONE", Imf::NO_COMPRESSION},
                                                                  {"ZIP", Imf::ZIP_COMPRESSION},
                                                                  {"ZIPS", Imf::ZIPS_COMPRESSION},
                                                                  {"PIZ", Imf::PIZ_COMPRESSION}};
  return kByName.at(ExrSchema()["compression"].get<std::string>());
}

}  // namespace

void CylindricalScan::Resize(int rows, int cols) {
  height = rows;
  width = cols;
  const std::size_t n = rows > 0 && cols > 0 ? static_cast<std::size_t>(rows) * cols : 0;
  radius_mm.assign(n, 0.0f);
  red.assign(n, 0.0f);
  green.assign(n, 0.0f);
  blue.assign(n, 0.0f);
  valid.assign(n, 0);
}

CylindricalScan ReadScan(const std::string& path) { return Read(path); }

void ValidateScan(const std::string& path) { (void)Read(path); }

void ValidateScan(const CylindricalScan& scan, const std::string& source) {
  const long long max_extent = ExrSchema()["max_extent"].get<long long>();
  if (scan.height < 1 || scan.width < 1 || scan.height > max_extent || scan.width > max_extent) {
    throw FormatError(source, "height x width", "1.." + std::to_string(max_extent) + " rows and columns",
                      std::to_string(scan.height) + " x " + std::to_string(scan.width));
  }
  const std::size_t n = static_cast<std::size_t>(scan.height) * scan.width;
  const std::pair<const char*, std::size_t> sizes[] = {{"radius_mm", scan.radius_mm.size()},
                                                       {"red", scan.red.size()},
                                                       {"green", scan.green.size()},
                                                       {"blue", scan.blue.size()},
                                                       {"valid", scan.valid.size()}};
  for (const auto& [name, size] : sizes) {
    if (size != n) {
      throw FormatError(source, name, std::to_string(n) + " values (height*width)", std::to_string(size));
    }
  }
  CheckFloatRule(scan.mm_per_h_step, AttributeSpec(kAttrMmPerH), source, "mm_per_h_step");
  CheckFloatRule(scan.radians_per_phi_step, AttributeSpec(kAttrRadPerPhi), source, "radians_per_phi_step");
  for (int k = 0; k < 3; ++k) {
    CheckFloatRule(scan.axis_origin_mm[k], AttributeSpec(kAttrOrigin), source,
                   "axis_origin_mm[" + std::to_string(k) + "]");
  }
  CheckPixels(scan, nullptr, source);
}

void WriteScan(const CylindricalScan& scan, const std::string& path) {
  ValidateScan(scan, path);
  const std::size_t n = static_cast<std::size_t>(scan.height) * scan.width;
  // Undefined values at invalid pixels are stored as 0 (keeps files deterministic and compressible).
  std::vector<float> radius(n), red(n), green(n), blue(n);
  std::vector<std::uint32_t> valid(n);
  for (std::size_t i = 0; i < n; ++i) {
    const bool v = scan.valid[i] != 0;
    valid[i] = v ? 1 : 0;
    radius[i] = v ? scan.radius_mm[i] : 0.0f;
    red[i] = v ? scan.red[i] : 0.0f;
    green[i] = v ? scan.green[i] : 0.0f;
    blue[i] = v ? scan.blue[i] : 0.0f;
  }
  AtomicFile out(path);
  try {
    Imf::Header header(scan.width, scan.height);
    header.compression() = CompressionFromSchema();
    for (const char* name : {kRadius, kRed, kGreen, kBlue}) header.channels().insert(name, Imf::Channel(Imf::FLOAT));
    header.channels().insert(kValid, Imf::Channel(Imf::UINT));
    header.insert(kAttrFormat, Imf::StringAttribute(kScanFormat));
    header.insert(kAttrVersion, Imf::StringAttribute(std::to_string(kScanMajor) + "." + std::to_string(kScanMinor)));
    header.insert(kAttrMmPerH, Imf::FloatAttribute(scan.mm_per_h_step));
    header.insert(kAttrRadPerPhi, Imf::FloatAttribute(scan.radians_per_phi_step));
    header.insert(kAttrOrigin, Imf::V3fAttribute(Imath::V3f(scan.axis_origin_mm.x(), scan.axis_origin_mm.y(),
                                                            scan.axis_origin_mm.z())));
    header.insert(kAttrSubject, Imf::StringAttribute(scan.subject_id));
    header.insert(kAttrExpression, Imf::StringAttribute(scan.expression_label));
    // Every attribute the schema requires must be written (a schema change without a writer change fails).
    for (const auto& spec : ExrSchema()["attributes"]) {
      if (header.find(spec["name"].get<std::string>()) == header.end()) {
        throw std::logic_error("WriteScan does not write the attribute " + spec["name"].get<std::string>());
      }
    }
    const std::size_t xs = sizeof(float), ys = sizeof(float) * scan.width;
    Imf::FrameBuffer fb;
    fb.insert(kRadius, Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(radius.data()), xs, ys));
    fb.insert(kRed, Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(red.data()), xs, ys));
    fb.insert(kGreen, Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(green.data()), xs, ys));
    fb.insert(kBlue, Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(blue.data()), xs, ys));
    fb.insert(kValid, Imf::Slice(Imf::UINT, reinterpret_cast<char*>(valid.data()), sizeof(std::uint32_t),
                                 sizeof(std::uint32_t) * scan.width));
    Imf::OutputFile file(out.temp_path().c_str(), header);
    file.setFrameBuffer(fb);
    file.writePixels(scan.height);
  } catch (const std::logic_error&) {
    throw;
  } catch (const std::exception& e) {
    throw FormatError(path, "output", "a written OpenEXR file", e.what());
  }
  // The OutputFile is closed (line offset table written) before the rename.
  out.Commit();
}

nlohmann::json SummarizeScan(const CylindricalScan& scan) {
  nlohmann::json j;
  j["format"] = kScanFormat;
  j["height"] = scan.height;
  j["width"] = scan.width;
  j["subject_id"] = scan.subject_id;
  j["expression_label"] = scan.expression_label;
  j["mm_per_h_step"] = scan.mm_per_h_step;
  j["radians_per_phi_step"] = scan.radians_per_phi_step;
  j["axis_origin_mm"] = {scan.axis_origin_mm.x(), scan.axis_origin_mm.y(), scan.axis_origin_mm.z()};
  std::size_t count = 0;
  double r_min = std::numeric_limits<double>::infinity(), r_max = -r_min;
  double rgb[3] = {0, 0, 0};
  for (std::size_t i = 0; i < scan.valid.size(); ++i) {
    if (scan.valid[i] == 0) continue;
    ++count;
    r_min = std::min<double>(r_min, scan.radius_mm[i]);
    r_max = std::max<double>(r_max, scan.radius_mm[i]);
    rgb[0] += scan.red[i];
    rgb[1] += scan.green[i];
    rgb[2] += scan.blue[i];
  }
  j["valid_pixels"] = count;
  j["valid_fraction"] = scan.valid.empty() ? 0.0 : static_cast<double>(count) / scan.valid.size();
  if (count > 0) {
    j["radius_mm_min"] = r_min;
    j["radius_mm_max"] = r_max;
    j["mean_rgb"] = {rgb[0] / count, rgb[1] / count, rgb[2] / count};
  }
  return j;
}

}  // namespace mm
