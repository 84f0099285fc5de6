#include "formats/schema.h"

#include <cmath>
#include <cstdio>

#include "formats/atomic_file.h"
#include "formats/error.h"

namespace mm {

// Defined in the generated file embedded_schemas.cc (see formats/CMakeLists.txt).
const std::map<std::string, std::string>& EmbeddedSchemaTexts();

const nlohmann::json& EmbeddedSchema(const std::string& name) {
  static const std::map<std::string, nlohmann::json> parsed = [] {
    std::map<std::string, nlohmann::json> out;
    for (const auto& [key, text] : EmbeddedSchemaTexts()) out[key] = nlohmann::json::parse(text);
    return out;
  }();
  return parsed.at(name);
}

std::vector<std::string> EmbeddedSchemaNames() {
  std::vector<std::string> names;
  for (const auto& entry : EmbeddedSchemaTexts()) names.push_back(entry.first);
  return names;
}

namespace {

std::string Describe(const nlohmann::json& j) {
  if (j.is_string()) return j.get<std::string>();
  if (j.is_array()) {
    std::string s;
    for (size_t i = 0; i < j.size(); ++i) s += (i ? " or " : "") + Describe(j[i]);
    return s;
  }
  return j.dump();
}

std::string DescribeShape(const nlohmann::json& shape) {
  if (shape.empty()) return "scalar";
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + Describe(shape[i]);
  return s + "]";
}

bool DTypeMatches(const std::string& wanted, h5::DType found) {
  using h5::DType;
  if (wanted == "integer") {
    return found == DType::kInt8 || found == DType::kUInt8 || found == DType::kInt16 || found == DType::kUInt16 ||
           found == DType::kInt32 || found == DType::kUInt32 || found == DType::kInt64 || found == DType::kUInt64;
  }
  if (wanted == "number") return found != DType::kString && found != DType::kOther;
  return wanted == h5::DTypeName(found);
}

bool AnyDTypeMatches(const nlohmann::json& dtype, h5::DType found) {
  if (dtype.is_string()) return DTypeMatches(dtype.get<std::string>(), found);
  for (const auto& d : dtype) {
    if (DTypeMatches(d.get<std::string>(), found)) return true;
  }
  return false;
}

// Tries each alternative shape; binds symbols only from the one that matches.
bool ShapeMatches(const nlohmann::json& alternatives, const h5::DatasetInfo& info, SchemaDims* dims) {
  for (const auto& shape : alternatives) {
    const bool want_scalar = shape.empty();
    if (want_scalar != info.scalar) continue;
    if (shape.size() != info.dims.size()) continue;
    SchemaDims trial = *dims;
    bool ok = true;
    for (size_t i = 0; i < shape.size() && ok; ++i) ok = MatchExtent(shape[i], info.dims[i], &trial);
    if (ok) {
      *dims = trial;
      return true;
    }
  }
  return false;
}

std::string DescribeAlternatives(const nlohmann::json& alternatives, const SchemaDims& dims) {
  std::string s;
  for (size_t i = 0; i < alternatives.size(); ++i) {
    s += (i ? " or " : "") + DescribeShape(alternatives[i]);
  }
  std::string bound;
  for (const auto& [k, v] : dims) bound += (bound.empty() ? "" : ", ") + k + "=" + std::to_string(v);
  if (!bound.empty()) s += " (with " + bound + ")";
  return s;
}

void CheckValues(const h5::File& file, const std::string& path, const nlohmann::json& node) {
  const bool finite = node.value("finite", false);
  const bool has_min = node.contains("min");
  const bool has_max = node.contains("max");
  if (!finite && !has_min && !has_max) return;
  const std::vector<double> values = file.ReadFloat64(path);
  const double lo = has_min ? node["min"].get<double>() : -INFINITY;
  const double hi = has_max ? node["max"].get<double>() : INFINITY;
  for (size_t i = 0; i < values.size(); ++i) {
    const double v = values[i];
    if (finite && !std::isfinite(v)) {
      file.Fail(path + "[" + std::to_string(i) + "]", "a finite number", std::to_string(v));
    }
    if (v < lo || v > hi) {
      file.Fail(path + "[" + std::to_string(i) + "]",
                "a value in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]", std::to_string(v));
    }
  }
}

void CheckAttributes(const h5::File& file, const std::string& path, const nlohmann::json& node) {
  if (!node.contains("attributes")) return;
  for (const auto& attr : node["attributes"]) {
    const std::string name = attr.at("name").get<std::string>();
    const std::string item = path + "@" + name;
    if (!file.HasAttribute(path, name)) {
      if (attr.value("required", true)) file.Fail(item, "an attribute", "nothing (missing)");
      continue;
    }
    const h5::DatasetInfo info = file.AttributeInfo(path, name);
    if (attr.contains("dtype") && !AnyDTypeMatches(attr["dtype"], info.dtype)) {
      file.Fail(item, Describe(attr["dtype"]), h5::DTypeName(info.dtype));
    }
    if (attr.contains("enum")) {
      const std::string value = file.ReadStringAttribute(path, name);
      bool ok = false;
      for (const auto& e : attr["enum"]) ok = ok || e.get<std::string>() == value;
      if (!ok) file.Fail(item, Describe(attr["enum"]), "\"" + value + "\"");
    }
  }
}

}  // namespace

bool MatchExtent(const nlohmann::json& expected, std::int64_t found, SchemaDims* dims) {
  if (expected.is_number_integer()) return expected.get<std::int64_t>() == found;
  const std::string e = expected.get<std::string>();
  if (e == "*") return true;
  std::int64_t factor = 1;
  std::string symbol = e;
  const auto star = e.find('*');
  if (star != std::string::npos) {
    factor = std::stoll(e.substr(0, star));
    symbol = e.substr(star + 1);
  }
  if (factor <= 0 || found % factor != 0) return false;
  const std::int64_t value = found / factor;
  const auto it = dims->find(symbol);
  if (it == dims->end()) {
    (*dims)[symbol] = value;
    return true;
  }
  return it->second == value;
}

void CheckHdf5AgainstSchema(const h5::File& file, const nlohmann::json& nodes, SchemaDims* dims,
                            const SchemaCheckOptions& options) {
  for (const auto& node : nodes) {
    const std::string path = options.path_prefix + node.at("path").get<std::string>();
    const std::string kind = node.value("kind", "dataset");
    bool required = node.value("required", true);
    if (node.contains("required_if")) {
      required = file.Exists(options.path_prefix + node["required_if"].get<std::string>());
    }
    if (node.contains("unless") && file.Exists(options.path_prefix + node["unless"].get<std::string>())) {
      required = false;
    }
    if (!file.Exists(path)) {
      if (required) {
        file.Fail(
            path,
            "a " + kind + (node.contains("description") ? " (" + node["description"].get<std::string>() + ")" : ""),
            "nothing (missing)");
      }
      continue;
    }
    if (kind == "group") {
      if (!file.IsGroup(path)) file.Fail(path, "a group", "a dataset");
      CheckAttributes(file, path, node);
      continue;
    }
    if (!file.IsDataset(path)) file.Fail(path, "a dataset", "a group");
    const h5::DatasetInfo info = file.Info(path);
    if (node.contains("dtype") && !AnyDTypeMatches(node["dtype"], info.dtype)) {
      file.Fail(path, "dtype " + Describe(node["dtype"]), h5::DTypeName(info.dtype));
    }
    if (node.contains("shape") && !ShapeMatches(node["shape"], info, dims)) {
      file.Fail(path, "shape " + DescribeAlternatives(node["shape"], *dims), info.ShapeString());
    }
    if (node.contains("enum")) {
      const std::string value = file.ReadString(path);
      bool ok = false;
      for (const auto& e : node["enum"]) ok = ok || e.get<std::string>() == value;
      if (!ok) file.Fail(path, Describe(node["enum"]), "\"" + value + "\"");
    }
    CheckAttributes(file, path, node);
    if (options.check_values) CheckValues(file, path, node);
  }
}

namespace {

std::string ShortNumber(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.9g", v);
  return buffer;
}

}  // namespace

void CheckFormatAndMajorVersion(const h5::File& file, const std::string& format, const std::string& description,
                                int supported_major, const std::map<std::string, std::string>& other_formats) {
  const std::string format_path = "/format";
  const std::string wanted = "\"" + format + "\" " + description;
  if (!file.IsDataset(format_path)) {
    file.Fail(format_path, "a string dataset " + wanted, file.Exists(format_path) ? "a group" : "nothing (missing)");
  }
  if (file.Info(format_path).dtype != h5::DType::kString) {
    file.Fail(format_path, "a string", h5::DTypeName(file.Info(format_path).dtype));
  }
  const std::string found = file.ReadString(format_path);
  if (found != format) {
    const auto hint = other_formats.find(found);
    file.Fail(format_path, wanted, QuotedExcerpt(found, 80) + (hint == other_formats.end() ? "" : hint->second));
  }
  const std::string major_path = "/version/majorVersion";
  if (!file.IsDataset(major_path)) file.Fail(major_path, "an integer dataset", "nothing (missing)");
  const std::int64_t major = file.ReadIntScalar(major_path);
  if (major != supported_major) {
    file.Fail(major_path,
              format + " major version " + std::to_string(supported_major) +
                  (major > supported_major ? " (the file is newer than this toolkit)" : ""),
              std::to_string(major));
  }
}

void CheckExtraSchemaRules(const h5::File& file, const nlohmann::json& nodes) {
  for (const auto& node : nodes) {
    const std::string path = node["path"].get<std::string>();
    if (!file.IsDataset(path)) continue;
    if (node.contains("hex_length")) {
      const std::string value = file.ReadString(path);
      const std::size_t n = node["hex_length"].get<std::size_t>();
      bool ok = value.size() == n;
      for (char c : value) ok = ok && ((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'));
      if (!ok) file.Fail(path, std::to_string(n) + " lowercase hex digits", QuotedExcerpt(value, 80));
    }
    if (node.contains("unit_norm")) {
      const std::vector<double> v = file.ReadFloat64(path);
      double sq = 0;
      for (double x : v) sq += x * x;
      const double tolerance = node["unit_norm"].get<double>();
      if (!(std::abs(std::sqrt(sq) - 1) <= tolerance)) {
        file.Fail(path, "a unit vector (|v| = 1 +- " + ShortNumber(tolerance) + ")",
                  "|v| = " + ShortNumber(std::sqrt(sq)));
      }
    }
    if (node.contains("min_exclusive")) {
      const double lo = node["min_exclusive"].get<double>();
      const std::vector<double> v = file.ReadFloat64(path);
      for (double x : v) {
        if (!(x > lo)) file.Fail(path, "a value > " + ShortNumber(lo), ShortNumber(x));
      }
    }
    if (node.contains("codes")) {
      const nlohmann::json& names = node["codes"];
      std::string expected = "a code ";
      for (std::size_t c = 0; c < names.size(); ++c) {
        expected += (c == 0                  ? ""
                     : c + 1 == names.size() ? " or "
                                             : ", ") +
                    std::to_string(c) + " (" + names[c].get<std::string>() + ")";
      }
      const std::vector<std::int64_t> v = file.ReadInt64(path);
      for (std::size_t i = 0; i < v.size(); ++i) {
        if (v[i] < 0 || v[i] >= static_cast<std::int64_t>(names.size())) {
          file.Fail(path + "[" + std::to_string(i) + "]", expected, std::to_string(v[i]));
        }
      }
    }
  }
}

void CommitCheckedHdf5(AtomicFile& out, const std::function<void(const h5::File&)>& check) {
  try {
    const h5::File written = h5::File::OpenRead(out.temp_path());
    check(written);
  } catch (const FormatError& e) {
    throw FormatError(out.target_path(), e.item(), e.expected(), e.found());
  }
  out.Commit();
}

}  // namespace mm
