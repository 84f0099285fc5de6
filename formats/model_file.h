// The model file (HDF5): the Basel "MoMo"/statismo layout (/shape, /color, /expression, /catalog,
// /version, /metadata/landmarks/json) plus one extension group, /reanimate, with everything the seed paper
// needs beyond it. Layout: schemas/model.md; machine-readable: schemas/model.schema.json.
//
// The same reader loads Basel Face Model files (2009, 2017, 2019) in both dialects.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace mm {

// Name and version of our extension group. A reader rejects a newer major version.
inline constexpr const char* kModelExtensionFormat = "mm-reanimate-model";
inline constexpr int kModelExtensionMajor = 1;
inline constexpr int kModelExtensionMinor = 1;  // 1.1 added the optional identity examples

// One PCA block of eq. (5): instance = mean + basis * coefficients. Basis columns are orthonormal
// (statismo >= 0.9); a coefficient c_i has prior standard deviation sqrt(variance_i).
struct PcaBlock {
  Eigen::VectorXf mean;      // #3N: x,y,z (mm) or r,g,b (0..1) interleaved; expression: per-vertex offsets
  Eigen::MatrixXf basis;     // #3N by #K, orthonormal columns
  Eigen::VectorXf variance;  // #K eigenvalues (not standard deviations)
  float noise_variance = 0;
  std::string build_time;  // modelinfo/build-time, free text
  // The reference mesh of the representer.
  Eigen::Matrix3Xf points;                   // 3 by #N, mm
  Eigen::Matrix3Xi cells;                    // 3 by #T vertex ids, counter-clockwise seen from outside
  std::string representer_name;              // e.g. "gravis::MeshShapeRepresenter"
  int version_major = 0, version_minor = 9;  // <m>/version

  int num_vertices() const { return static_cast<int>(mean.size() / 3); }
  int num_components() const { return static_cast<int>(basis.cols()); }
};

struct ModelLandmark {
  std::string id;
  Eigen::Vector3f coordinates = Eigen::Vector3f::Zero();  // mm, model frame
  std::string description;
};

// Per-vertex segment labels (seed paper figure 3).
enum class Segment : std::uint8_t {
  kSkin = 0,
  kLips = 1,
  kMouthInterior = 2,
  kUpperTeeth = 3,
  kLowerTeeth = 4,
  kEyes = 5
};
inline constexpr int kNumSegments = 6;
const char* SegmentName(Segment segment);  // "skin", "lips", "mouth_interior", "upper_teeth", "lower_teeth", "eyes"

// Section 2.4: upper teeth move with the head; lower teeth are translated with a chin vertex.
struct TeethRig {
  std::vector<std::int32_t> upper_teeth_vertices;
  std::vector<std::int32_t> lower_teeth_vertices;
  std::int32_t chin_vertex = -1;
  Eigen::Vector3f lower_teeth_offset_from_chin_mm = Eigen::Vector3f::Zero();  // in the reference scan
};

// One expression scan of section 2.1: a viseme name ("aa", "PP", ...) or a series step ("open-3").
struct ExpressionExample {
  std::string label;
  Eigen::VectorXf coefficients;  // #K_expression, gamma of eq. (5)
};

// One neutral identity scan of section 2.5 (the set P): its shape and colour coefficients alpha, beta of
// eq. (5). With all p - 1 components kept, mean + basis * coefficients is the example itself, so the
// analysis of section 2.5 (mm-analyze) can recover the set P from the model file. Optional (extension 1.1).
struct IdentityExample {
  std::string label;                   // e.g. the scan's name, "id-007"
  Eigen::VectorXf shape_coefficients;  // #K_shape
  Eigen::VectorXf color_coefficients;  // #K_color
};

struct Provenance {
  std::string toolkit_version;
  std::string git_commit;
  std::string build_time;  // ISO 8601, UTC
  std::string options_json;
  struct Input {
    std::string path;
    std::string sha256;
  };
  std::vector<Input> inputs;
};

// Everything in /reanimate.
struct ModelExtension {
  int version_major = kModelExtensionMajor, version_minor = kModelExtensionMinor;
  std::vector<std::uint8_t> vertex_segments;  // #N, values of Segment
  TeethRig teeth;
  std::vector<std::int32_t> ibug68_vertices;  // 68 vertex ids in iBUG order (-1: not on the mesh)
  std::vector<ExpressionExample> expression_examples;
  std::vector<IdentityExample> identity_examples;                 // may be empty (files of extension 1.0 have none)
  Eigen::VectorXf shape_stddev, color_stddev, expression_stddev;  // per component, sqrt of variance
  Eigen::Matrix2Xf reference_h_phi;  // 2 by #N: h (mm) and phi (radians) of each reference vertex
  Provenance provenance;
};

struct ModelFile {
  int version_major = 0, version_minor = 9;  // /version (statismo)
  PcaBlock shape;
  PcaBlock color;
  std::optional<PcaBlock> expression;
  std::vector<ModelLandmark> landmarks;     // /metadata/landmarks/json
  std::optional<ModelExtension> extension;  // absent in Basel files
  // Set by the reader: which dialect the file was in (for mm-inspect).
  std::string dialect;
};

// Reads and validates (against schemas/model.schema.json, then the semantic checks of schemas/model.md).
// Basis columns of version-0.8 (or unversioned) files are divided by sqrt(variance). Throws FormatError.
// The version fields of ModelFile and PcaBlock keep what the file says (0.8 when it has no /version).
ModelFile ReadModelFile(const std::string& path);

// Validates without keeping the data; throws FormatError.
void ValidateModelFile(const std::string& path);

// Writes atomically in the scalismo dialect (int32 cells, 1-element strings, [1] noiseVariance, v0.9).
// Throws FormatError (also for a model that would not pass validation). The statismo version written is
// always 0.9 (the in-memory basis is orthonormal whatever version it was read from); the extension is
// written with kModelExtensionMajor.kModelExtensionMinor; representer names are the canonical ones of each block
// (PcaBlock::representer_name reports what a file had, e.g. a legacy name, and is not written back).
void WriteModelFile(const ModelFile& model, const std::string& path);

// The semantic checks of schemas/model.md on an in-memory model (sizes agree across blocks, finite values,
// cell and vertex ids in range, orthonormal basis, stddev == sqrt(variance), ...). `display_path` names the
// file in the FormatError; items are the HDF5 paths the data is stored under (e.g. "/shape/model/pcaBasis").
void CheckModel(const ModelFile& model, const std::string& display_path);

// Tolerances of the semantic checks (documented in schemas/model.md).
inline constexpr double kOrthonormalTolerance = 1e-3;     // max |B^T B - I| entry, statismo >= 0.9
inline constexpr double kStddevRelativeTolerance = 1e-4;  // |stddev - sqrt(variance)| / max(1, sqrt(variance))

// Per-component prior standard deviations sqrt(variance) of a block (sigma of eq. (8)).
Eigen::VectorXf StandardDeviations(const PcaBlock& block);

// Provenance for a model built now: toolkit version of this build, the UTC time, each input's SHA-256.
// Throws FormatError when an input cannot be read.
Provenance MakeProvenance(const std::vector<std::string>& input_paths, const std::string& options_json,
                          const std::string& git_commit);

// Figures for `mm-inspect`: vertices, triangles, components per block, statismo version, dialect,
// landmark count and, when present, the extension (version, segment sizes, teeth, iBUG-68 coverage,
// expression example labels, provenance).
nlohmann::json SummarizeModel(const ModelFile& model);

}  // namespace mm
