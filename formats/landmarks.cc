#include "formats/landmarks.h"

#include <charconv>
#include <cmath>
#include <map>
#include <sstream>
#include <stdexcept>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/schema.h"

namespace mm {

namespace {

const nlohmann::json& Schema() { return EmbeddedSchema("landmarks"); }

std::string Trim(const std::string& s) {
  const auto first = s.find_first_not_of(" \t\r\n");
  if (first == std::string::npos) return "";
  const auto last = s.find_last_not_of(" \t\r\n");
  return s.substr(first, last - first + 1);
}

std::string FormatNumber(double value) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value + 0.0);  // + 0.0: no "-0"
  return std::string(buffer, result.ptr);
}

bool ParseNumber(const std::string& word, double* value) {
  const auto result = std::from_chars(word.data(), word.data() + word.size(), *value);
  return !word.empty() && result.ec == std::errc() && result.ptr == word.data() + word.size();
}

bool ParseInteger(const std::string& word, long long* value) {
  const auto result = std::from_chars(word.data(), word.data() + word.size(), *value);
  return !word.empty() && result.ec == std::errc() && result.ptr == word.data() + word.size();
}

std::string AllowedList(const nlohmann::json& allowed) {
  std::string s;
  for (const auto& a : allowed) s += (s.empty() ? "" : " or ") + a.dump();
  return s;
}

bool IsAllowed(const nlohmann::json& allowed, const nlohmann::json& value) {
  for (const auto& a : allowed) {
    if (a == value) return true;
  }
  return false;
}

// ------------------------------------------------------------------------------------------------ JSON

std::string DescribeJson(const nlohmann::json& v) {
  if (v.is_null()) return "null";
  if (v.is_boolean()) return v.get<bool>() ? "true" : "false";
  if (v.is_string()) return "the string " + QuotedExcerpt(v.get<std::string>());
  if (v.is_number_float() && !std::isfinite(v.get<double>())) return "the number " + FormatNumber(v.get<double>());
  if (v.is_number()) return "the number " + v.dump();
  if (v.is_array()) return "an array of " + std::to_string(v.size());
  return "an object";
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

// Checks one value against a key description of the schema ("type", "allowed", "min", "max", "finite",
// "min_items", "max_items").
void CheckValue(const nlohmann::json& value, const nlohmann::json& spec, const std::string& item,
                const std::string& source) {
  const std::string type = spec.at("type").get<std::string>();
  if (type == "string" && !value.is_string()) throw FormatError(source, item, "a string", DescribeJson(value));
  if (type == "array" && !value.is_array()) throw FormatError(source, item, "an array", DescribeJson(value));
  if (type == "integer" && !value.is_number_integer()) {
    throw FormatError(source, item, "an integer", DescribeJson(value));
  }
  if (type == "number" && !value.is_number()) throw FormatError(source, item, "a number", DescribeJson(value));
  if (type == "version") {
    const int supported = Schema()["version"]["major"].get<int>();
    int major = 0;
    if (!value.is_string() || !ParseVersion(value.get<std::string>(), &major)) {
      throw FormatError(source, item, "a version string \"MAJOR.MINOR\"", DescribeJson(value));
    }
    if (major != supported) {
      throw FormatError(source, item, "version " + std::to_string(supported) + ".x", value.get<std::string>());
    }
  }
  if (spec.value("finite", false) && value.is_number() && !std::isfinite(value.get<double>())) {
    throw FormatError(source, item, "a finite number", DescribeJson(value));
  }
  if (spec.contains("allowed") && !IsAllowed(spec["allowed"], value)) {
    throw FormatError(source, item, AllowedList(spec["allowed"]), DescribeJson(value));
  }
  if (value.is_number() && spec.contains("min") && value.get<double>() < spec["min"].get<double>()) {
    throw FormatError(source, item, "at least " + spec["min"].dump(), value.dump());
  }
  if (value.is_number() && spec.contains("max") && value.get<double>() > spec["max"].get<double>()) {
    throw FormatError(source, item, "at most " + spec["max"].dump(), value.dump());
  }
  if (value.is_array()) {
    if (spec.contains("min_items") && value.size() < spec["min_items"].get<std::size_t>()) {
      throw FormatError(source, item, "at least " + spec["min_items"].dump() + " items", std::to_string(value.size()));
    }
    if (spec.contains("max_items") && value.size() > spec["max_items"].get<std::size_t>()) {
      throw FormatError(source, item, "at most " + spec["max_items"].dump() + " items", std::to_string(value.size()));
    }
  }
}

void CheckObject(const nlohmann::json& object, const nlohmann::json& key_specs, const std::string& prefix,
                 const std::string& source) {
  for (const auto& spec : key_specs) {
    const std::string name = spec.at("name").get<std::string>();
    const std::string item = prefix + name;
    if (!object.contains(name)) {
      if (spec.value("required", true)) {
        throw FormatError(source, item, "a key of type " + spec["type"].get<std::string>(), "nothing (missing)");
      }
      continue;
    }
    CheckValue(object[name], spec, item, source);
  }
}

// The whole document: top-level keys, then each point, then the per-key "unique" rule.
void CheckJsonDocument(const nlohmann::json& doc, const std::string& source) {
  const nlohmann::json& js = Schema()["json"];
  if (!doc.is_object()) throw FormatError(source, "document", "a JSON object", DescribeJson(doc));
  CheckObject(doc, js["keys"], "", source);
  const nlohmann::json& points = doc["points"];
  std::map<std::string, std::map<std::string, std::size_t>> seen;  // key -> value -> first index
  for (std::size_t i = 0; i < points.size(); ++i) {
    const std::string prefix = "points[" + std::to_string(i) + "]";
    if (!points[i].is_object()) throw FormatError(source, prefix, "an object {id, x, y}", DescribeJson(points[i]));
    CheckObject(points[i], js["point_keys"], prefix + ".", source);
    for (const auto& spec : js["point_keys"]) {
      if (!spec.value("unique", false)) continue;
      const std::string name = spec["name"].get<std::string>();
      const std::string key = points[i][name].dump();
      const auto [it, inserted] = seen[name].emplace(key, i);
      if (!inserted) {
        throw FormatError(source, prefix + "." + name, "a unique " + name,
                          key + " again (also points[" + std::to_string(it->second) + "])");
      }
    }
  }
}

nlohmann::json ToJson(const Landmarks2D& landmarks) {
  nlohmann::json doc;
  doc["format"] = kLandmarksFormat;
  doc["version"] = std::to_string(kLandmarksMajor) + "." + std::to_string(kLandmarksMinor);
  doc["coordinates"] = "pixels, x right, y down, (0, 0) = centre of the top-left pixel";
  doc["image"] = landmarks.image_path;
  doc["points"] = nlohmann::json::array();
  for (std::size_t i = 0; i < landmarks.points.size(); ++i) {
    doc["points"].push_back({{"id", landmarks.ids[i]}, {"x", landmarks.points[i].x()}, {"y", landmarks.points[i].y()}});
  }
  return doc;
}

Landmarks2D ParseJson(const std::string& text, const std::string& path) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(path, "JSON", "valid JSON (RFC 8259)", e.what());
  }
  CheckJsonDocument(doc, path);
  Landmarks2D out;
  if (doc.contains("image")) out.image_path = doc["image"].get<std::string>();
  for (const auto& p : doc["points"]) {
    out.ids.push_back(p["id"].get<int>());
    out.points.emplace_back(p["x"].get<double>(), p["y"].get<double>());
  }
  return out;
}

// ------------------------------------------------------------------------------------------------- pts

Landmarks2D ParsePts(const std::string& text, const std::string& path) {
  const nlohmann::json& pts = Schema()["pts"];
  std::vector<std::pair<int, std::string>> lines;  // (line number, trimmed text), blank lines dropped
  {
    std::istringstream in(text);
    std::string line;
    for (int number = 1; std::getline(in, line); ++number) {
      line = Trim(line);
      if (!line.empty()) lines.emplace_back(number, line);
    }
  }
  std::size_t next = 0;
  auto at = [&](std::size_t k) { return "line " + std::to_string(lines[k].first); };
  long long n_points = -1;
  for (const auto& spec : pts["header"]) {
    const std::string name = spec["name"].get<std::string>();
    if (next >= lines.size()) throw FormatError(path, name, "a header line \"" + name + ": ...\"", "end of file");
    const std::string& line = lines[next].second;
    long long value = 0;
    if (line.rfind(name + ":", 0) != 0) {
      throw FormatError(path, at(next) + ": " + name, "a header line \"" + name + ": ...\"", QuotedExcerpt(line));
    }
    if (!ParseInteger(Trim(line.substr(name.size() + 1)), &value)) {
      throw FormatError(path, at(next) + ": " + name, "an integer", QuotedExcerpt(Trim(line.substr(name.size() + 1))));
    }
    if (spec.contains("allowed") && !IsAllowed(spec["allowed"], value)) {
      throw FormatError(path, at(next) + ": " + name, AllowedList(spec["allowed"]), std::to_string(value));
    }
    if (name == "n_points") n_points = value;
    ++next;
  }
  if (n_points < 0) throw std::logic_error("landmarks.schema.json: the pts header lacks n_points");
  const std::string open = pts["open"]["name"].get<std::string>();
  const std::string close = pts["close"]["name"].get<std::string>();
  if (next >= lines.size()) throw FormatError(path, "\"" + open + "\"", "a line \"" + open + "\"", "end of file");
  if (lines[next].second != open) {
    throw FormatError(path, at(next), "a line \"" + open + "\"", QuotedExcerpt(lines[next].second));
  }
  ++next;
  const nlohmann::json& columns = pts["point_columns"];
  const double shift = pts["file_minus_memory"].get<double>();
  Landmarks2D out;
  while (true) {
    if (next >= lines.size()) {
      throw FormatError(path, "\"" + close + "\"",
                        "a line \"" + close + "\" after " + std::to_string(n_points) + " point lines",
                        "end of file after " + std::to_string(out.points.size()) + " point lines (truncated?)");
    }
    const std::string& line = lines[next].second;
    if (line == close) break;
    std::istringstream words(line);
    std::vector<std::string> cells;
    for (std::string w; words >> w;) cells.push_back(w);
    if (cells.size() != columns.size()) {
      throw FormatError(path, at(next), std::to_string(columns.size()) + " numbers (x y)", QuotedExcerpt(line));
    }
    Eigen::Vector2d p;
    for (std::size_t c = 0; c < columns.size(); ++c) {
      const std::string item = at(next) + ": " + columns[c]["name"].get<std::string>();
      double v = 0;
      if (!ParseNumber(cells[c], &v)) throw FormatError(path, item, "a number", QuotedExcerpt(cells[c]));
      if (columns[c].value("finite", false) && !std::isfinite(v)) {
        throw FormatError(path, item, "a finite number", QuotedExcerpt(cells[c]));
      }
      p[static_cast<int>(c)] = v - shift;
    }
    out.ids.push_back(static_cast<int>(out.points.size()));
    out.points.push_back(p);
    ++next;
  }
  if (static_cast<long long>(out.points.size()) != n_points) {
    throw FormatError(path, "points", std::to_string(n_points) + " point lines (n_points)",
                      std::to_string(out.points.size()));
  }
  if (next + 1 < lines.size()) {
    throw FormatError(path, at(next + 1), "end of file after \"" + close + "\"", QuotedExcerpt(lines[next + 1].second));
  }
  return out;
}

Landmarks2D Parse(const std::string& path) {
  std::string text = ReadFileBytes(path);
  if (text.rfind("\xef\xbb\xbf", 0) == 0) text = text.substr(3);
  const std::string start = Trim(text.substr(0, 256));
  const std::string pts_key = Schema()["pts"]["header"][0]["name"].get<std::string>() + ":";
  if (!start.empty() && start[0] == '{') return ParseJson(text, path);
  if (start.rfind(pts_key, 0) == 0) return ParsePts(text, path);
  throw FormatError(
      path, "content",
      "iBUG .pts text (first line \"" + pts_key + " 1\") or " + std::string(kLandmarksFormat) + " JSON (an object)",
      QuotedExcerpt(start));
}

}  // namespace

Landmarks2D ReadLandmarks(const std::string& path) { return Parse(path); }

void ValidateLandmarks(const std::string& path) { (void)Parse(path); }

void ValidateLandmarks(const Landmarks2D& landmarks, const std::string& source) {
  if (landmarks.ids.size() != landmarks.points.size()) {
    throw FormatError(source, "ids", "one id per point (" + std::to_string(landmarks.points.size()) + ")",
                      std::to_string(landmarks.ids.size()) + " ids");
  }
  CheckJsonDocument(ToJson(landmarks), source);
}

void WritePts(const Landmarks2D& landmarks, const std::string& path) {
  ValidateLandmarks(landmarks, path);
  const nlohmann::json& pts = Schema()["pts"];
  std::string text;
  std::size_t count = 0;
  for (const auto& spec : pts["header"]) {
    text += spec["name"].get<std::string>() + ": " + spec["allowed"][0].dump() + "\n";
    if (spec["name"] == "n_points") count = spec["allowed"][0].get<std::size_t>();
  }
  bool in_order = landmarks.points.size() == count;
  for (std::size_t i = 0; in_order && i < count; ++i) in_order = landmarks.ids[i] == static_cast<int>(i);
  if (!in_order) {
    throw FormatError(path, "points",
                      std::to_string(count) + " points with ids 0.." + std::to_string(count - 1) +
                          " in order (a .pts file has no ids)",
                      std::to_string(landmarks.points.size()) + " points" +
                          (landmarks.points.size() == count ? " in another order" : ""));
  }
  const double shift = pts["file_minus_memory"].get<double>();
  text += pts["open"]["name"].get<std::string>() + "\n";
  for (const Eigen::Vector2d& p : landmarks.points) {
    text += FormatNumber(p.x() + shift) + " " + FormatNumber(p.y() + shift) + "\n";
  }
  text += pts["close"]["name"].get<std::string>() + "\n";
  WriteFileAtomically(path, text);
}

void WriteLandmarksJson(const Landmarks2D& landmarks, const std::string& path) {
  ValidateLandmarks(landmarks, path);
  const nlohmann::json doc = ToJson(landmarks);
  // One point per line: readable and diff-friendly; numbers in nlohmann's shortest round-trip form.
  std::string text = "{\n";
  for (const char* key : {"format", "version", "coordinates", "image"}) {
    text += "  " + nlohmann::json(key).dump() + ": " + doc[key].dump() + ",\n";
  }
  text += "  \"points\": [\n";
  for (std::size_t i = 0; i < doc["points"].size(); ++i) {
    text += "    " + doc["points"][i].dump() + (i + 1 < doc["points"].size() ? ",\n" : "\n");
  }
  text += "  ]\n}\n";
  WriteFileAtomically(path, text);
}

nlohmann::json SummarizeLandmarks(const Landmarks2D& landmarks) {
  nlohmann::json j;
  j["format"] = kLandmarksFormat;
  j["count"] = landmarks.points.size();
  j["image"] = landmarks.image_path;
  bool complete = landmarks.points.size() == Schema()["scheme"]["count"].get<std::size_t>();
  for (std::size_t i = 0; complete && i < landmarks.ids.size(); ++i) complete = landmarks.ids[i] == static_cast<int>(i);
  j["complete_ibug68"] = complete;
  j["ids"] = landmarks.ids;
  if (!landmarks.points.empty()) {
    Eigen::Vector2d lo = landmarks.points[0], hi = landmarks.points[0];
    for (const Eigen::Vector2d& p : landmarks.points) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    j["bbox_min_px"] = {lo.x(), lo.y()};
    j["bbox_max_px"] = {hi.x(), hi.y()};
  }
  return j;
}

}  // namespace mm
