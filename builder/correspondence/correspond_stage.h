// The correspondence stage of `mm-build correspond` (seed paper section 2.3): matches a set of scans to a
// reference scan, in batches by similarity (from the dataset manifest, or automatically by the direct
// flow's remaining eq. (4) cost), batch 1 directly and the later batches by bootstrapping; writes one
// correspondence file per scan (formats/correspondence_file.h), so the stage can be sharded, and, where the
// scans' ground truth exists (synthetic scanner), DIR/report.json with the measured errors.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "builder/correspondence/correspondence.h"

namespace mm {

struct CorrespondStageOptions {
  ScanFlowOptions flow;
  ReferenceMeshOptions mesh;
  BootstrapOptions bootstrap;
  // Scans of another subject than the reference's (scan subject_id) use ScanFlowOptions::CrossSubject(),
  // and when bootstrapped the last flow of BootstrapOptions::CrossSubject() (from the rendered approximation).
  bool cross_subject_preset = true;
  int batches = 3;                // automatic batching: number of batches (ignored with a manifest). Range >= 1.
  bool bootstrap_enabled = true;  // false: every scan is matched directly
  // A bootstrapped match replaces the direct one unless its colour residual at the vertices exceeds this
  // multiple (dimensionless ratio) of the direct one's (a failed approximation). Range (0, inf); why 1.25:
  // docs/CORRESPONDENCE.md, "Why the defaults are what they are".
  double bootstrap_acceptance = 1.25;
  bool write_flow = false;     // store the dense flow in each file
  bool write_previews = true;  // DIR/previews/<scan>.png: mesh lines on the scan, error heat map
  int threads = 2;             // scans matched at the same time, threads. Range >= 1.
  // Resumable work (mm-build): every match (direct, and bootstrapped with the keys of the matches its
  // space was built from) is stored in cache_dir under the SHA-256 of the reference's and the scan's
  // content, the kind of match and `cache_salt`, and read back instead of recomputed when present. The
  // caller puts into the salt whatever else the result depends on (options, code version). Matches are
  // always used as read back from their file, so a resumed stage gives exactly what an uninterrupted one
  // gives. Empty = no cache.
  std::string cache_dir;
  std::string cache_salt;
  // Throws OptionsError "CorrespondStageOptions.field = value: rule" (flow's, mesh's, bootstrap's nested).
  void Check() const;
};

struct StageScanReport {
  std::string scan_path, output_path, label;
  int batch = 1;
  std::string method;
  double seconds = 0;
  double measured_fraction = 0;
  bool has_truth = false;
  double mean_mm = 0, p95_mm = 0;  // of the written match
  int truth_vertices = 0;          // vertices evaluated
  // Later batches: both matches measured (compared = true) and the GT-free colour residuals that chose one.
  bool compared = false;
  double direct_mean_mm = 0, direct_p95_mm = 0, bootstrap_mean_mm = 0, bootstrap_p95_mm = 0;
  double direct_color_residual = 0, bootstrap_color_residual = 0;
  bool from_cache = false;  // the written match was read from CorrespondStageOptions::cache_dir
  // The scan's matches (the direct one; for a later batch also the bootstrapped one) read from the cache
  // and computed: a resumed build reports every cache entry it reused.
  int matches_reused = 0, matches_computed = 0;
};

struct StageReport {
  std::vector<StageScanReport> scans;
  double seconds = 0;
  std::string ToJson() const;
};

// `progress` gets one line per finished scan. Throws FormatError for unreadable inputs.
StageReport RunCorrespondStage(const std::string& reference_path, const std::vector<std::string>& scan_paths,
                               const std::string& out_dir, const CorrespondStageOptions& options,
                               const std::function<void(const std::string&)>& progress = nullptr);

// The synthetic scanner's ground truth of a scan file, if its dataset has one: DATASET/ground-truth/<path
// relative to DATASET, .exr replaced by .mmgt>, where DATASET is the nearest parent with a manifest.json.
// Empty when there is none.
std::string FindGroundTruth(const std::string& scan_path);

}  // namespace mm
