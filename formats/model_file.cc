#include "formats/model_file.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <set>
#include <sstream>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/hdf5_io.h"
#include "formats/schema.h"
#include "formats/sha256.h"

namespace mm {

const char* SegmentName(Segment segment) {
  switch (segment) {
    case Segment::kSkin:
      return "skin";
    case Segment::kLips:
      return "lips";
    case Segment::kMouthInterior:
      return "mouth_interior";
    case Segment::kUpperTeeth:
      return "upper_teeth";
    case Segment::kLowerTeeth:
      return "lower_teeth";
    case Segment::kEyes:
      return "eyes";
  }
  return "?";
}

namespace {

using RowMajorMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMajorMatrix3Xf = Eigen::Matrix<float, 3, Eigen::Dynamic, Eigen::RowMajor>;
using RowMajorMatrix2Xf = Eigen::Matrix<float, 2, Eigen::Dynamic, Eigen::RowMajor>;
using RowMajorMatrix3Xi = Eigen::Matrix<int, 3, Eigen::Dynamic, Eigen::RowMajor>;

// The block groups of the MoMo layout, with the names the scalismo / statismo writers give them.
struct BlockKind {
  const char* group;          // "/shape"
  const char* catalog_entry;  // "/catalog/MorphableModel.shape"
  const char* catalog_type;   // statismo model type of the catalog entry
  const char* representer;    // representer name written by WriteModelFile
};
constexpr BlockKind kShapeKind{"/shape", "/catalog/MorphableModel.shape", "POLYGON_MESH_MODEL",
                               "gravis::MeshShapeRepresenter"};
constexpr BlockKind kColorKind{"/color", "/catalog/MorphableModel.color", "POLYGON_MESH_DATA_MODEL",
                               "gravis::MeshColorRepresenter"};
constexpr BlockKind kExpressionKind{"/expression", "/catalog/MorphableModel.expression", "POLYGON_MESH_DATA_MODEL",
                                    "gravis::MeshExpressionRepresenter"};

// statismo's version number as one comparable integer (0.9 -> 9, 1.0 -> 100).
int VersionKey(int major, int minor) { return major * 100 + minor; }
constexpr int kNewestStatismoMajor = 1;

std::string Fmt(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.9g", v);
  return buffer;
}

std::string Index2(std::int64_t row, std::int64_t col) {
  return "[" + std::to_string(row) + ", " + std::to_string(col) + "]";
}

const nlohmann::json& SchemaList(const char* list) { return EmbeddedSchema("model").at("hdf5").at(list); }

// The node of `list` whose path is `path`; the value rules ("finite", "min", "max") of the schema are applied
// to in-memory arrays with it, so that the JSON stays the one source of these rules.
const nlohmann::json& SchemaNode(const char* list, const std::string& path) {
  for (const auto& node : SchemaList(list)) {
    if (node.at("path").get<std::string>() == path) return node;
  }
  throw std::logic_error("schemas/model.schema.json has no node " + path + " in " + list);
}

// Applies a node's value rules to `count` values; `index` renders element i for the message.
template <typename IndexFn>
void ApplyValueRules(const nlohmann::json& node, const float* data, std::int64_t count, const std::string& file,
                     const std::string& item, IndexFn index) {
  const bool finite = node.value("finite", false);
  const double lo = node.contains("min") ? node["min"].get<double>() : -INFINITY;
  const double hi = node.contains("max") ? node["max"].get<double>() : INFINITY;
  for (std::int64_t i = 0; i < count; ++i) {
    const double v = data[i];
    if (finite && !std::isfinite(v)) throw FormatError(file, item + index(i), "a finite number", Fmt(v));
    if (v < lo || v > hi) {
      throw FormatError(file, item + index(i), "a value in [" + Fmt(lo) + ", " + Fmt(hi) + "]", Fmt(v));
    }
  }
}

void ApplyVectorRules(const char* rel_path, const float* data, std::int64_t count, const std::string& file,
                      const std::string& item) {
  ApplyValueRules(SchemaNode("block_nodes", rel_path), data, count, file, item,
                  [](std::int64_t i) { return "[" + std::to_string(i) + "]"; });
}

// ------------------------------------------------------------------------------------------- checks

void CheckBlock(const PcaBlock& block, const std::string& group, const std::string& file, int* num_vertices) {
  const std::string mean_item = group + "/model/mean";
  if (block.mean.size() == 0 || block.mean.size() % 3 != 0) {
    throw FormatError(file, mean_item, "3*N values with N >= 1", std::to_string(block.mean.size()) + " values");
  }
  const int n = block.num_vertices();
  if (*num_vertices >= 0 && n != *num_vertices) {
    throw FormatError(file, mean_item, "3*N = " + std::to_string(3 * *num_vertices) + " values (N from /shape)",
                      std::to_string(block.mean.size()) + " values");
  }
  *num_vertices = n;
  const std::string basis_item = group + "/model/pcaBasis";
  if (block.basis.rows() != block.mean.size()) {
    throw FormatError(file, basis_item, std::to_string(block.mean.size()) + " rows (3*N)",
                      std::to_string(block.basis.rows()) + " rows");
  }
  const std::string variance_item = group + "/model/pcaVariance";
  if (block.variance.size() != block.basis.cols()) {
    throw FormatError(file, variance_item, std::to_string(block.basis.cols()) + " values (one per basis column)",
                      std::to_string(block.variance.size()) + " values");
  }
  ApplyVectorRules("/model/mean", block.mean.data(), block.mean.size(), file, mean_item);
  const std::int64_t k = block.basis.cols();
  ApplyValueRules(SchemaNode("block_nodes", "/model/pcaBasis"), block.basis.data(), block.basis.size(), file,
                  basis_item, [&](std::int64_t i) { return Index2(i % block.basis.rows(), i / block.basis.rows()); });
  ApplyVectorRules("/model/pcaVariance", block.variance.data(), k, file, variance_item);
  ApplyVectorRules("/model/noiseVariance", &block.noise_variance, 1, file, group + "/model/noiseVariance");

  const std::string points_item = group + "/representer/points";
  if (block.points.cols() != n) {
    throw FormatError(file, points_item, "[3, " + std::to_string(n) + "] (N from " + mean_item + ")",
                      "[3, " + std::to_string(block.points.cols()) + "]");
  }
  ApplyValueRules(SchemaNode("block_nodes", "/representer/points"), block.points.data(), block.points.size(), file,
                  points_item, [](std::int64_t i) { return Index2(i % 3, i / 3); });
  const std::string cells_item = group + "/representer/cells";
  for (Eigen::Index t = 0; t < block.cells.cols(); ++t) {
    for (int r = 0; r < 3; ++r) {
      const int id = block.cells(r, t);
      if (id < 0 || id >= n) {
        throw FormatError(file, cells_item + Index2(r, t), "a vertex id in [0, " + std::to_string(n) + ")",
                          std::to_string(id));
      }
    }
  }
  // From statismo 0.9 on the stored basis has orthonormal columns; older files are converted by the reader
  // (and not checked, since their stored columns are U * sqrt(lambda) by definition).
  if (VersionKey(block.version_major, block.version_minor) >= VersionKey(0, 9) && k > 0) {
    const Eigen::MatrixXf gram = block.basis.transpose() * block.basis;
    for (Eigen::Index j = 0; j < k; ++j) {
      for (Eigen::Index i = 0; i < k; ++i) {
        const double deviation = std::abs(gram(i, j) - (i == j ? 1.0f : 0.0f));
        if (!(deviation <= kOrthonormalTolerance)) {
          throw FormatError(file, basis_item,
                            "orthonormal columns (statismo " + std::to_string(block.version_major) + "." +
                                std::to_string(block.version_minor) + "; |B^T B - I| <= " + Fmt(kOrthonormalTolerance) +
                                ")",
                            "column " + std::to_string(i) + " . column " + std::to_string(j) + " = " + Fmt(gram(i, j)));
        }
      }
    }
  }
}

// Teeth lists are sets (allow_missing = false, each id once); iBUG-68 ids may repeat on a coarse mesh and
// may be -1 (allow_missing = true).
void CheckVertexIds(const std::vector<std::int32_t>& ids, int n, const std::string& file, const std::string& item,
                    bool allow_missing) {
  std::set<std::int32_t> seen;
  for (size_t i = 0; i < ids.size(); ++i) {
    const std::int32_t id = ids[i];
    const std::string at = item + "[" + std::to_string(i) + "]";
    if (allow_missing && id == -1) continue;
    if (id < 0 || id >= n) {
      throw FormatError(file, at,
                        std::string("a vertex id in [0, ") + std::to_string(n) + ")" + (allow_missing ? " or -1" : ""),
                        std::to_string(id));
    }
    if (!allow_missing && !seen.insert(id).second)
      throw FormatError(file, at, "a vertex id not listed before", std::to_string(id));
  }
}

bool IsIsoUtcTime(const std::string& s) {
  // YYYY-MM-DDTHH:MM:SSZ, optionally with fractional seconds.
  if (s.size() < 20 || s.back() != 'Z') return false;
  const std::string pattern = "dddd-dd-ddTdd:dd:dd";
  for (size_t i = 0; i < pattern.size(); ++i) {
    if (pattern[i] == 'd' ? !std::isdigit(static_cast<unsigned char>(s[i])) : s[i] != pattern[i]) return false;
  }
  if (s.size() == 20) return true;
  if (s[19] != '.' || s.size() < 22) return false;
  for (size_t i = 20; i + 1 < s.size(); ++i) {
    if (!std::isdigit(static_cast<unsigned char>(s[i]))) return false;
  }
  return true;
}

bool IsSha256Hex(const std::string& s) {
  if (s.size() != 64) return false;
  return std::all_of(s.begin(), s.end(), [](char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'); });
}

// Each step checks one part of /reanimate (formats/model_file.h, ModelExtension); FormatError on the first
// problem. The order of the steps in CheckExtension is the order of the checks.
void CheckExtensionVersion(const ModelExtension& ext, const std::string& file) {
  if (ext.version_major != kModelExtensionMajor) {
    throw FormatError(file, "/reanimate/version/majorVersion",
                      std::string(kModelExtensionFormat) + " major version " + std::to_string(kModelExtensionMajor) +
                          (ext.version_major > kModelExtensionMajor ? " (this toolkit is older than the file)" : ""),
                      std::to_string(ext.version_major));
  }
}

// /reanimate/segments: one label per vertex (of n), each a Segment.
void CheckSegments(const ModelExtension& ext, int n, const std::string& file) {
  const std::string seg_item = "/reanimate/segments/vertexSegment";
  if (static_cast<int>(ext.vertex_segments.size()) != n) {
    throw FormatError(file, seg_item, std::to_string(n) + " labels (one per vertex)",
                      std::to_string(ext.vertex_segments.size()));
  }
  for (size_t i = 0; i < ext.vertex_segments.size(); ++i) {
    if (ext.vertex_segments[i] >= kNumSegments) {
      throw FormatError(file, seg_item + "[" + std::to_string(i) + "]",
                        "a segment label in [0, " + std::to_string(kNumSegments) + ")",
                        std::to_string(ext.vertex_segments[i]));
    }
  }
}

// /reanimate/teeth (section 2.4): each listed vertex is in range, listed once, and labelled with its teeth
// segment (the segments are checked before); the chin vertex (needed with lower teeth) and a finite offset.
void CheckTeeth(const ModelExtension& ext, int n, const std::string& file) {
  const auto check_teeth = [&](const std::vector<std::int32_t>& ids, const std::string& item, Segment segment) {
    CheckVertexIds(ids, n, file, item, false);
    for (size_t i = 0; i < ids.size(); ++i) {
      const auto label = static_cast<Segment>(ext.vertex_segments[static_cast<size_t>(ids[i])]);
      if (label != segment) {
        throw FormatError(file, item + "[" + std::to_string(i) + "]",
                          std::string("a vertex of segment ") + SegmentName(segment),
                          "vertex " + std::to_string(ids[i]) + " of segment " + SegmentName(label));
      }
    }
  };
  check_teeth(ext.teeth.upper_teeth_vertices, "/reanimate/teeth/upperTeethVertices", Segment::kUpperTeeth);
  check_teeth(ext.teeth.lower_teeth_vertices, "/reanimate/teeth/lowerTeethVertices", Segment::kLowerTeeth);
  const std::int32_t chin = ext.teeth.chin_vertex;
  const bool chin_needed = !ext.teeth.lower_teeth_vertices.empty();
  if ((chin_needed || chin != -1) && (chin < 0 || chin >= n)) {
    throw FormatError(file, "/reanimate/teeth/chinVertex",
                      "a vertex id in [0, " + std::to_string(n) + ")" + (chin_needed ? "" : " or -1"),
                      std::to_string(chin));
  }
  const Eigen::Vector3f& offset = ext.teeth.lower_teeth_offset_from_chin_mm;
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(offset[i])) {
      throw FormatError(file, "/reanimate/teeth/lowerTeethOffsetFromChin[" + std::to_string(i) + "]", "a finite number",
                        Fmt(offset[i]));
    }
  }
}

// /reanimate/landmarks: 68 iBUG vertex ids, each in range or -1.
void CheckLandmarks(const ModelExtension& ext, int n, const std::string& file) {
  if (ext.ibug68_vertices.size() != 68) {
    throw FormatError(file, "/reanimate/landmarks/ibug68Vertices", "68 vertex ids (iBUG order)",
                      std::to_string(ext.ibug68_vertices.size()));
  }
  CheckVertexIds(ext.ibug68_vertices, n, file, "/reanimate/landmarks/ibug68Vertices", true);
}

// /reanimate/expressionExamples: distinct non-empty labels, ke finite coefficients each.
void CheckExpressionExamples(const ModelExtension& ext, int ke, const std::string& file) {
  std::set<std::string> labels;
  for (size_t e = 0; e < ext.expression_examples.size(); ++e) {
    const ExpressionExample& example = ext.expression_examples[e];
    const std::string at = "[" + std::to_string(e) + "]";
    if (example.label.empty()) throw FormatError(file, "/reanimate/expressionExamples/labels" + at, "a label", "\"\"");
    if (!labels.insert(example.label).second) {
      throw FormatError(file, "/reanimate/expressionExamples/labels" + at, "a label not used before",
                        "\"" + example.label + "\"");
    }
    const std::string coeff_item = "/reanimate/expressionExamples/coefficients";
    if (example.coefficients.size() != ke) {
      throw FormatError(file, coeff_item + at, std::to_string(ke) + " coefficients (expression components)",
                        std::to_string(example.coefficients.size()));
    }
    for (int i = 0; i < ke; ++i) {
      if (!std::isfinite(example.coefficients[i])) {
        throw FormatError(file, coeff_item + Index2(static_cast<std::int64_t>(e), i), "a finite number",
                          Fmt(example.coefficients[i]));
      }
    }
  }
}

// /reanimate/identityExamples: distinct non-empty labels, ks finite shape and kc finite colour coefficients.
void CheckIdentityExamples(const ModelExtension& ext, int ks, int kc, const std::string& file) {
  std::set<std::string> identity_labels;
  for (size_t i = 0; i < ext.identity_examples.size(); ++i) {
    const IdentityExample& example = ext.identity_examples[i];
    const std::string at = "[" + std::to_string(i) + "]";
    const std::string label_item = "/reanimate/identityExamples/labels" + at;
    if (example.label.empty()) throw FormatError(file, label_item, "a label", "\"\"");
    if (!identity_labels.insert(example.label).second) {
      throw FormatError(file, label_item, "a label not used before", "\"" + example.label + "\"");
    }
    const auto check_coefficients = [&](const Eigen::VectorXf& c, int k, const std::string& item, const char* what) {
      if (c.size() != k) {
        throw FormatError(file, item + at, std::to_string(k) + " coefficients (" + what + " components)",
                          std::to_string(c.size()));
      }
      for (int j = 0; j < k; ++j) {
        if (!std::isfinite(c[j])) {
          throw FormatError(file, item + Index2(static_cast<std::int64_t>(i), j), "a finite number", Fmt(c[j]));
        }
      }
    };
    check_coefficients(example.shape_coefficients, ks, "/reanimate/identityExamples/shapeCoefficients", "shape");
    check_coefficients(example.color_coefficients, kc, "/reanimate/identityExamples/colorCoefficients", "color");
  }
}

// One /reanimate/stddev entry: sigma of eq. (8), stored for readers that do not know that statismo keeps
// variances; one value per component of `block` (none without a block), each sqrt(variance).
void CheckStddev(const Eigen::VectorXf& stddev, const PcaBlock* block, const std::string& item,
                 const std::string& file) {
  const Eigen::Index k = block != nullptr ? block->num_components() : 0;
  if (stddev.size() != k) {
    throw FormatError(file, item, std::to_string(k) + " values (one per component)", std::to_string(stddev.size()));
  }
  for (Eigen::Index i = 0; i < k; ++i) {
    const double expected = std::sqrt(static_cast<double>(block->variance[i]));
    if (!(std::abs(stddev[i] - expected) <= kStddevRelativeTolerance * std::max(1.0, expected))) {
      throw FormatError(
          file, item + "[" + std::to_string(i) + "]",
          "sqrt(pcaVariance) = " + Fmt(expected) + " (relative tolerance " + Fmt(kStddevRelativeTolerance) + ")",
          Fmt(stddev[i]));
    }
  }
}

// /reanimate/reference/hPhi: [2, n] finite cylindrical coordinates of the reference.
void CheckReferenceHPhi(const ModelExtension& ext, int n, const std::string& file) {
  const std::string hphi_item = "/reanimate/reference/hPhi";
  if (ext.reference_h_phi.cols() != n) {
    throw FormatError(file, hphi_item, "[2, " + std::to_string(n) + "]",
                      "[2, " + std::to_string(ext.reference_h_phi.cols()) + "]");
  }
  for (Eigen::Index i = 0; i < ext.reference_h_phi.size(); ++i) {
    if (!std::isfinite(ext.reference_h_phi.data()[i])) {
      throw FormatError(file, hphi_item + Index2(i % 2, i / 2), "a finite number", Fmt(ext.reference_h_phi.data()[i]));
    }
  }
}

// /reanimate/provenance: version, commit, UTC build time, JSON options, input paths with SHA-256 digests.
void CheckProvenance(const Provenance& p, const std::string& file) {
  if (p.toolkit_version.empty()) throw FormatError(file, "/reanimate/provenance/toolkitVersion", "a version", "\"\"");
  if (p.git_commit.empty()) {
    throw FormatError(file, "/reanimate/provenance/gitCommit", "a commit id (or \"unknown\")", "\"\"");
  }
  if (!IsIsoUtcTime(p.build_time)) {
    throw FormatError(file, "/reanimate/provenance/buildTime", "an ISO 8601 UTC time YYYY-MM-DDTHH:MM:SSZ",
                      "\"" + p.build_time + "\"");
  }
  if (!nlohmann::json::accept(p.options_json)) {
    throw FormatError(file, "/reanimate/provenance/options", "a JSON text", "\"" + p.options_json.substr(0, 60) + "\"");
  }
  for (size_t i = 0; i < p.inputs.size(); ++i) {
    const std::string at = "[" + std::to_string(i) + "]";
    if (p.inputs[i].path.empty()) throw FormatError(file, "/reanimate/provenance/inputs/paths" + at, "a path", "\"\"");
    if (!IsSha256Hex(p.inputs[i].sha256)) {
      throw FormatError(file, "/reanimate/provenance/inputs/sha256" + at, "64 lowercase hex digits (SHA-256)",
                        "\"" + p.inputs[i].sha256 + "\"");
    }
  }
}

void CheckExtension(const ModelFile& model, const std::string& file) {
  const ModelExtension& ext = *model.extension;
  const int n = model.shape.num_vertices();
  CheckExtensionVersion(ext, file);
  CheckSegments(ext, n, file);
  CheckTeeth(ext, n, file);
  CheckLandmarks(ext, n, file);
  CheckExpressionExamples(ext, model.expression ? model.expression->num_components() : 0, file);
  CheckIdentityExamples(ext, model.shape.num_components(), model.color.num_components(), file);
  CheckStddev(ext.shape_stddev, &model.shape, "/reanimate/stddev/shape", file);
  CheckStddev(ext.color_stddev, &model.color, "/reanimate/stddev/color", file);
  CheckStddev(ext.expression_stddev, model.expression ? &*model.expression : nullptr, "/reanimate/stddev/expression",
              file);
  CheckReferenceHPhi(ext, n, file);
  CheckProvenance(ext.provenance, file);
}

// ------------------------------------------------------------------------------------------ reading

struct BlockDialect {
  h5::DType cells_dtype = h5::DType::kInt32;
  bool scalar_noise = false;
  bool legacy_representer = false;
  bool unscaled = false;  // a 0.8 basis was divided by sqrt(variance)
};

void ReadVersion(const h5::File& file, const std::string& group, int* major, int* minor) {
  const std::string major_item = group + "/version/majorVersion";
  const std::int64_t found_major = file.ReadIntScalar(major_item);
  const std::int64_t found_minor = file.ReadIntScalar(group + "/version/minorVersion");
  if (found_major > kNewestStatismoMajor) {
    file.Fail(major_item,
              "statismo major version 0 or " + std::to_string(kNewestStatismoMajor) + " (a newer version is unknown)",
              std::to_string(found_major));
  }
  *major = static_cast<int>(found_major);
  *minor = static_cast<int>(found_minor);
}

PcaBlock ReadBlock(const h5::File& file, const BlockKind& kind, int file_major, int file_minor, SchemaDims* dims,
                   BlockDialect* dialect) {
  const std::string g = kind.group;
  SchemaDims block_dims;
  if (dims->count("N")) block_dims["N"] = dims->at("N");
  SchemaCheckOptions options;
  options.path_prefix = g;
  options.check_values = false;  // the value rules are applied to the loaded arrays (CheckModel): one pass
  CheckHdf5AgainstSchema(file, SchemaList("block_nodes"), &block_dims, options);
  (*dims)["N"] = block_dims.at("N");
  const std::int64_t n = block_dims.at("N");
  const std::int64_t k = block_dims.at("K");

  PcaBlock block;
  if (file.Exists(g + "/version")) {
    ReadVersion(file, g, &block.version_major, &block.version_minor);
  } else {
    block.version_major = file_major;
    block.version_minor = file_minor;
  }
  const std::vector<float> mean = file.ReadFloat32(g + "/model/mean");
  block.mean = Eigen::Map<const Eigen::VectorXf>(mean.data(), static_cast<Eigen::Index>(mean.size()));
  {
    const std::vector<float> basis = file.ReadFloat32(g + "/model/pcaBasis");
    block.basis = Eigen::Map<const RowMajorMatrixXf>(basis.data(), 3 * n, k);
  }
  const std::vector<float> variance = file.ReadFloat32(g + "/model/pcaVariance");
  block.variance = Eigen::Map<const Eigen::VectorXf>(variance.data(), k);
  dialect->scalar_noise = file.Info(g + "/model/noiseVariance").scalar;
  block.noise_variance = static_cast<float>(file.ReadNumberScalar(g + "/model/noiseVariance"));
  if (file.Exists(g + "/modelinfo/build-time")) block.build_time = file.ReadString(g + "/modelinfo/build-time");
  if (file.HasAttribute(g + "/representer", "name")) {
    block.representer_name = file.ReadStringAttribute(g + "/representer", "name");
  }

  const std::string legacy = g + "/representer/reference-mesh";
  dialect->legacy_representer = file.Exists(legacy);
  std::string cells_path;
  if (dialect->legacy_representer) {
    // [N, 3] and [T, 3] row-major: the memory layout of Eigen's column-major 3 by N.
    const std::vector<float> points = file.ReadFloat32(legacy + "/vertex-coordinates");
    block.points = Eigen::Map<const Eigen::Matrix3Xf>(points.data(), 3, n);
    cells_path = legacy + "/triangle-list";
  } else {
    const std::vector<float> points = file.ReadFloat32(g + "/representer/points");
    block.points = Eigen::Map<const RowMajorMatrix3Xf>(points.data(), 3, n);
    cells_path = g + "/representer/cells";
  }
  h5::DatasetInfo cells_info;
  const std::vector<std::int64_t> cells = file.ReadInt64(cells_path, &cells_info);
  dialect->cells_dtype = cells_info.dtype;
  const std::int64_t t = static_cast<std::int64_t>(cells.size() / 3);
  block.cells.resize(3, t);
  for (std::int64_t j = 0; j < t; ++j) {
    for (int r = 0; r < 3; ++r) {
      const std::int64_t id =
          dialect->legacy_representer ? cells[static_cast<size_t>(j * 3 + r)] : cells[static_cast<size_t>(r * t + j)];
      const std::string at = dialect->legacy_representer ? Index2(j, r) : Index2(r, j);
      if (id < 0 || id >= n)
        file.Fail(cells_path + at, "a vertex id in [0, " + std::to_string(n) + ")", std::to_string(id));
      block.cells(r, j) = static_cast<int>(id);
    }
  }

  // statismo < 0.9 stores U * sqrt(lambda); the in-memory basis is always orthonormal (U).
  if (VersionKey(block.version_major, block.version_minor) < VersionKey(0, 9)) {
    for (std::int64_t i = 0; i < k; ++i) {
      const float v = block.variance[i];
      if (!(v > 0) || !std::isfinite(v)) {
        file.Fail(g + "/model/pcaVariance[" + std::to_string(i) + "]",
                  "a positive variance (to unscale the basis of a version-" + std::to_string(block.version_major) +
                      "." + std::to_string(block.version_minor) + " file)",
                  Fmt(v));
      }
      block.basis.col(i) /= std::sqrt(v);
    }
    dialect->unscaled = true;
  }
  return block;
}

std::vector<ModelLandmark> ParseLandmarksJson(const h5::File& file, const std::string& item, const std::string& text) {
  const std::string expected = "a JSON list of {\"id\": string, \"coordinates\": [x, y, z]}";
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    file.Fail(item, expected, std::string("invalid JSON (") + e.what() + ")");
  }
  if (!j.is_array()) file.Fail(item, expected, std::string("a JSON ") + j.type_name());
  std::vector<ModelLandmark> out;
  for (size_t i = 0; i < j.size(); ++i) {
    const nlohmann::json& e = j[i];
    const std::string at = item + "[" + std::to_string(i) + "]";
    if (!e.is_object() || !e.contains("id") || !e["id"].is_string())
      file.Fail(at, "an object with a string id", e.dump());
    const nlohmann::json& c = e.value("coordinates", nlohmann::json());
    if (!c.is_array() || c.size() != 3 || !c[0].is_number() || !c[1].is_number() || !c[2].is_number()) {
      file.Fail(at + ".coordinates", "3 numbers", c.dump());
    }
    ModelLandmark lm;
    lm.id = e["id"].get<std::string>();
    for (int d = 0; d < 3; ++d) lm.coordinates[d] = static_cast<float>(c[static_cast<size_t>(d)].get<double>());
    if (!lm.coordinates.allFinite()) file.Fail(at + ".coordinates", "finite numbers", c.dump());
    if (e.contains("description") && e["description"].is_string()) lm.description = e["description"].get<std::string>();
    out.push_back(lm);
  }
  return out;
}

// Older files: one landmark a line, "name visible x y z".
std::vector<ModelLandmark> ParseLandmarksText(const h5::File& file, const std::string& item, const std::string& text) {
  std::vector<ModelLandmark> out;
  std::istringstream lines(text);
  std::string line;
  int line_number = 0;
  while (std::getline(lines, line)) {
    ++line_number;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream fields(line);
    ModelLandmark lm;
    int visible = 0;
    float x = 0, y = 0, z = 0;
    if (!(fields >> lm.id >> visible >> x >> y >> z) || !std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) {
      file.Fail(item + " line " + std::to_string(line_number), "\"name visible x y z\"", "\"" + line + "\"");
    }
    lm.coordinates = Eigen::Vector3f(x, y, z);
    out.push_back(lm);
  }
  return out;
}

std::vector<std::int32_t> ReadIds(const h5::File& file, const std::string& path) {
  const std::vector<std::int64_t> values = file.ReadInt64(path);
  return std::vector<std::int32_t>(values.begin(), values.end());  // int32 on disk (schema)
}

std::string ReadOne(const h5::File& file, const std::string& path) { return file.ReadString(path); }

ModelExtension ReadExtension(const h5::File& file, const ModelFile& model) {
  SchemaDims header_dims;
  CheckHdf5AgainstSchema(file, SchemaList("extension_header_nodes"), &header_dims);
  ModelExtension ext;
  ext.version_major = static_cast<int>(file.ReadIntScalar("/reanimate/version/majorVersion"));
  ext.version_minor = static_cast<int>(file.ReadIntScalar("/reanimate/version/minorVersion"));
  // Before any other check: a newer major version may have a different layout.
  if (ext.version_major > kModelExtensionMajor) {
    file.Fail("/reanimate/version/majorVersion",
              std::string(kModelExtensionFormat) + " major version <= " + std::to_string(kModelExtensionMajor) +
                  " (this reader)",
              std::to_string(ext.version_major) + "." + std::to_string(ext.version_minor) +
                  " (written by a newer toolkit; update it)");
  }
  if (ext.version_major < kModelExtensionMajor) {
    file.Fail("/reanimate/version/majorVersion",
              std::string(kModelExtensionFormat) + " major version " + std::to_string(kModelExtensionMajor),
              std::to_string(ext.version_major));
  }
  const int n = model.shape.num_vertices();
  SchemaDims dims{{"N", n},
                  {"KS", model.shape.num_components()},
                  {"KC", model.color.num_components()},
                  {"KE", model.expression ? model.expression->num_components() : 0}};
  CheckHdf5AgainstSchema(file, SchemaList("extension_nodes"), &dims);

  const std::vector<std::int64_t> segments = file.ReadInt64("/reanimate/segments/vertexSegment");
  ext.vertex_segments.assign(segments.begin(), segments.end());
  const std::vector<std::string> names = file.ReadStrings("/reanimate/segments/names");
  for (int s = 0; s < kNumSegments; ++s) {
    const std::string wanted = SegmentName(static_cast<Segment>(s));
    if (names[static_cast<size_t>(s)] != wanted) {
      file.Fail("/reanimate/segments/names[" + std::to_string(s) + "]", "\"" + wanted + "\"",
                "\"" + names[static_cast<size_t>(s)] + "\"");
    }
  }
  ext.teeth.upper_teeth_vertices = ReadIds(file, "/reanimate/teeth/upperTeethVertices");
  ext.teeth.lower_teeth_vertices = ReadIds(file, "/reanimate/teeth/lowerTeethVertices");
  ext.teeth.chin_vertex = static_cast<std::int32_t>(file.ReadIntScalar("/reanimate/teeth/chinVertex"));
  const std::vector<float> offset = file.ReadFloat32("/reanimate/teeth/lowerTeethOffsetFromChin");
  ext.teeth.lower_teeth_offset_from_chin_mm = Eigen::Vector3f(offset[0], offset[1], offset[2]);
  ext.ibug68_vertices = ReadIds(file, "/reanimate/landmarks/ibug68Vertices");

  const std::vector<std::string> labels = file.ReadStrings("/reanimate/expressionExamples/labels");
  const std::vector<float> coefficients = file.ReadFloat32("/reanimate/expressionExamples/coefficients");
  const std::int64_t ke = dims.at("KE");
  for (size_t e = 0; e < labels.size(); ++e) {
    ExpressionExample example;
    example.label = labels[e];
    example.coefficients =
        Eigen::Map<const Eigen::VectorXf>(coefficients.data() + static_cast<std::int64_t>(e) * ke, ke);
    ext.expression_examples.push_back(example);
  }
  if (file.Exists("/reanimate/identityExamples")) {
    const std::vector<std::string> identity_labels = file.ReadStrings("/reanimate/identityExamples/labels");
    const std::vector<float> shape_c = file.ReadFloat32("/reanimate/identityExamples/shapeCoefficients");
    const std::vector<float> color_c = file.ReadFloat32("/reanimate/identityExamples/colorCoefficients");
    const std::int64_t ks = dims.at("KS"), kc = dims.at("KC");
    for (size_t i = 0; i < identity_labels.size(); ++i) {
      IdentityExample example;
      example.label = identity_labels[i];
      const std::int64_t row = static_cast<std::int64_t>(i);
      example.shape_coefficients = Eigen::Map<const Eigen::VectorXf>(shape_c.data() + row * ks, ks);
      example.color_coefficients = Eigen::Map<const Eigen::VectorXf>(color_c.data() + row * kc, kc);
      ext.identity_examples.push_back(example);
    }
  }
  const auto read_vector = [&](const std::string& path) {
    const std::vector<float> v = file.ReadFloat32(path);
    return Eigen::VectorXf(Eigen::Map<const Eigen::VectorXf>(v.data(), static_cast<Eigen::Index>(v.size())));
  };
  ext.shape_stddev = read_vector("/reanimate/stddev/shape");
  ext.color_stddev = read_vector("/reanimate/stddev/color");
  if (file.Exists("/reanimate/stddev/expression")) ext.expression_stddev = read_vector("/reanimate/stddev/expression");
  const std::vector<float> h_phi = file.ReadFloat32("/reanimate/reference/hPhi");
  ext.reference_h_phi = Eigen::Map<const RowMajorMatrix2Xf>(h_phi.data(), 2, n);

  Provenance& p = ext.provenance;
  p.toolkit_version = ReadOne(file, "/reanimate/provenance/toolkitVersion");
  p.git_commit = ReadOne(file, "/reanimate/provenance/gitCommit");
  p.build_time = ReadOne(file, "/reanimate/provenance/buildTime");
  p.options_json = ReadOne(file, "/reanimate/provenance/options");
  const std::vector<std::string> paths = file.ReadStrings("/reanimate/provenance/inputs/paths");
  const std::vector<std::string> hashes = file.ReadStrings("/reanimate/provenance/inputs/sha256");
  for (size_t i = 0; i < paths.size(); ++i) p.inputs.push_back({paths[i], hashes[i]});
  return ext;
}

std::string DescribeDialect(const h5::File& file, bool has_version, const ModelFile& model,
                            const BlockDialect& shape_dialect) {
  std::string strings;
  for (const char* candidate : {"/shape/modelinfo/build-time", "/metadata/landmarks/json", "/metadata/landmarks/text",
                                "/catalog/MorphableModel/modelType", "/color/representer/colorspace"}) {
    if (file.IsDataset(candidate)) {
      strings = file.Info(candidate).scalar ? "scalar strings" : "1-element strings";
      break;
    }
  }
  const bool int32_cells = shape_dialect.cells_dtype == h5::DType::kInt32;
  std::string family = "mixed";
  if (int32_cells && !shape_dialect.scalar_noise && strings != "scalar strings") family = "scalismo";
  if (!int32_cells && shape_dialect.scalar_noise && strings != "1-element strings") family = "statismo C++";
  std::string d = family + ": ";
  d += has_version ? "statismo " + std::to_string(model.version_major) + "." + std::to_string(model.version_minor)
                   : "no /version (read as 0.8)";
  d += std::string(", ") + h5::DTypeName(shape_dialect.cells_dtype) + " cells";
  if (!strings.empty()) d += ", " + strings;
  d += shape_dialect.scalar_noise ? ", scalar noiseVariance" : ", [1] noiseVariance";
  if (shape_dialect.legacy_representer) d += ", legacy reference-mesh representer";
  if (shape_dialect.unscaled) d += ", basis divided by sqrt(variance)";
  if (model.extension) {
    d += std::string("; ") + kModelExtensionFormat + " " + std::to_string(model.extension->version_major) + "." +
         std::to_string(model.extension->version_minor);
  } else {
    d += "; no extension";
  }
  return d;
}

// ------------------------------------------------------------------------------------------ writing

void WriteOneString(h5::File& file, const std::string& path, const std::string& value) {
  file.WriteString(path, value, /*one_element_array=*/true);
}

void WriteBlock(h5::File& file, const PcaBlock& block, const BlockKind& kind) {
  const std::string g = kind.group;
  const std::int64_t n = block.num_vertices();
  const std::int64_t k = block.num_components();
  file.WriteFloat32(g + "/model/mean", block.mean.data(), {3 * n});
  const RowMajorMatrixXf basis = block.basis;
  file.WriteFloat32(g + "/model/pcaBasis", basis.data(), {3 * n, k});
  file.WriteFloat32(g + "/model/pcaVariance", block.variance.data(), {k});
  file.WriteFloat32(g + "/model/noiseVariance", &block.noise_variance, {1});
  WriteOneString(file, g + "/modelinfo/build-time", block.build_time);
  const float dummy_score = 0;  // scalismo writes a [1, 1] placeholder when no scores are kept
  file.WriteFloat32(g + "/modelinfo/scores", &dummy_score, {1, 1});
  file.CreateGroup(g + "/representer");
  file.WriteStringAttribute(g + "/representer", "name", kind.representer);
  file.WriteStringAttribute(g + "/representer", "datasetType", "POLYGON_MESH");
  const RowMajorMatrix3Xf points = block.points;
  file.WriteFloat32(g + "/representer/points", points.data(), {3, n});
  const RowMajorMatrix3Xi cells = block.cells;
  static_assert(sizeof(int) == sizeof(std::int32_t), "cells are written as int32");
  file.WriteInt32(g + "/representer/cells", reinterpret_cast<const std::int32_t*>(cells.data()), {3, cells.cols()});
  if (&kind == &kColorKind) WriteOneString(file, g + "/representer/colorspace", "RGB");
  file.WriteInt32Scalar(g + "/version/majorVersion", 0);
  file.WriteInt32Scalar(g + "/version/minorVersion", 9);
  WriteOneString(file, kind.catalog_entry + std::string("/modelPath"), g);
  WriteOneString(file, kind.catalog_entry + std::string("/modelType"), kind.catalog_type);
}

void WriteExtension(h5::File& file, const ModelFile& model) {
  const ModelExtension& ext = *model.extension;
  const std::int64_t n = model.shape.num_vertices();
  file.CreateGroup("/reanimate");
  file.WriteStringAttribute("/reanimate", "format", kModelExtensionFormat);
  file.WriteInt32Scalar("/reanimate/version/majorVersion", kModelExtensionMajor);
  file.WriteInt32Scalar("/reanimate/version/minorVersion", kModelExtensionMinor);
  file.WriteUInt8("/reanimate/segments/vertexSegment", ext.vertex_segments.data(), {n});
  std::vector<std::string> names;
  for (int s = 0; s < kNumSegments; ++s) names.push_back(SegmentName(static_cast<Segment>(s)));
  file.WriteStrings("/reanimate/segments/names", names);
  const auto write_ids = [&](const std::string& path, const std::vector<std::int32_t>& ids) {
    file.WriteInt32(path, ids.data(), {static_cast<std::int64_t>(ids.size())});
  };
  write_ids("/reanimate/teeth/upperTeethVertices", ext.teeth.upper_teeth_vertices);
  write_ids("/reanimate/teeth/lowerTeethVertices", ext.teeth.lower_teeth_vertices);
  file.WriteInt32Scalar("/reanimate/teeth/chinVertex", ext.teeth.chin_vertex);
  file.WriteFloat32("/reanimate/teeth/lowerTeethOffsetFromChin", ext.teeth.lower_teeth_offset_from_chin_mm.data(), {3});
  write_ids("/reanimate/landmarks/ibug68Vertices", ext.ibug68_vertices);

  const std::int64_t ke = model.expression ? model.expression->num_components() : 0;
  const std::int64_t e = static_cast<std::int64_t>(ext.expression_examples.size());
  std::vector<std::string> labels;
  std::vector<float> coefficients;
  for (const ExpressionExample& example : ext.expression_examples) {
    labels.push_back(example.label);
    coefficients.insert(coefficients.end(), example.coefficients.data(), example.coefficients.data() + ke);
  }
  file.WriteStrings("/reanimate/expressionExamples/labels", labels);
  file.WriteFloat32("/reanimate/expressionExamples/coefficients", coefficients.data(), {e, ke});
  if (!ext.identity_examples.empty()) {
    const std::int64_t ks = model.shape.num_components(), kc = model.color.num_components();
    std::vector<std::string> identity_labels;
    std::vector<float> shape_c, color_c;
    for (const IdentityExample& example : ext.identity_examples) {
      identity_labels.push_back(example.label);
      shape_c.insert(shape_c.end(), example.shape_coefficients.data(), example.shape_coefficients.data() + ks);
      color_c.insert(color_c.end(), example.color_coefficients.data(), example.color_coefficients.data() + kc);
    }
    const std::int64_t p = static_cast<std::int64_t>(identity_labels.size());
    file.WriteStrings("/reanimate/identityExamples/labels", identity_labels);
    file.WriteFloat32("/reanimate/identityExamples/shapeCoefficients", shape_c.data(), {p, ks});
    file.WriteFloat32("/reanimate/identityExamples/colorCoefficients", color_c.data(), {p, kc});
  }
  file.WriteFloat32("/reanimate/stddev/shape", ext.shape_stddev.data(), {ext.shape_stddev.size()});
  file.WriteFloat32("/reanimate/stddev/color", ext.color_stddev.data(), {ext.color_stddev.size()});
  if (model.expression) {
    file.WriteFloat32("/reanimate/stddev/expression", ext.expression_stddev.data(), {ext.expression_stddev.size()});
  }
  const RowMajorMatrix2Xf h_phi = ext.reference_h_phi;
  file.WriteFloat32("/reanimate/reference/hPhi", h_phi.data(), {2, n});

  const Provenance& p = ext.provenance;
  WriteOneString(file, "/reanimate/provenance/toolkitVersion", p.toolkit_version);
  WriteOneString(file, "/reanimate/provenance/gitCommit", p.git_commit);
  WriteOneString(file, "/reanimate/provenance/buildTime", p.build_time);
  WriteOneString(file, "/reanimate/provenance/options", p.options_json);
  std::vector<std::string> paths, hashes;
  for (const Provenance::Input& input : p.inputs) {
    paths.push_back(input.path);
    hashes.push_back(input.sha256);
  }
  file.WriteStrings("/reanimate/provenance/inputs/paths", paths);
  file.WriteStrings("/reanimate/provenance/inputs/sha256", hashes);
}

std::string UtcNowIso8601() {
  // Reproducible builds (https://reproducible-builds.org/specs/source-date-epoch/): the given time.
  std::time_t now = std::time(nullptr);
  if (const char* epoch = std::getenv("SOURCE_DATE_EPOCH"); epoch != nullptr && epoch[0] != '\0') {
    char* end = nullptr;
    errno = 0;
    const long long seconds = std::strtoll(epoch, &end, 10);
    if (errno != 0 || *end != '\0' || seconds < 0 || seconds > 253402300799LL) {  // up to 9999-12-31
      throw OptionsError(std::string("SOURCE_DATE_EPOCH: is \"") + epoch +
                         "\"; must be whole seconds since 1970-01-01 (0..253402300799)");
    }
    now = static_cast<std::time_t>(seconds);
  }
  std::tm utc{};
  gmtime_r(&now, &utc);
  char buffer[32];
  std::strftime(buffer, sizeof(buffer), "%Y-%m-%dT%H:%M:%SZ", &utc);
  return buffer;
}

nlohmann::json SummarizeBlock(const PcaBlock& block) {
  nlohmann::json j;
  j["components"] = block.num_components();
  j["vertices"] = block.num_vertices();
  j["triangles"] = block.cells.cols();
  j["statismo_version"] = std::to_string(block.version_major) + "." + std::to_string(block.version_minor);
  j["representer"] = block.representer_name;
  j["noise_variance"] = block.noise_variance;
  if (block.variance.size() > 0) {
    j["largest_stddev"] = std::sqrt(block.variance.maxCoeff());
    j["total_variance"] = block.variance.cast<double>().sum();
  }
  return j;
}

}  // namespace

void CheckModel(const ModelFile& model, const std::string& display_path) {
  int n = -1;
  CheckBlock(model.shape, "/shape", display_path, &n);
  CheckBlock(model.color, "/color", display_path, &n);
  if (model.expression) CheckBlock(*model.expression, "/expression", display_path, &n);
  for (size_t i = 0; i < model.landmarks.size(); ++i) {
    if (!model.landmarks[i].coordinates.allFinite()) {
      throw FormatError(display_path, "/metadata/landmarks/json[" + std::to_string(i) + "].coordinates",
                        "finite numbers", "a NaN or infinity");
    }
  }
  if (model.extension) CheckExtension(model, display_path);
}

ModelFile ReadModelFile(const std::string& path) {
  h5::File file = h5::File::OpenRead(path);
  SchemaDims dims;
  CheckHdf5AgainstSchema(file, SchemaList("nodes"), &dims);

  ModelFile model;
  const bool has_version = file.Exists("/version");
  if (has_version) {
    ReadVersion(file, "", &model.version_major, &model.version_minor);
  } else {
    model.version_major = 0;  // statismo's assumption for unversioned files
    model.version_minor = 8;
  }
  BlockDialect shape_dialect, other_dialect;
  model.shape = ReadBlock(file, kShapeKind, model.version_major, model.version_minor, &dims, &shape_dialect);
  model.color = ReadBlock(file, kColorKind, model.version_major, model.version_minor, &dims, &other_dialect);
  if (file.Exists("/expression")) {
    model.expression =
        ReadBlock(file, kExpressionKind, model.version_major, model.version_minor, &dims, &other_dialect);
  }
  if (file.Exists("/metadata/landmarks/json")) {
    model.landmarks = ParseLandmarksJson(file, "/metadata/landmarks/json", file.ReadString("/metadata/landmarks/json"));
  } else if (file.Exists("/metadata/landmarks/text")) {
    model.landmarks = ParseLandmarksText(file, "/metadata/landmarks/text", file.ReadString("/metadata/landmarks/text"));
  }
  if (file.Exists("/reanimate")) model.extension = ReadExtension(file, model);
  model.dialect = DescribeDialect(file, has_version, model, shape_dialect);
  CheckModel(model, path);
  return model;
}

void ValidateModelFile(const std::string& path) { (void)ReadModelFile(path); }

void WriteModelFile(const ModelFile& model, const std::string& path) {
  CheckModel(model, path);  // refuse before anything is created
  AtomicFile out(path);
  {
    h5::File file = h5::File::Create(out.temp_path(), path);
    file.WriteInt32Scalar("/version/majorVersion", 0);
    file.WriteInt32Scalar("/version/minorVersion", 9);
    WriteOneString(file, "/catalog/MorphableModel/modelPath", "/");
    WriteOneString(file, "/catalog/MorphableModel/modelType", "CUSTOM_MODEL");
    WriteBlock(file, model.shape, kShapeKind);
    WriteBlock(file, model.color, kColorKind);
    if (model.expression) WriteBlock(file, *model.expression, kExpressionKind);
    nlohmann::json landmarks = nlohmann::json::array();
    for (const ModelLandmark& lm : model.landmarks) {
      nlohmann::json entry;
      entry["id"] = lm.id;
      entry["coordinates"] = {static_cast<double>(lm.coordinates.x()), static_cast<double>(lm.coordinates.y()),
                              static_cast<double>(lm.coordinates.z())};
      if (!lm.description.empty()) entry["description"] = lm.description;
      landmarks.push_back(entry);
    }
    WriteOneString(file, "/metadata/landmarks/json", landmarks.dump());
    if (model.extension) WriteExtension(file, model);
    file.Close();
  }
  out.Commit();
}

Eigen::VectorXf StandardDeviations(const PcaBlock& block) { return block.variance.cwiseMax(0.0f).cwiseSqrt(); }

Provenance MakeProvenance(const std::vector<std::string>& input_paths, const std::string& options_json,
                          const std::string& git_commit) {
  Provenance p;
  p.toolkit_version = MM_TOOLKIT_VERSION;
  p.git_commit = git_commit.empty() ? "unknown" : git_commit;
  p.build_time = UtcNowIso8601();
  p.options_json = options_json;
  for (const std::string& input : input_paths) p.inputs.push_back({input, Sha256FileHex(input)});
  return p;
}

nlohmann::json SummarizeModel(const ModelFile& model) {
  nlohmann::json j;
  j["format"] = "model";
  j["dialect"] = model.dialect;
  j["statismo_version"] = std::to_string(model.version_major) + "." + std::to_string(model.version_minor);
  j["vertices"] = model.shape.num_vertices();
  j["triangles"] = model.shape.cells.cols();
  j["shape"] = SummarizeBlock(model.shape);
  j["color"] = SummarizeBlock(model.color);
  j["expression"] = model.expression ? SummarizeBlock(*model.expression) : nlohmann::json(nullptr);
  j["landmarks"] = model.landmarks.size();
  if (!model.extension) {
    j["extension"] = nullptr;
    return j;
  }
  const ModelExtension& ext = *model.extension;
  nlohmann::json e;
  e["format"] = kModelExtensionFormat;
  e["version"] = std::to_string(ext.version_major) + "." + std::to_string(ext.version_minor);
  nlohmann::json segments = nlohmann::json::object();
  for (int s = 0; s < kNumSegments; ++s) {
    segments[SegmentName(static_cast<Segment>(s))] =
        std::count(ext.vertex_segments.begin(), ext.vertex_segments.end(), static_cast<std::uint8_t>(s));
  }
  e["segment_vertices"] = segments;
  e["upper_teeth_vertices"] = ext.teeth.upper_teeth_vertices.size();
  e["lower_teeth_vertices"] = ext.teeth.lower_teeth_vertices.size();
  e["chin_vertex"] = ext.teeth.chin_vertex;
  e["ibug68_on_mesh"] =
      std::count_if(ext.ibug68_vertices.begin(), ext.ibug68_vertices.end(), [](std::int32_t id) { return id >= 0; });
  e["expression_examples"] = ext.expression_examples.size();
  e["identity_examples"] = ext.identity_examples.size();
  nlohmann::json labels = nlohmann::json::array();
  for (const ExpressionExample& example : ext.expression_examples) labels.push_back(example.label);
  e["expression_labels"] = labels;
  e["toolkit_version"] = ext.provenance.toolkit_version;
  e["git_commit"] = ext.provenance.git_commit;
  e["build_time"] = ext.provenance.build_time;
  e["inputs"] = ext.provenance.inputs.size();
  j["extension"] = e;
  return j;
}

}  // namespace mm
