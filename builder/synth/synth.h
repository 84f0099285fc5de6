// The synthetic dataset of docs/SYNTH.md, laid out like seed paper section 2.1: one subject with 35 labelled
// expression scans, p neutral identities, the teeth of the two teeth scans as meshes (section 2.4), and,
// kept apart for tests, the ground truth of every scan. Everything follows from one seed: two runs with
// the same options give byte-identical files.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "builder/synth/head_model.h"
#include "builder/synth/scanner.h"

namespace mm {

struct SynthOptions {
  std::uint64_t seed = 1;
  int identities = 10;  // neutral identities (the paper has 200), 0..10000
  bool write_ground_truth = true;
  bool write_previews = true;
  double head_motion_deg = 0.8;  // standard deviation of the head rotation about each axis, 0..10
  double head_motion_mm = 1.0;   // standard deviation of the head translation per axis, 0..20
  ScannerOptions scanner;
  HeadMeshOptions mesh;
  std::vector<std::string> only;  // scan names ("expressions/aa", "identities/id-003") to make; empty = all
  void Check() const;             // throws OptionsError
};

struct SynthScanSpec {
  std::string name;             // "expressions/<label>" or "identities/id-XXX": file stem under the output folder
  std::string kind;             // "expression" or "identity"
  std::string label;            // expression label (head_model.h StandardExpressions) or "neutral"
  std::string subject_id;       // "subject" or "id-XXX"
  std::string expression_kind;  // viseme, open, width, teeth, neutral
  int series_step = 0;
  int batch = 0;  // correspondence batch of section 2.3 (expressions), 0 for identities
  HeadIdentity identity;
  HeadExpression expression;
  RigidMotion motion;
  std::uint64_t noise_seed = 0;
};

// All scans of the dataset, in order (expressions first), with their seeds and parameters.
std::vector<SynthScanSpec> PlanDataset(const SynthOptions& options);

struct SynthScan {
  SynthScanSpec spec;
  ScanResult result;
};
SynthScan SynthesizeScan(const SynthScanSpec& spec, const SynthOptions& options);

// Ground-truth files (.mmgt): formats/ground_truth.h (ReadGroundTruth, WriteGroundTruth).

struct SynthReport {
  int scans = 0;
  std::vector<std::string> files;  // written files, relative to the output folder
};
// Writes the dataset under `out_dir` (created if needed). `progress` receives one line per step.
SynthReport GenerateDataset(const SynthOptions& options, const std::string& out_dir,
                            const std::function<void(const std::string&)>& progress = nullptr);

// Writes a mesh with vertex colours as Wavefront OBJ ("v x y z r g b"), atomically.
void WriteObjWithColors(const TriMesh& mesh, const std::string& path, const std::string& comment);

}  // namespace mm
