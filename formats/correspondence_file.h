// The result (HDF5) of matching one scan to the reference scan (seed paper section 2.3): for every vertex
// of the reference mesh, where the flow (h, phi) -> (h', phi') puts it on the matched scan and the shape and
// texture vectors S_i, T_i (eqs. (2), (3)) sampled there; optionally the dense flow itself and an error
// against ground truth. One file per scan, so that the correspondence stage can be sharded across machines
// and the model builder only collects files. Both scans are named by path and content hash.
// Layout: schemas/correspondence.md; machine-readable: schemas/correspondence.schema.json.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace mm {

namespace h5 {
class File;
}

inline constexpr const char* kCorrespondenceFormat = "mm-correspondence";
inline constexpr int kCorrespondenceMajor = 1;
inline constexpr int kCorrespondenceMinor = 0;

// How the correspondence was computed.
struct CorrespondenceStats {
  // "mm-flow" (builder/correspondence/optical_flow.h, eq. (4) directly), "bootstrap" (flow from the closest linear
  // combination of the model, batches 2 and 3 of section 2.3), "dis" or "farneback" (grey-level optical
  // flow baselines).
  std::string method = "mm-flow";
  double seconds = 0;               // wall-clock time of the match, >= 0
  double final_cost = 0;            // final mean weighted eq. (4) over pixels valid in both scans, >= 0
  double measured_fraction = 0;     // (number of measured == 1) / N; must agree with `measured` within 1e-9
  std::string options_json = "{}";  // the matcher's options, a JSON object
};

// Error of the correspondence against ground truth (synthetic scans, builder/correspondence/correspondence_truth.h).
struct CorrespondenceEvaluation {
  double mean_mm = 0;  // mean 3D distance between matched and true positions over the evaluated vertices
  double p95_mm = 0;   // its 95th percentile
  int count = 0;       // number of evaluated vertices, >= 1
};

// Pixel positions are (row, col) with pixel centres at integers, row 0 at the top (formats/scan.h); rows lie
// in [0, height), columns in [0, width) (the azimuth is periodic: columns are stored reduced modulo width,
// see WrapColumn).
struct CorrespondenceFile {
  std::string reference_path;    // reference scan file as given to the matcher
  std::string reference_sha256;  // SHA-256 of its bytes, 64 lowercase hex digits (formats/sha256.h)
  int reference_height = 0;      // H: rows of the reference scan, 1..4096
  int reference_width = 0;       // W: columns of the reference scan, 1..4096
  std::string scan_path;         // matched scan file
  std::string scan_sha256;
  int scan_height = 0;     // HS: rows of the matched scan, 1..4096
  int scan_width = 0;      // WS: columns of the matched scan, 1..4096
  std::string scan_label;  // expression label: viseme ("aa"), series step ("open-3") or "neutral"; may be empty
  std::string subject_id;  // may be empty

  // One column per reference-mesh vertex (N >= 1), in the reference mesh's vertex order. Column-major
  // 2 x N / 3 x N is exactly the row-major [N, 2] / [N, 3] layout of the file.
  Eigen::Matrix2Xf reference_pixel;    // 2 by #N: (row, col) on the reference scan, rows in [0, H), cols in [0, W)
  Eigen::Matrix2Xf scan_pixel;         // 2 by #N: (row, col) on the matched scan, rows in [0, HS), cols in [0, WS)
  Eigen::Matrix3Xf shape_mm;           // 3 by #N: x, y, z in the matched scan's frame, mm (S_i, eq. (2))
  Eigen::Matrix3Xf color;              // 3 by #N: r, g, b, linear 0..1 (T_i, eq. (3))
  std::vector<std::uint8_t> measured;  // #N: 1 = sampled from the scan, 0 = filled in from neighbours

  // Reference-mesh triangles, 3 by #T vertex indices in [0, N), counter-clockwise seen from outside.
  // Optional (0 columns = not stored): the reference's own correspondence file carries them.
  Eigen::Matrix3Xi triangles = Eigen::Matrix3Xi(3, 0);

  // Optional dense flow on the reference scan's pixels, row-major #H*#W each (all empty = not stored):
  // reference pixel (i, j) maps to (i + d_row, j + d_col) on the matched scan, columns modulo WS.
  std::vector<float> flow_d_row, flow_d_col;
  std::vector<float> flow_confidence;  // >= 0; 0 where nothing constrained the flow locally

  CorrespondenceStats stats;
  std::optional<CorrespondenceEvaluation> evaluation;  // only when the scan had ground truth

  // Version of the toolkit that wrote the file. Set by ReadCorrespondenceFile; WriteCorrespondenceFile
  // ignores it and stores its own version (provenance of each shard).
  std::string toolkit_version;

  int num_vertices() const { return static_cast<int>(reference_pixel.cols()); }
  bool has_flow() const { return !flow_d_row.empty() || !flow_d_col.empty() || !flow_confidence.empty(); }
};

// Reads and validates: /format and the major version first (another major is rejected before anything
// else), then the extents H, W, HS, WS, then every node of schemas/correspondence.schema.json (presence,
// dtype, shape with consistent symbols N, T, H, W, enums, finite values and ranges), then the rules the
// generic checker does not know: SHA-256 syntax, pixel positions within the scans, triangle indices < N,
// measured_fraction consistent with /vertices/measured, options a JSON object. Throws FormatError
// "FILE: ITEM: expected X, found Y" naming the HDF5 path (and the element index for values).
CorrespondenceFile ReadCorrespondenceFile(const std::string& path);
void ValidateCorrespondenceFile(const std::string& path);

// Writes atomically, then validates the written file with the same checks as ReadCorrespondenceFile before
// it is renamed into place: an invalid CorrespondenceFile throws FormatError naming `path` and the item, and
// leaves no file. /triangles is written only when `triangles` has columns, /flow only when has_flow() (then
// each flow vector must hold H*W values), /evaluation only when `evaluation` is set.
void WriteCorrespondenceFile(const CorrespondenceFile& correspondence, const std::string& path);

// For mm-inspect: both scans (path, hash, size), label, subject, vertex and triangle counts, measured
// fraction, method, time, cost, whether the flow is stored, the evaluation, the writing toolkit.
nlohmann::json SummarizeCorrespondence(const CorrespondenceFile& correspondence);

// True when `file`'s /format is the string "mm-correspondence" (format detection in mm-inspect; never
// throws: a damaged /format gives false).
bool IsCorrespondenceFile(const h5::File& file);

// `col` reduced into [0, width) (the azimuth is periodic); guards against fmod's rounding to `width`.
// A non-finite `col` or a width < 1 is returned unchanged, for the validator to report.
float WrapColumn(float col, int width);

}  // namespace mm
