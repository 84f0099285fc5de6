#include "formats/correspondence_file.h"

#include <cmath>
#include <cstdio>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/hdf5_io.h"
#include "formats/schema.h"

namespace mm {

namespace {

const nlohmann::json& Schema() { return EmbeddedSchema("correspondence"); }
const nlohmann::json& Nodes() { return Schema()["hdf5"]["nodes"]; }

// measured_fraction is redundant with /vertices/measured; it is kept for quick summaries of many shards,
// and must not contradict the flags.
constexpr double kMeanOfTolerance = 1e-9;

std::string Number(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.9g", v);
  return buffer;
}

// Before anything else: the format name and the major version (a newer major may have another layout,
// so its items must not be reported as missing or mistyped).
void CheckFormatAndVersion(const h5::File& file) {
  const std::string format_path = "/format";
  if (!file.IsDataset(format_path)) {
    file.Fail(format_path,
              std::string("a string dataset \"") + kCorrespondenceFormat + "\" (an " + kCorrespondenceFormat + " file)",
              file.Exists(format_path) ? "a group" : "nothing (missing)");
  }
  if (file.Info(format_path).dtype != h5::DType::kString) {
    file.Fail(format_path, "a string", h5::DTypeName(file.Info(format_path).dtype));
  }
  const std::string format = file.ReadString(format_path);
  if (format != kCorrespondenceFormat) {
    file.Fail(format_path, std::string("\"") + kCorrespondenceFormat + "\"", "\"" + format + "\"");
  }
  const std::string major_path = "/version/majorVersion";
  if (!file.IsDataset(major_path)) file.Fail(major_path, "an integer dataset", "nothing (missing)");
  const std::int64_t major = file.ReadIntScalar(major_path);
  const int supported = Schema()["version"]["major"].get<int>();
  if (major != supported) {
    file.Fail(major_path,
              std::string(kCorrespondenceFormat) + " major version " + std::to_string(supported) +
                  (major > supported ? " (the file is newer than this toolkit)" : ""),
              std::to_string(major));
  }
}

// The scalars marked "value_binds" are the scan extents H, W, HS, WS. They are checked and bound first, so
// that the flow's shape is compared with the stored reference size (not merely with itself) and the
// messages say "expected shape [H, W] (with H=512, W=512)".
void BindExtents(const h5::File& file, SchemaDims* dims) {
  for (const auto& node : Nodes()) {
    if (!node.contains("value_binds")) continue;
    SchemaDims unused;
    CheckHdf5AgainstSchema(file, nlohmann::json::array({node}), &unused);
    (*dims)[node["value_binds"].get<std::string>()] = file.ReadIntScalar(node["path"].get<std::string>());
  }
}

std::int64_t Symbol(const SchemaDims& dims, const std::string& symbol) {
  const auto it = dims.find(symbol);
  return it == dims.end() ? 0 : it->second;
}

// The schema keys the generic checker does not know (documented in schemas/correspondence.md): the shared
// ones (hex_length) by CheckExtraSchemaRules, those that need the file's dimensions here.
void CheckExtraRules(const h5::File& file, const SchemaDims& dims) {
  CheckExtraSchemaRules(file, Nodes());
  for (const auto& node : Nodes()) {
    const std::string path = node["path"].get<std::string>();
    if (!file.IsDataset(path)) continue;
    if (node.contains("min_rows")) {
      const std::int64_t lo = node["min_rows"].get<std::int64_t>();
      const h5::DatasetInfo info = file.Info(path);
      if (info.dims.empty() || info.dims[0] < lo) {
        file.Fail(path, "a first extent >= " + std::to_string(lo), info.ShapeString());
      }
    }
    if (node.contains("pixel_extents")) {
      // Rows in [0, height), columns in [0, width): positions on the scan's (h, phi) grid.
      const std::string row_symbol = node["pixel_extents"][0].get<std::string>();
      const std::string col_symbol = node["pixel_extents"][1].get<std::string>();
      const double extent[2] = {static_cast<double>(Symbol(dims, row_symbol)),
                                static_cast<double>(Symbol(dims, col_symbol))};
      const std::vector<double> v = file.ReadFloat64(path);
      for (std::size_t i = 0; i < v.size(); ++i) {
        const int axis = static_cast<int>(i % 2);
        if (!(v[i] >= 0 && v[i] < extent[axis])) {
          const std::string symbol = axis == 0 ? row_symbol : col_symbol;
          file.Fail(path + "[" + std::to_string(i) + "]",
                    std::string(axis == 0 ? "a row" : "a column") + " of vertex " + std::to_string(i / 2) + " in [0, " +
                        symbol + ") = [0, " + Number(extent[axis]) + ")",
                    Number(v[i]));
        }
      }
    }
    if (node.contains("index_below")) {
      const std::string symbol = node["index_below"].get<std::string>();
      const std::int64_t n = Symbol(dims, symbol);
      const std::vector<std::int64_t> v = file.ReadInt64(path);
      for (std::size_t i = 0; i < v.size(); ++i) {
        if (v[i] >= n) {
          file.Fail(path + "[" + std::to_string(i) + "]", "a vertex index < " + symbol + " = " + std::to_string(n),
                    std::to_string(v[i]));
        }
      }
    }
    if (node.contains("mean_of")) {
      const std::string of = node["mean_of"].get<std::string>();
      const std::vector<double> flags = file.ReadFloat64(of);
      double sum = 0;
      for (double f : flags) sum += f;
      const double mean = flags.empty() ? 0.0 : sum / static_cast<double>(flags.size());
      const double value = file.ReadNumberScalar(path);
      if (!(std::abs(value - mean) <= kMeanOfTolerance)) {
        file.Fail(path, "the mean of " + of + " = " + Number(mean) + " (+- " + Number(kMeanOfTolerance) + ")",
                  Number(value));
      }
    }
    if (node.value("json_object", false)) {
      const std::string value = file.ReadString(path);
      const nlohmann::json parsed = nlohmann::json::parse(value, nullptr, /*allow_exceptions=*/false);
      if (parsed.is_discarded() || !parsed.is_object()) {
        const std::string shown = value.size() > 60 ? value.substr(0, 60) + "..." : value;
        file.Fail(path, "a JSON object", "\"" + shown + "\"");
      }
    }
  }
}

SchemaDims Check(const h5::File& file) {
  CheckFormatAndVersion(file);
  SchemaDims dims;
  BindExtents(file, &dims);
  CheckHdf5AgainstSchema(file, Nodes(), &dims);
  CheckExtraRules(file, dims);
  return dims;
}

template <int Rows, typename Scalar>
Eigen::Matrix<Scalar, Rows, Eigen::Dynamic> ToColumns(const std::vector<Scalar>& v) {
  const auto n = static_cast<Eigen::Index>(v.size() / Rows);
  return Eigen::Map<const Eigen::Matrix<Scalar, Rows, Eigen::Dynamic>>(v.data(), Rows, n);
}

std::vector<std::int32_t> ToInt32(const std::vector<std::int64_t>& v) {
  return std::vector<std::int32_t>(v.begin(), v.end());  // range-checked by the schema (int32 dtype)
}

CorrespondenceFile ReadChecked(const h5::File& file) {
  CorrespondenceFile c;
  c.reference_path = file.ReadString("/reference/path");
  c.reference_sha256 = file.ReadString("/reference/sha256");
  c.reference_height = static_cast<int>(file.ReadIntScalar("/reference/height"));
  c.reference_width = static_cast<int>(file.ReadIntScalar("/reference/width"));
  c.scan_path = file.ReadString("/scan/path");
  c.scan_sha256 = file.ReadString("/scan/sha256");
  c.scan_height = static_cast<int>(file.ReadIntScalar("/scan/height"));
  c.scan_width = static_cast<int>(file.ReadIntScalar("/scan/width"));
  c.scan_label = file.ReadString("/scan/label");
  c.subject_id = file.ReadString("/scan/subject_id");
  c.reference_pixel = ToColumns<2>(file.ReadFloat32("/vertices/reference_pixel"));
  c.scan_pixel = ToColumns<2>(file.ReadFloat32("/vertices/scan_pixel"));
  c.shape_mm = ToColumns<3>(file.ReadFloat32("/vertices/shape_mm"));
  c.color = ToColumns<3>(file.ReadFloat32("/vertices/color"));
  for (std::int64_t v : file.ReadInt64("/vertices/measured")) c.measured.push_back(static_cast<std::uint8_t>(v));
  if (file.Exists("/triangles")) c.triangles = ToColumns<3>(ToInt32(file.ReadInt64("/triangles")));
  if (file.Exists("/flow")) {
    c.flow_d_row = file.ReadFloat32("/flow/d_row");
    c.flow_d_col = file.ReadFloat32("/flow/d_col");
    c.flow_confidence = file.ReadFloat32("/flow/confidence");
  }
  c.stats.method = file.ReadString("/stats/method");
  c.stats.seconds = file.ReadNumberScalar("/stats/seconds");
  c.stats.final_cost = file.ReadNumberScalar("/stats/final_cost");
  c.stats.measured_fraction = file.ReadNumberScalar("/stats/measured_fraction");
  c.stats.options_json = file.ReadString("/stats/options");
  c.toolkit_version = file.ReadString("/stats/toolkit_version");
  if (file.Exists("/evaluation")) {
    CorrespondenceEvaluation e;
    e.mean_mm = file.ReadNumberScalar("/evaluation/mean_mm");
    e.p95_mm = file.ReadNumberScalar("/evaluation/p95_mm");
    e.count = static_cast<int>(file.ReadIntScalar("/evaluation/count"));
    c.evaluation = e;
  }
  return c;
}

void WriteScalar(h5::File& f, const std::string& path, double v) { f.WriteFloat64(path, &v, {}); }

// The flow is stored as [H, W] from the reference extents, so its buffers must hold exactly H*W values
// before anything is written (the schema check of the written file covers everything else).
void CheckFlowBuffers(const CorrespondenceFile& c, const std::string& path) {
  if (!c.has_flow()) return;
  if (c.reference_height < 1 || c.reference_width < 1) {
    throw FormatError(path, "/reference/height, /reference/width", "extents >= 1 (the flow is stored as [H, W])",
                      std::to_string(c.reference_height) + " x " + std::to_string(c.reference_width));
  }
  const std::size_t expected = static_cast<std::size_t>(c.reference_height) * c.reference_width;
  const std::pair<const char*, const std::vector<float>*> buffers[] = {
      {"/flow/d_row", &c.flow_d_row}, {"/flow/d_col", &c.flow_d_col}, {"/flow/confidence", &c.flow_confidence}};
  for (const auto& [item, buffer] : buffers) {
    if (buffer->size() != expected) {
      throw FormatError(path, item,
                        "H*W = " + std::to_string(expected) + " values (H=" + std::to_string(c.reference_height) +
                            ", W=" + std::to_string(c.reference_width) + ")",
                        std::to_string(buffer->size()) + " values");
    }
  }
}

}  // namespace

CorrespondenceFile ReadCorrespondenceFile(const std::string& path) {
  const h5::File file = h5::File::OpenRead(path);
  Check(file);
  return ReadChecked(file);
}

void ValidateCorrespondenceFile(const std::string& path) {
  const h5::File file = h5::File::OpenRead(path);
  Check(file);
}

void WriteCorrespondenceFile(const CorrespondenceFile& c, const std::string& path) {
  CheckFlowBuffers(c, path);
  AtomicFile out(path);
  {
    h5::File f = h5::File::Create(out.temp_path(), path);
    f.WriteString("/format", kCorrespondenceFormat);
    f.WriteInt32Scalar("/version/majorVersion", kCorrespondenceMajor);
    f.WriteInt32Scalar("/version/minorVersion", kCorrespondenceMinor);
    f.WriteString("/reference/path", c.reference_path);
    f.WriteString("/reference/sha256", c.reference_sha256);
    f.WriteInt32Scalar("/reference/height", c.reference_height);
    f.WriteInt32Scalar("/reference/width", c.reference_width);
    f.WriteString("/scan/path", c.scan_path);
    f.WriteString("/scan/sha256", c.scan_sha256);
    f.WriteInt32Scalar("/scan/height", c.scan_height);
    f.WriteInt32Scalar("/scan/width", c.scan_width);
    f.WriteString("/scan/label", c.scan_label);
    f.WriteString("/scan/subject_id", c.subject_id);
    // Column-major 2 x N and 3 x N are the row-major [N, 2] and [N, 3] of the file.
    f.WriteFloat32("/vertices/reference_pixel", c.reference_pixel.data(), {c.reference_pixel.cols(), 2});
    f.WriteFloat32("/vertices/scan_pixel", c.scan_pixel.data(), {c.scan_pixel.cols(), 2});
    f.WriteFloat32("/vertices/shape_mm", c.shape_mm.data(), {c.shape_mm.cols(), 3});
    f.WriteFloat32("/vertices/color", c.color.data(), {c.color.cols(), 3});
    f.WriteUInt8("/vertices/measured", c.measured.data(), {static_cast<std::int64_t>(c.measured.size())});
    if (c.triangles.cols() > 0) {
      static_assert(sizeof(int) == sizeof(std::int32_t), "Matrix3Xi is written as int32");
      f.WriteInt32("/triangles", reinterpret_cast<const std::int32_t*>(c.triangles.data()), {c.triangles.cols(), 3});
    }
    if (c.has_flow()) {
      const std::vector<std::int64_t> dims = {c.reference_height, c.reference_width};
      f.WriteFloat32("/flow/d_row", c.flow_d_row.data(), dims);
      f.WriteFloat32("/flow/d_col", c.flow_d_col.data(), dims);
      f.WriteFloat32("/flow/confidence", c.flow_confidence.data(), dims);
    }
    f.WriteString("/stats/method", c.stats.method);
    WriteScalar(f, "/stats/seconds", c.stats.seconds);
    WriteScalar(f, "/stats/final_cost", c.stats.final_cost);
    WriteScalar(f, "/stats/measured_fraction", c.stats.measured_fraction);
    f.WriteString("/stats/options", c.stats.options_json);
    f.WriteString("/stats/toolkit_version", MM_TOOLKIT_VERSION);
    if (c.evaluation) {
      WriteScalar(f, "/evaluation/mean_mm", c.evaluation->mean_mm);
      WriteScalar(f, "/evaluation/p95_mm", c.evaluation->p95_mm);
      f.WriteInt32Scalar("/evaluation/count", c.evaluation->count);
    }
    f.Close();
  }
  CommitCheckedHdf5(out, [](const h5::File& written) { Check(written); });
}

nlohmann::json SummarizeCorrespondence(const CorrespondenceFile& c) {
  nlohmann::json j;
  j["format"] = kCorrespondenceFormat;
  j["reference_path"] = c.reference_path;
  j["reference_sha256"] = c.reference_sha256;
  j["reference_size"] = {c.reference_height, c.reference_width};
  j["scan_path"] = c.scan_path;
  j["scan_sha256"] = c.scan_sha256;
  j["scan_size"] = {c.scan_height, c.scan_width};
  j["scan_label"] = c.scan_label;
  j["subject_id"] = c.subject_id;
  j["vertices"] = c.num_vertices();
  j["triangles"] = c.triangles.cols();
  std::size_t measured = 0;
  for (std::uint8_t m : c.measured) measured += m != 0;
  j["measured_vertices"] = measured;
  j["measured_fraction"] = c.stats.measured_fraction;
  j["method"] = c.stats.method;
  j["seconds"] = c.stats.seconds;
  j["final_cost"] = c.stats.final_cost;
  j["flow_stored"] = c.has_flow();
  if (c.evaluation) {
    j["evaluation"] = {
        {"mean_mm", c.evaluation->mean_mm}, {"p95_mm", c.evaluation->p95_mm}, {"count", c.evaluation->count}};
  }
  j["toolkit_version"] = c.toolkit_version;
  return j;
}

bool IsCorrespondenceFile(const h5::File& file) {
  try {
    return file.IsDataset("/format") && file.Info("/format").dtype == h5::DType::kString &&
           file.ReadString("/format") == kCorrespondenceFormat;
  } catch (const FormatError&) {
    return false;
  }
}

float WrapColumn(float col, int width) {
  if (!std::isfinite(col) || width < 1) return col;  // left for the validator to report
  const float w = static_cast<float>(width);
  float wrapped = std::fmod(col, w);
  if (wrapped < 0) wrapped += w;
  // fmod of a tiny negative number plus w rounds to w itself in float.
  if (!(wrapped < w)) wrapped = 0;
  return wrapped;
}

}  // namespace mm
