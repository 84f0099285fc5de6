// The known truth behind the fitter's accuracy tests and benchmark (issue 14, "Accuracy with known truth"):
// a model built by mm-build from an mm-synth dataset, together with the generator surface coordinates
// (part, u, v) of every model vertex, so that any head of the synthetic scanner's generator
// (builder/synth/head_model.h) can be evaluated in exact vertex correspondence with the model.
//
// Where each model vertex's generator coordinates come from (README.md in this folder has the details):
//  - face vertices (segments skin and lips, ids 0 .. #face-1): mm-build's reference mesh is a grid on the
//    expression reference scan (builder/correspondence/reference_mesh.h), and the model file stores each
//    face vertex's position on that scan's cylinder (/reanimate/reference/hPhi, ModelExtension::
//    reference_h_phi), which is exactly the pixel it was sampled at: row = H/2 - h / mm_per_h_step,
//    col = W/2 + phi / radians_per_phi_step (formats/scan.h). The dataset's ground truth of that scan
//    (ground-truth/expressions/<reference>.mmgt, formats/ground_truth.h) names the generator point the
//    scanner saw at that pixel. The reference scan is the one the build used (provenance option
//    "expression_reference", else the manifest's "reference_suggestion"), checked by its SHA-256 against the
//    model's provenance, so a dataset that is not the model's is rejected.
//  - inner mouth vertices (segment mouth_interior): not scanned; mm-build makes them from the face's inner
//    lip edge (model_build.cc InnerMouthPoints: rings from the lip loop back towards the pharynx), an affine
//    function of the lip-loop vertices that holds in every example and so in every model instance. The truth
//    applies the same function to the true lips (lip loop and rings recovered from the model's triangles,
//    depth and narrowing from the provenance options; checked on the model mean).
//  - teeth vertices (segments upper_teeth, lower_teeth): extracted from the two teeth scans, so not on the
//    reference grid; matched to the generator's teeth of the dataset's subject (closed mouth) by rigid ICP
//    and the closest point on the teeth surface, whose (u, v) they take. Approximate: the residual is in the
//    report (teeth are in no error region).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "builder/core/procrustes.h"
#include "builder/synth/head_model.h"
#include "formats/ground_truth.h"
#include "formats/model_file.h"
#include "runtime/model/morphable_model.h"

namespace mm::fit_truth {

// How a vertex got its generator coordinates (see the file comment).
enum class CoordinateSource : std::uint8_t { kReferenceScan, kInnerMouth, kTeethMatch };

// The builder's inner mouth on the model's vertex ids (model_build.cc InnerMouthPoints): vertex
// first_vertex + (r - 1) * |lip_loop| + l = lip_l + narrowing t (centre - lip_l) + depth_mm t (0, 0, -1),
// t = r / (rings + 1), r = 1..rings; the last vertex is centre + depth_mm (0, 0, -1), centre = mean of the
// loop. In the model frame (the builder applies it to examples aligned into the reference frame).
struct InnerMouthRig {
  std::vector<int> lip_loop;  // face vertex ids around the opening, in ring order
  int first_vertex = 0, rings = 0;
  double depth_mm = 0, narrowing = 0;
  int num_vertices() const { return lip_loop.empty() ? 0 : rings * static_cast<int>(lip_loop.size()) + 1; }
  // Sets the inner mouth columns of `vertices` (3 by #N, model frame) from its lip-loop columns.
  void Apply(Eigen::Matrix3Xd* vertices) const;
};

// What loading found (figures the tests check and the report quotes).
struct TruthModelReport {
  std::string reference_scan;  // the expression reference, relative to the scans folder
  int face_vertices = 0, inner_mouth_vertices = 0, upper_teeth_vertices = 0, lower_teeth_vertices = 0;
  int face_vertices_per_part[7] = {};  // face vertices by SurfacePart (skin, mouth interior, eyes, teeth)
  double max_pixel_offset_px = 0;      // largest distance of a face vertex's (h, phi) from an integer pixel
  double inner_mouth_rebuild_mm = 0;   // largest |InnerMouthRig(mean) - mean| over the inner mouth
  double upper_teeth_rms_mm = 0, lower_teeth_rms_mm = 0;  // model teeth to the generator's, after ICP
  double upper_teeth_max_mm = 0, lower_teeth_max_mm = 0;
  std::vector<int> ibug68_present;  // iBUG ids (0-based) the model locates on its mesh
};

class TruthModel {
 public:
  // Loads `model_path` (built by mm-build from `scans_dir`, an mm-synth dataset with its ground truth).
  // Throws FormatError naming the file for a model without the extension, a dataset without manifest or
  // ground truth, or a reference scan whose content differs from the one the model was built from.
  static TruthModel Load(const std::string& model_path, const std::string& scans_dir);

  const MorphableModel& model() const { return *model_; }
  const std::string& model_path() const { return model_path_; }
  const std::string& scans_dir() const { return scans_dir_; }
  const std::vector<std::int32_t>& ibug68_vertices() const { return ibug68_; }  // 68 ids, -1 = not located
  const std::vector<SurfacePart>& part() const { return part_; }                // #N (kNone: inner mouth)
  const Eigen::Matrix2Xd& uv() const { return uv_; }                            // 2 by #N
  const std::vector<CoordinateSource>& source() const { return source_; }       // #N
  const InnerMouthRig& inner_mouth() const { return inner_; }
  const TruthModelReport& report() const { return report_; }
  // Upper-face vertices (skin 25 to 115 mm above the lip line, within 60 degrees of the midline, in
  // generator coordinates: the band mm-build aligns heads on, section 2.4).
  const std::vector<int>& upper_face() const { return upper_face_; }
  // The dataset's seed and every identity it uses (its subject first), for choosing identities outside it.
  std::uint64_t dataset_seed() const { return dataset_seed_; }
  const std::vector<HeadIdentity>& dataset_identities() const { return dataset_identities_; }
  // The model mean (alpha = beta = gamma = 0), 3 by #N, model frame.
  const Eigen::Matrix3Xd& mean_vertices() const { return mean_; }

  // The generator surface of `head` at every vertex except the inner mouth (NaN there), generator frame.
  Eigen::Matrix3Xd SurfaceAtVertices(const HeadModel& head) const;
  // `head` in the model frame: SurfaceAtVertices moved by `model_from_generator`, inner mouth from the lips.
  Eigen::Matrix3Xd VerticesInModelFrame(const HeadModel& head, const SimilarityTransform& model_from_generator) const;
  // The generator's albedo (linear RGB) at every vertex; the inner mouth keeps the model mean's colour
  // (the builder's fixed colour there).
  Eigen::Matrix3Xd AlbedoAtVertices(const HeadModel& head) const;
  // Rigid motion (no scale) taking `surface` (generator frame, SurfaceAtVertices) onto the model mean over
  // the upper face (absolute orientation, builder/core/procrustes.h).
  SimilarityTransform AlignToModelMean(const Eigen::Matrix3Xd& surface) const;

 private:
  TruthModel() = default;
  void AssignReferenceCoordinates(const ModelExtension& ext, const std::string& reference);
  void MatchTeeth(const ModelFile& file, const HeadIdentity& subject, const RigidMotion& reference_motion);

  std::shared_ptr<const MorphableModel> model_;
  std::string model_path_, scans_dir_;
  std::vector<std::int32_t> ibug68_;
  std::vector<SurfacePart> part_;
  Eigen::Matrix2Xd uv_;
  std::vector<CoordinateSource> source_;
  InnerMouthRig inner_;
  TruthModelReport report_;
  std::vector<int> upper_face_;
  std::uint64_t dataset_seed_ = 0;
  std::vector<HeadIdentity> dataset_identities_;
  Eigen::Matrix3Xd mean_;
  Eigen::Matrix3Xd mean_color_;
};

// Canonical height (mm on the mean head) of generator coordinate v on the skin sheet: v itself above the
// lip contact line, v + 2 kPocketHalf below the mouth interior band (builder/synth/head_model.h).
double CanonicalHeight(double v);

}  // namespace mm::fit_truth
