// Building the morphable model from corresponded scans (seed paper sections 2.3 to 2.5), the pipeline of
// `mm-build SCANS/ -o model.h5`:
//
//   scans (EXR, or meshes -> ingest) -> correspond expressions to their reference (optical flow,
//   bootstrapping) and identities to theirs -> align every head on its upper face (absolute orientation,
//   section 2.4) -> teeth from the two teeth scans, inner mouth surface -> identities resampled into the
//   expression reference's format through the closed-mouth scan (section 2.5), teeth behind their lips ->
//   PCA of identities and of mouth configurations, kept separate -> ModelFile (formats/model_file.h).
//
// Every per-scan match is cached by content (CorrespondStageOptions::cache_dir), so an interrupted build
// resumes without redoing finished scans, and the per-scan direct matches can run as separate jobs
// (RunScanJob) before the assembly.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "builder/core/procrustes.h"
#include "builder/correspondence/correspond_stage.h"
#include "formats/model_file.h"

namespace mm {

struct ModelBuildOptions {
  CorrespondStageOptions correspond;  // both correspondence stages (expressions; identities)
  // Scan files, relative to the scans folder. "" = the manifest's suggestion, else expressions/open-2.*
  // (an intermediate mouth configuration, section 2.2).
  std::string expression_reference;
  // "" = the first identity scan by name (the closed-mouth reference of personality space, section 2.5).
  std::string identity_reference;
  std::string closed_label = "closed";  // the closed-mouth expression scan that links the two spaces
  std::string teeth_upper_label = "teeth-upper", teeth_lower_label = "teeth-lower";
  // Where the per-scan results live ("" is not allowed; mm-build uses OUTPUT.work).
  std::string work_dir;
  // A scan that cannot be read (or ingested) is reported by name and left out (true) or stops the build.
  bool skip_bad_scans = false;
  // Alignment (section 2.4): vertices of the reference at least this far above the lip line and within
  // this azimuth of the face's centre (the forehead, eyes and nose) define each head's pose. mm and
  // degrees, ranges > 0.
  double upper_face_above_lip_line_mm = 25.0;
  double upper_face_max_azimuth_deg = 60.0;
  // Height of that band: up to upper_face_above_lip_line_mm + this above the lip line (the top of the
  // forehead, not the hair). mm, > 0.
  double upper_face_height_mm = 90.0;
  // Trimmed fit of the alignment (AlignOnSubset): refitted this many times without the vertices whose
  // residual exceeds factor times the median residual, but never below the floor (mm). Ranges >= 0, > 0, >= 0.
  int alignment_trim_rounds = 3;
  double alignment_trim_median_factor = 2.5;
  double alignment_trim_min_residual_mm = 0.3;
  // Inner mouth surface (section 2.4): rings from the inner lip edge back to the pharynx. Ranges >= 1, > 0.
  int inner_mouth_rings = 6;
  double inner_mouth_depth_mm = 40.0;
  // How far the cavity narrows towards the throat: its back ring lies this fraction of the way from the
  // lip loop to the loop's centre. Range [0, 1].
  double inner_mouth_narrowing = 0.5;
  // The inner mouth's triangles face a point this far in front (+z) of the lip loop's centre. mm, > 0.
  double inner_mouth_facing_point_mm = 20.0;
  // Closed lips (beyond the paper): in every expression example whose scan shows no mouth opening, and in
  // every identity (neutral faces, joined through the closed-mouth example: section 2.5), the two chains
  // of the inner lip edge are brought together, each vertex halfway to the other chain, and the lips
  // around them follow with a weight falling smoothly to 0 at this distance from the edge. The
  // correspondence of the lightly parted reference leaves them 2 to 5 mm apart on closed scans. mm, >= 0
  // (0: off).
  double lip_seam_radius_mm = 6.0;
  bool close_identity_lips = true;
  // Landmarks on the reference's midline (mesh vertices within this many mesh steps, correspond.mesh.step_px
  // pixels each, of the centre column): the chin tip is the most forward one this far below the lip line,
  // the nose tip the most forward one this far above it. Steps > 0; mm, min < max.
  double midline_half_width_steps = 1.5;
  double chin_min_below_lip_line_mm = 15.0, chin_max_below_lip_line_mm = 45.0;
  double nose_min_above_lip_line_mm = 10.0, nose_max_above_lip_line_mm = 70.0;
  // The mouth landmarks (corners, lip-line centre) are the nearest mesh vertices within this many grid
  // cells (rings of correspond.mesh.step_px pixels) of the segmented positions. Range >= 0.
  int landmark_search_radius_cells = 4;
  // Identities resampled into the expression reference's format (section 2.5): where the grid cell is
  // incomplete, from the nearest identity-mesh vertex within this many grid cells. Range >= 0.
  int identity_resample_radius_cells = 4;
  // Teeth behind the closed lips (section 2.5): a teeth vertex is kept when it lies at least
  // teeth_hidden_margin_mm behind the closed example's skin, seen along -z on a grid of
  // teeth_occlusion_cell_mm cells over the teeth's bounding box grown by teeth_occlusion_padding_mm.
  // mm, >= 0, > 0, >= 0.
  double teeth_hidden_margin_mm = 0.5;
  double teeth_occlusion_cell_mm = 0.25;
  double teeth_occlusion_padding_mm = 2.0;
  // The 68 iBUG feature points (builder/model/ibug68.h): a hand annotation of the expression reference scan
  // (formats/landmarks.h, pixels of its texture image, any subset of the 68), each point mapped to the
  // nearest face vertex. "" = REFERENCE.landmarks.json beside the reference scan when there is one
  // (mm-synth writes it; REFERENCE = the scan's path without .exr), else none: the model then knows only
  // the points the builder finds itself (mouth corners, inner lip centres, chin, nose tip). A path as
  // given (absolute, or relative to the working directory). Neither this nor the next option changes a
  // match: they are not part of the cache key (ToJson), only of the model's provenance.
  std::string reference_landmarks;
  // An annotated point farther than this from every face vertex is left off the mesh (-1). mm, > 0.
  double reference_landmark_max_distance_mm = 5.0;
  // Use only the first this many identity scans (by name; 0 = all). Range >= 0; a build needs >= 2.
  int max_identities = 0;
  // Components kept (0 = all: p - 1 for identities, m - 1 for expressions). Range >= 0.
  int max_identity_components = 0;
  int max_expression_components = 0;
  // Throws OptionsError ("ModelBuildOptions.FIELD = VALUE: RULE", formats/options.h).
  void Check() const;
  // The options that change a match, for the provenance and the cache key.
  nlohmann::json ToJson() const;
  // ToJson with the reference landmark options: the model's provenance.
  nlohmann::json ProvenanceJson() const;
};

// The scans of a build, as files (meshes already ingested into work_dir/ingested).
struct BuildInputs {
  std::string scans_dir;
  std::string expression_reference, identity_reference, closed, teeth_upper, teeth_lower;
  std::vector<std::string> expressions;  // all expression scans, the reference included
  std::vector<std::string> identities;   // all identity scans, their reference included
  std::string reference_landmarks;       // the reference scan's annotation of the iBUG points, "" = none
  std::vector<std::string> skipped;      // "FILE: reason" of the scans left out (skip_bad_scans)
  // Jobs for RunScanJob: expressions, then identities.
  int num_jobs() const { return static_cast<int>(expressions.size() + identities.size()); }
};

// Finds the scans: from the synthetic scanner's manifest.json when there is one, else from the folders
// SCANS/expressions and SCANS/identities (*.exr; *.ply, *.obj, optionally .gz, are ingested first, once).
// Throws FormatError naming the file of a bad scan (unless skip_bad_scans) and when a required scan
// (reference, closed, teeth) is missing.
BuildInputs DiscoverInputs(const std::string& scans_dir, const ModelBuildOptions& options);

struct BuildStageTime {
  std::string name;
  double seconds = 0;
};

// Section 2.4: the pose found for one expression scan.
struct ExampleAlignment {
  std::string scan_path, label;
  SimilarityTransform to_reference;  // scan frame -> reference frame
  double rms_mm = 0;                 // upper-face residual
};

struct ModelBuildReport {
  std::vector<BuildStageTime> stages;
  std::vector<ExampleAlignment> alignments;  // per expression scan, in the stage's order
  StageReport expression_stage, identity_stage;
  std::vector<std::string> skipped;
  int expressions = 0, identities = 0;
  int vertices = 0, triangles = 0;
  int face_vertices = 0, inner_mouth_vertices = 0, upper_teeth_vertices = 0, lower_teeth_vertices = 0;
  int upper_face_vertices = 0;
  int teeth_vertices_dropped = 0;   // extracted teeth vertices not hidden behind the closed lips
  int lip_seams_closed = 0;         // expression examples whose scan shows closed lips (lip_seam_radius_mm)
  double lip_seam_mean_gap_mm = 0;  // their inner lip edges' mean distance before closing
  double alignment_rms_mm = 0;      // mean over expressions of the upper-face residual after alignment
  // The reference scan's iBUG annotation (ModelBuildOptions::reference_landmarks): points in the file,
  // points on the mesh, and the distance from the annotated surface point to its vertex (mm).
  std::string reference_landmarks;
  int landmarks_annotated = 0, landmarks_on_mesh = 0;
  double landmark_mean_distance_mm = 0, landmark_max_distance_mm = 0;
  int ibug68_vertices = 0;  // iBUG points the model knows (from the annotation or found by the builder)
  double seconds = 0;
  std::string Summary() const;  // a few lines for people
  nlohmann::json ToJson() const;
};

// One step of progress: `done` of `total` units (scans) of `stage` finished.
struct BuildProgress {
  std::string stage;
  int done = 0, total = 0;
  std::string message;
};
using BuildProgressCallback = std::function<void(const BuildProgress&)>;

// Runs the whole pipeline. Throws FormatError / OptionsError with one-line messages.
ModelFile BuildModel(const BuildInputs& inputs, const ModelBuildOptions& options, ModelBuildReport* report = nullptr,
                     const BuildProgressCallback& progress = nullptr);

// The per-scan stage as a separate job (one per scan, e.g. one task of a Slurm array): the direct match of
// scan `job` (0 <= job < inputs.num_jobs()) to its reference, into the cache. A later BuildModel with the
// same inputs and options finds it there.
void RunScanJob(const BuildInputs& inputs, const ModelBuildOptions& options, int job);

// ---- the steps, exposed for tests ---------------------------------------------------------------------

// Section 2.4: the rigid motion (scan frame -> reference frame) that best maps `points` (3 by #N, one
// example in the reference's vertex order) onto `reference_points` over the vertices `subset`, by absolute
// orientation (Umeyama), ignoring vertices not measured in either, then refitted three times without the
// vertices whose residual exceeds 2.5 times the median (at least 0.3 mm). Needs >= 3 usable vertices.
// `trim` sets those numbers (its defaults are ModelBuildOptions' alignment_trim_*).
struct AlignmentTrim {
  int rounds = 3;                // refits, >= 0
  double median_factor = 2.5;    // residual limit in medians, > 0
  double min_residual_mm = 0.3;  // the limit's floor, mm, >= 0
};
SimilarityTransform AlignOnSubset(const Eigen::Matrix3Xf& points, const Eigen::Matrix3Xf& reference_points,
                                  const std::vector<int>& subset, const std::vector<std::uint8_t>& measured,
                                  const std::vector<std::uint8_t>& reference_measured, const AlignmentTrim& trim = {});

// Resamples per-vertex vectors given on a reference mesh grid (`values`: #C by #N at `grid_pixel`, 2 by #N,
// a regular grid of spacing `step_px`) at other pixel positions of the same scan (2 by #M), bilinearly in
// the grid cell, from the nearest grid vertices where the cell is incomplete. `ok` (#M) is 0 where no grid
// vertex lies within `search_radius_cells` cells (rings of the grid around the nearest grid position).
Eigen::MatrixXf ResampleOnGrid(const Eigen::MatrixXf& values, const Eigen::Matrix2Xf& grid_pixel, int step_px,
                               const Eigen::Matrix2Xf& at_pixel, std::vector<std::uint8_t>* ok,
                               int search_radius_cells = 4);

}  // namespace mm
