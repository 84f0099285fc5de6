#include "formats/ground_truth.h"

#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <type_traits>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/schema.h"

namespace mm {

namespace {
const nlohmann::json& Schema() { return EmbeddedSchema("ground-truth"); }

// The arrays in file order with their element sizes (from the schema).
struct ArrayLayout {
  std::string name;
  std::size_t bytes_per_pixel;
};
std::vector<ArrayLayout> Arrays() {
  std::vector<ArrayLayout> out;
  for (const auto& a : Schema().at("arrays")) {
    out.push_back({a.at("name").get<std::string>(), a.at("bytes_per_pixel").get<std::size_t>()});
  }
  return out;
}

// The bytes of one array (const or not).
template <typename Truth>
auto ArrayData(Truth* t, const std::string& name) {
  using Byte = std::conditional_t<std::is_const_v<Truth>, const char, char>;
  if (name == "part") return reinterpret_cast<Byte*>(t->part.data());
  if (name == "u") return reinterpret_cast<Byte*>(t->u.data());
  if (name == "v") return reinterpret_cast<Byte*>(t->v.data());
  if (name == "radius_mm") return reinterpret_cast<Byte*>(t->radius_mm.data());
  throw std::logic_error("ground-truth schema names an unknown array " + name);
}
}  // namespace

bool HasGroundTruthMagic(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char head[4] = {};
  in.read(head, 4);
  return in.gcount() == 4 && std::memcmp(head, Schema().at("magic").get<std::string>().data(), 4) == 0;
}

ScanGroundTruth ReadGroundTruth(const std::string& path) {
  const std::string bytes = ReadFileBytes(path);
  const nlohmann::json& schema = Schema();
  const std::size_t header_bytes = schema.at("header_bytes").get<std::size_t>();
  if (bytes.size() < header_bytes) {
    throw FormatError(path, "header", std::to_string(header_bytes) + " bytes", std::to_string(bytes.size()) + " bytes");
  }
  const std::string magic = schema.at("magic").get<std::string>();
  if (bytes.compare(0, magic.size(), magic) != 0) {
    throw FormatError(path, "magic", "\"" + magic + "\" (" + std::string(kGroundTruthFormat) + ")", "other bytes");
  }
  std::map<std::string, std::int64_t> header;
  for (const auto& field : schema.at("header")) {
    const std::string name = field.at("name").get<std::string>();
    const std::string type = field.at("type").get<std::string>();
    const std::size_t offset = field.at("offset").get<std::size_t>();
    if (type == "uint32") {
      std::uint32_t v;
      std::memcpy(&v, bytes.data() + offset, 4);
      header[name] = v;
    } else if (type == "int32") {
      std::int32_t v;
      std::memcpy(&v, bytes.data() + offset, 4);
      header[name] = v;
    } else {
      continue;  // the magic
    }
    if (field.value("equals_major", false) && header[name] != kGroundTruthMajor) {
      throw FormatError(path, name,
                        "major version " + std::to_string(kGroundTruthMajor) +
                            (header[name] > kGroundTruthMajor ? " (the file is newer than this toolkit)" : ""),
                        std::to_string(header[name]));
    }
    if ((field.contains("min") && header[name] < field["min"].get<std::int64_t>()) ||
        (field.contains("max") && header[name] > field["max"].get<std::int64_t>())) {
      throw FormatError(path, name, "a value in " + field["min"].dump() + ".." + field["max"].dump(),
                        std::to_string(header[name]));
    }
  }
  ScanGroundTruth t;
  t.height = static_cast<int>(header.at("height"));
  t.width = static_cast<int>(header.at("width"));
  const std::size_t n = static_cast<std::size_t>(t.height) * t.width;
  std::size_t expected = header_bytes;
  for (const ArrayLayout& a : Arrays()) expected += a.bytes_per_pixel * n;
  if (bytes.size() != expected) {
    throw FormatError(
        path, "file size",
        std::to_string(expected) + " bytes for " + std::to_string(t.height) + " x " + std::to_string(t.width),
        std::to_string(bytes.size()) + " bytes");
  }
  t.part.resize(n);
  t.u.resize(n);
  t.v.resize(n);
  t.radius_mm.resize(n);
  std::size_t offset = header_bytes;
  for (const ArrayLayout& a : Arrays()) {
    std::memcpy(ArrayData(&t, a.name), bytes.data() + offset, a.bytes_per_pixel * n);
    offset += a.bytes_per_pixel * n;
  }
  // Value rules of the schema.
  for (const auto& a : Schema().at("arrays")) {
    const std::string name = a.at("name").get<std::string>();
    const bool finite = a.value("finite", false);
    const double lo = a.contains("min") ? a["min"].get<double>() : -INFINITY;
    const double hi = a.contains("max") ? a["max"].get<double>() : INFINITY;
    for (std::size_t k = 0; k < n; ++k) {
      const double value = name == "part" ? t.part[k] : name == "u" ? t.u[k] : name == "v" ? t.v[k] : t.radius_mm[k];
      if ((finite && !std::isfinite(value)) || value < lo || value > hi) {
        throw FormatError(path, name + "[" + std::to_string(k) + "]",
                          std::string(finite ? "a finite value" : "a value") + " in [" + std::to_string(lo) + ", " +
                              std::to_string(hi) + "]",
                          std::to_string(value));
      }
    }
  }
  return t;
}

void WriteGroundTruth(const ScanGroundTruth& truth, const std::string& path) {
  const std::size_t n = static_cast<std::size_t>(truth.height) * truth.width;
  if (truth.height < 1 || truth.width < 1 || truth.part.size() != n || truth.u.size() != n || truth.v.size() != n ||
      truth.radius_mm.size() != n) {
    throw FormatError(path, "channels", "part, u, v, radius_mm of height x width each",
                      "sizes that differ from " + std::to_string(truth.height) + " x " + std::to_string(truth.width));
  }
  std::string bytes = Schema().at("magic").get<std::string>();
  const std::uint32_t version = kGroundTruthMajor;
  const std::int32_t h = truth.height, w = truth.width;
  bytes.append(reinterpret_cast<const char*>(&version), 4);
  bytes.append(reinterpret_cast<const char*>(&h), 4);
  bytes.append(reinterpret_cast<const char*>(&w), 4);
  for (const ArrayLayout& a : Arrays()) bytes.append(ArrayData(&truth, a.name), a.bytes_per_pixel * n);
  WriteFileAtomically(path, bytes);
}

nlohmann::json SummarizeGroundTruth(const ScanGroundTruth& truth) {
  nlohmann::json j;
  j["format"] = kGroundTruthFormat;
  j["height"] = truth.height;
  j["width"] = truth.width;
  static const char* kParts[] = {"none",      "skin",        "mouth_interior", "eye_left",
                                 "eye_right", "teeth_upper", "teeth_lower"};
  nlohmann::json parts = nlohmann::json::object();
  for (std::uint8_t p : truth.part)
    parts[kParts[std::min<int>(p, 6)]] = parts.value(kParts[std::min<int>(p, 6)], 0) + 1;
  j["pixels_per_part"] = parts;
  return j;
}

const char* SurfacePartName(SurfacePart part) {
  switch (part) {
    case SurfacePart::kNone:
      return "none";
    case SurfacePart::kSkin:
      return "skin";
    case SurfacePart::kMouthInterior:
      return "mouth_interior";
    case SurfacePart::kEyeLeft:
      return "eye_left";
    case SurfacePart::kEyeRight:
      return "eye_right";
    case SurfacePart::kTeethUpper:
      return "teeth_upper";
    case SurfacePart::kTeethLower:
      return "teeth_lower";
  }
  return "unknown";
}

}  // namespace mm
