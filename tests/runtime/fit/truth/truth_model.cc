#include "tests/runtime/fit/truth/truth_model.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "builder/synth/synth.h"
#include "formats/error.h"
#include "formats/model_file.h"
#include "formats/scan.h"
#include "formats/sha256.h"
#include "formats/units.h"

namespace fs = std::filesystem;

namespace mm::fit_truth {

namespace {

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

nlohmann::json ReadJson(const std::string& path, const std::string& item) {
  nlohmann::json j = nlohmann::json::parse(ReadFileBytes(path), nullptr, false);
  if (j.is_discarded() || !j.is_object()) throw FormatError(path, item, "a JSON object", "something else");
  return j;
}

Eigen::Matrix3Xd Points(const Eigen::VectorXf& v) {
  return Eigen::Map<const Eigen::Matrix3Xf>(v.data(), 3, v.size() / 3).cast<double>();
}

bool IsFace(std::uint8_t segment) {
  return segment == static_cast<std::uint8_t>(Segment::kSkin) || segment == static_cast<std::uint8_t>(Segment::kLips);
}

// The reference scan the build used, relative to the scans folder: the build's option, else the manifest's.
std::string ReferenceScan(const nlohmann::json& build_options, const nlohmann::json& manifest,
                          const std::string& manifest_path) {
  std::string reference = build_options.value("expression_reference", std::string());
  if (reference.empty()) reference = manifest.value("reference_suggestion", std::string());
  if (reference.empty()) {
    throw FormatError(manifest_path, "reference_suggestion", "the expression reference scan", "none");
  }
  return reference;
}

// The dataset's scan must be the one the model was built from (same content as in the provenance).
void CheckProvenance(const Provenance& provenance, const std::string& scans_dir, const std::string& relative,
                     const std::string& model_path) {
  const std::string path = (fs::path(scans_dir) / relative).string();
  for (const Provenance::Input& input : provenance.inputs) {
    const std::string& p = input.path;
    if (p.size() < relative.size() || p.compare(p.size() - relative.size(), relative.size(), relative) != 0) continue;
    const std::string actual = Sha256FileHex(path);
    if (actual != input.sha256) {
      throw FormatError(path, "SHA-256", input.sha256 + " (the scan " + model_path + " was built from)", actual);
    }
    return;
  }
  throw FormatError(model_path, "provenance inputs", "the reference scan " + relative, "not among them");
}

// Ericson's closest point on triangle (a, b, c) to p, as barycentric weights of a, b, c.
Eigen::Vector3d ClosestBarycentric(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                   const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {1, 0, 0};
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {0, 1, 0};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return {1 - v, v, 0};
  }
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {0, 0, 1};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return {1 - w, 0, w};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {0, 1 - w, w};
  }
  const double denom = 1.0 / (va + vb + vc);
  const double v = vb * denom, w = vc * denom;
  return {1 - v - w, v, w};
}

// Interpolated teeth coordinates: u = crown index + periodic crown parameter, so corners on either side of
// a crown's seam are unwrapped before the weights apply.
Eigen::Vector2d TeethUv(const Eigen::Vector3d& weights, const Eigen::Vector2f& a, const Eigen::Vector2f& b,
                        const Eigen::Vector2f& c) {
  const double crown = std::floor(a.x());
  auto unwrap = [&](double u) {
    const double f = u - std::floor(u);
    double rel = f - (a.x() - crown);
    if (rel > 0.5) rel -= 1;
    if (rel < -0.5) rel += 1;
    return (a.x() - crown) + rel;
  };
  double f = weights[0] * unwrap(a.x()) + weights[1] * unwrap(b.x()) + weights[2] * unwrap(c.x());
  f -= std::floor(f);
  return {crown + f, weights[0] * a.y() + weights[1] * b.y() + weights[2] * c.y()};
}

// Nearest vertex of `targets` (3 by #M) to `p`.
int NearestColumn(const Eigen::Matrix3Xd& targets, const Eigen::Vector3d& p) {
  Eigen::Index best = 0;
  (targets.colwise() - p).colwise().squaredNorm().minCoeff(&best);
  return static_cast<int>(best);
}

}  // namespace

double CanonicalHeight(double v) { return v < kStomionV - 2 * kPocketHalf ? v + 2 * kPocketHalf : v; }

void InnerMouthRig::Apply(Eigen::Matrix3Xd* vertices) const {
  const int loop = static_cast<int>(lip_loop.size());
  if (loop == 0) return;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (int id : lip_loop) centre += vertices->col(id);
  centre /= loop;
  const Eigen::Vector3d back(0, 0, -1);
  for (int r = 1; r <= rings; ++r) {
    const double t = static_cast<double>(r) / (rings + 1);
    for (int l = 0; l < loop; ++l) {
      const Eigen::Vector3d lip = vertices->col(lip_loop[static_cast<size_t>(l)]);
      vertices->col(first_vertex + (r - 1) * loop + l) = lip + narrowing * t * (centre - lip) + depth_mm * t * back;
    }
  }
  vertices->col(first_vertex + rings * loop) = centre + depth_mm * back;
}

namespace {

// The inner mouth's layout from the model's triangles: ring-1 vertex l shares triangles with lip-loop
// vertices l - 1 and l (model_build.cc InnerMouthTriangles), so lip_l is the face vertex common to ring-1
// vertices l and l + 1.
InnerMouthRig RecoverInnerMouth(const MorphableModel& model, const nlohmann::json& options,
                                const std::string& model_path) {
  InnerMouthRig rig;
  const std::vector<std::uint8_t>& seg = model.vertex_segments();
  std::vector<int> inner;
  for (int v = 0; v < model.num_vertices(); ++v) {
    if (seg[static_cast<size_t>(v)] == static_cast<std::uint8_t>(Segment::kMouthInterior)) inner.push_back(v);
  }
  if (inner.empty()) return rig;
  const int first = inner.front(), n = static_cast<int>(inner.size());
  if (inner.back() - first + 1 != n) {
    throw FormatError(model_path, "/reanimate/segments", "contiguous mouth-interior vertex ids", "gaps");
  }
  std::map<int, std::set<int>> face_neighbours;  // inner vertex -> face vertices sharing a triangle
  const Eigen::Matrix3Xi& tris = model.triangles();
  for (int t = 0; t < tris.cols(); ++t) {
    for (int a = 0; a < 3; ++a) {
      const int v = tris(a, t);
      if (v < first || v >= first + n) continue;
      for (int b = 0; b < 3; ++b) {
        if (IsFace(seg[static_cast<size_t>(tris(b, t))])) face_neighbours[v].insert(tris(b, t));
      }
    }
  }
  const int loop = static_cast<int>(face_neighbours.size());
  const int rings = loop > 0 ? (n - 1) / loop : 0;
  if (loop < 3 || rings * loop + 1 != n || face_neighbours.begin()->first != first ||
      face_neighbours.rbegin()->first != first + loop - 1) {
    throw FormatError(model_path, "inner mouth", "rings of the lip loop (mm-build's layout)",
                      std::to_string(n) + " vertices, " + std::to_string(loop) + " next to the lips");
  }
  for (int l = 0; l < loop; ++l) {
    const std::set<int>& a = face_neighbours[first + l];
    const std::set<int>& b = face_neighbours[first + (l + 1) % loop];
    std::vector<int> common;
    std::set_intersection(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(common));
    if (common.size() != 1) {
      throw FormatError(model_path, "inner mouth", "one lip vertex between neighbouring ring vertices",
                        std::to_string(common.size()));
    }
    rig.lip_loop.push_back(common.front());
  }
  rig.first_vertex = first;
  rig.rings = rings;
  rig.depth_mm = options.value("inner_mouth_depth_mm", 40.0);
  rig.narrowing = options.value("inner_mouth_narrowing", 0.5);
  return rig;
}

}  // namespace

// Face vertices: their pixel on the reference scan (formats/scan.h: h = (H/2 - row) mm_per_h_step,
// phi = (col - W/2) radians_per_phi_step) and the generator point the ground truth has there.
void TruthModel::AssignReferenceCoordinates(const ModelExtension& ext, const std::string& reference) {
  const CylindricalScan scan = ReadScan((fs::path(scans_dir_) / reference).string());
  const std::string truth_path =
      (fs::path(scans_dir_) / "ground-truth" / fs::path(reference).replace_extension(".mmgt")).string();
  const ScanGroundTruth truth = ReadGroundTruth(truth_path);
  if (truth.height != scan.height || truth.width != scan.width) {
    throw FormatError(truth_path, "size", std::to_string(scan.height) + " x " + std::to_string(scan.width),
                      std::to_string(truth.height) + " x " + std::to_string(truth.width));
  }

  const int n = model_->num_vertices();
  part_.assign(static_cast<size_t>(n), SurfacePart::kNone);
  uv_ = Eigen::Matrix2Xd::Constant(2, n, kNan);
  source_.assign(static_cast<size_t>(n), CoordinateSource::kInnerMouth);
  const std::vector<std::uint8_t>& seg = model_->vertex_segments();
  for (int v = 0; v < n; ++v) {
    if (!IsFace(seg[static_cast<size_t>(v)])) continue;
    const double row = scan.height / 2.0 - ext.reference_h_phi(0, v) / scan.mm_per_h_step;
    const double col = scan.width / 2.0 + ext.reference_h_phi(1, v) / scan.radians_per_phi_step;
    const int r = static_cast<int>(std::lround(row)), c = static_cast<int>(std::lround(col));
    report_.max_pixel_offset_px = std::max(report_.max_pixel_offset_px, std::hypot(row - r, col - c));
    if (r < 0 || r >= scan.height || c < 0 || c >= scan.width) {
      throw FormatError(model_path_, "/reanimate/reference/hPhi", "positions on the reference scan",
                        "vertex " + std::to_string(v) + " outside it");
    }
    const size_t pixel = scan.index(r, c);
    if (truth.part[pixel] == 0) {
      throw FormatError(truth_path, "part", "a surface at every reference vertex",
                        "none at row " + std::to_string(r) + ", col " + std::to_string(c));
    }
    part_[static_cast<size_t>(v)] = static_cast<SurfacePart>(truth.part[pixel]);
    uv_.col(v) = Eigen::Vector2d(truth.u[pixel], truth.v[pixel]);
    source_[static_cast<size_t>(v)] = CoordinateSource::kReferenceScan;
    ++report_.face_vertices;
    ++report_.face_vertices_per_part[truth.part[pixel]];
  }
}

TruthModel TruthModel::Load(const std::string& model_path, const std::string& scans_dir) {
  TruthModel t;
  t.model_path_ = model_path;
  t.scans_dir_ = scans_dir;
  const ModelFile file = ReadModelFile(model_path);
  if (!file.extension) throw FormatError(model_path, "/reanimate", "a model built by mm-build", "no extension");
  t.model_ = std::make_shared<const MorphableModel>(file, model_path);
  const MorphableModel& model = *t.model_;
  const ModelExtension& ext = *file.extension;
  t.ibug68_ = ext.ibug68_vertices;
  for (int i = 0; i < static_cast<int>(t.ibug68_.size()); ++i) {
    if (t.ibug68_[static_cast<size_t>(i)] >= 0) t.report_.ibug68_present.push_back(i);
  }
  const nlohmann::json build_options =
      nlohmann::json::parse(ext.provenance.options_json.empty() ? "{}" : ext.provenance.options_json, nullptr, false);
  const std::string manifest_path = (fs::path(scans_dir) / "manifest.json").string();
  const nlohmann::json manifest = ReadJson(manifest_path, "manifest");
  t.dataset_seed_ = manifest.value("seed", std::uint64_t{1});
  SynthOptions synth;
  synth.seed = t.dataset_seed_;
  synth.identities = manifest.value("identities", 10);
  const std::string reference =
      ReferenceScan(build_options.is_discarded() ? nlohmann::json::object() : build_options, manifest, manifest_path);
  HeadIdentity subject;
  RigidMotion reference_motion;
  for (const SynthScanSpec& spec : PlanDataset(synth)) {
    if (spec.kind == "expression" && spec.label == "closed") subject = spec.identity;
    if (spec.kind == "identity") t.dataset_identities_.push_back(spec.identity);
    if (spec.name == fs::path(reference).replace_extension("").string()) reference_motion = spec.motion;
  }
  t.dataset_identities_.insert(t.dataset_identities_.begin(), subject);
  t.report_.reference_scan = reference;
  CheckProvenance(ext.provenance, scans_dir, reference, model_path);
  t.mean_ = Points(model.shape_mean());
  t.mean_color_ = Points(model.color_mean());
  t.AssignReferenceCoordinates(ext, reference);
  t.inner_ =
      RecoverInnerMouth(model, build_options.is_discarded() ? nlohmann::json::object() : build_options, model_path);
  t.report_.inner_mouth_vertices = t.inner_.num_vertices();
  if (t.inner_.num_vertices() > 0) {
    Eigen::Matrix3Xd rebuilt = t.mean_;
    t.inner_.Apply(&rebuilt);
    const int first = t.inner_.first_vertex, count = t.inner_.num_vertices();
    t.report_.inner_mouth_rebuild_mm =
        (rebuilt.middleCols(first, count) - t.mean_.middleCols(first, count)).colwise().norm().maxCoeff();
  }
  for (int v = 0; v < model.num_vertices(); ++v) {
    if (t.part_[static_cast<size_t>(v)] != SurfacePart::kSkin) continue;
    const double u = t.uv_(0, v), b = t.uv_(1, v);
    if (b >= kStomionV + 25 && b <= kStomionV + 115 && std::abs(u) <= DegreesToRadians(60)) t.upper_face_.push_back(v);
  }
  t.MatchTeeth(file, subject, reference_motion);
  return t;
}

namespace {

// Closest point of `p` on a triangle mesh (3 by #V points, triangles): squared distance, and the triangle
// and barycentric weights where it lies.
struct ClosestOnMesh {
  double distance2 = std::numeric_limits<double>::infinity();
  int triangle = -1;
  Eigen::Vector3d weights = Eigen::Vector3d::Zero();
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
};
ClosestOnMesh Closest(const Eigen::Vector3d& p, const Eigen::Matrix3Xd& points,
                      const std::vector<Eigen::Vector3i>& triangles, const std::vector<int>& among) {
  ClosestOnMesh best;
  auto consider = [&](int t) {
    const Eigen::Vector3i& tri = triangles[static_cast<size_t>(t)];
    const Eigen::Vector3d a = points.col(tri[0]), b = points.col(tri[1]), c = points.col(tri[2]);
    const Eigen::Vector3d w = ClosestBarycentric(p, a, b, c);
    const Eigen::Vector3d q = w[0] * a + w[1] * b + w[2] * c;
    const double d2 = (q - p).squaredNorm();
    if (d2 < best.distance2) best = {d2, t, w, q};
  };
  if (among.empty()) {
    for (int t = 0; t < static_cast<int>(triangles.size()); ++t) consider(t);
  } else {
    for (int t : among) consider(t);
  }
  return best;
}

// The triangles with a corner within `radius_mm` of `p` (ICP moves the mesh little after a good start).
std::vector<int> TrianglesNear(const Eigen::Vector3d& p, const Eigen::Matrix3Xd& points,
                               const std::vector<Eigen::Vector3i>& triangles, double radius_mm) {
  std::vector<int> near;
  for (int t = 0; t < static_cast<int>(triangles.size()); ++t) {
    const Eigen::Vector3i& tri = triangles[static_cast<size_t>(t)];
    for (int k = 0; k < 3; ++k) {
      if ((points.col(tri[k]) - p).squaredNorm() < radius_mm * radius_mm) {
        near.push_back(t);
        break;
      }
    }
  }
  return near;
}

// The model vertex at a landmark of the model file (its coordinates are the mean's at that vertex).
int LandmarkVertex(const ModelFile& file, const Eigen::Matrix3Xd& mean, const std::string& id) {
  for (const ModelLandmark& l : file.landmarks) {
    if (l.id == id) return NearestColumn(mean, l.coordinates.cast<double>());
  }
  return -1;
}

}  // namespace

void TruthModel::MatchTeeth(const ModelFile& file, const HeadIdentity& subject, const RigidMotion& reference_motion) {
  const MorphableModel& model = *model_;
  // The closed-mouth example of the model (section 2.5: the link of the two spaces), where the builder
  // placed the teeth: the subject's teeth from its teeth scans, moved into the reference scan's frame (the
  // model frame) and shifted with the mouth centre (model_build.cc FullShape, JoinIdentities).
  Coefficients closed;
  for (const std::string& label : model.ExpressionLabels()) {
    if (label == "closed") closed = model.WithExpression(Coefficients(), label);
  }
  const Eigen::Matrix3Xd target = model.ComputeInstance(closed).vertices.cast<double>();
  const HeadModel head(subject, HeadExpression(), reference_motion);
  // Start: the generator head as the reference scan saw it, moved by the builder's mouth-centre shift.
  SimilarityTransform start;
  start.rotation = reference_motion.rotation;
  start.translation = reference_motion.translation_mm;
  Eigen::Vector3d shift = Eigen::Vector3d::Zero();
  const Eigen::Matrix3Xd surface = SurfaceAtVertices(head);
  for (const char* id : {"mouth.corner.left", "mouth.corner.right", "lipline.centre"}) {
    const int v = LandmarkVertex(file, mean_, id);
    if (v >= 0) shift += (target.col(v) - surface.col(v)) / 3.0;
  }
  start.translation += shift;
  const std::vector<std::uint8_t>& seg = model.vertex_segments();
  for (const SurfacePart jaw : {SurfacePart::kTeethUpper, SurfacePart::kTeethLower}) {
    const std::uint8_t wanted =
        static_cast<std::uint8_t>(jaw == SurfacePart::kTeethUpper ? Segment::kUpperTeeth : Segment::kLowerTeeth);
    std::vector<int> ids;
    for (int v = 0; v < model.num_vertices(); ++v) {
      if (seg[static_cast<size_t>(v)] == wanted) ids.push_back(v);
    }
    if (ids.empty()) continue;
    const TriMesh teeth = HeadModel(subject, HeadExpression()).BuildTeeth(jaw);
    Eigen::Matrix3Xd local(3, static_cast<Eigen::Index>(teeth.vertex_count()));
    for (size_t i = 0; i < teeth.vertex_count(); ++i)
      local.col(static_cast<Eigen::Index>(i)) = teeth.positions_mm[i].cast<double>();
    Eigen::Matrix3Xd mine(3, static_cast<Eigen::Index>(ids.size()));
    for (size_t i = 0; i < ids.size(); ++i) mine.col(static_cast<Eigen::Index>(i)) = target.col(ids[i]);
    // Rigid ICP on closest surface points (the lower teeth of the model come from the teeth-lower scan,
    // whose jaw is open: they differ from the closed jaw by more than the start's shift).
    SimilarityTransform to_model = start;
    std::vector<std::vector<int>> near(ids.size());
    for (int iteration = 0; iteration < 20; ++iteration) {
      const Eigen::Matrix3Xd moved = to_model.Apply(local);
      if (iteration % 4 == 0) {  // the triangles within reach, refreshed as the teeth move
        for (size_t i = 0; i < ids.size(); ++i)
          near[i] = TrianglesNear(mine.col(static_cast<Eigen::Index>(i)), moved, teeth.triangles, 6.0);
      }
      Eigen::Matrix3Xd matched(3, mine.cols());
      for (Eigen::Index i = 0; i < mine.cols(); ++i)
        matched.col(i) = Closest(mine.col(i), moved, teeth.triangles, near[static_cast<size_t>(i)]).point;
      const SimilarityTransform step = AbsoluteOrientation(matched, mine);
      to_model.rotation = step.rotation * to_model.rotation;
      to_model.translation = step.rotation * to_model.translation + step.translation;
      if ((step.rotation - Eigen::Matrix3d::Identity()).norm() < 1e-6 && step.translation.norm() < 1e-4) break;
    }
    const Eigen::Matrix3Xd moved = to_model.Apply(local);
    double sum2 = 0, max_d = 0;
    for (size_t i = 0; i < ids.size(); ++i) {
      const ClosestOnMesh c = Closest(mine.col(static_cast<Eigen::Index>(i)), moved, teeth.triangles, {});
      const Eigen::Vector3i& tri = teeth.triangles[static_cast<size_t>(c.triangle)];
      part_[static_cast<size_t>(ids[i])] = jaw;
      uv_.col(ids[i]) =
          TeethUv(c.weights, teeth.surface_uv[static_cast<size_t>(tri[0])],
                  teeth.surface_uv[static_cast<size_t>(tri[1])], teeth.surface_uv[static_cast<size_t>(tri[2])]);
      source_[static_cast<size_t>(ids[i])] = CoordinateSource::kTeethMatch;
      sum2 += c.distance2;
      max_d = std::max(max_d, std::sqrt(c.distance2));
    }
    const double rms = std::sqrt(sum2 / static_cast<double>(ids.size()));
    (jaw == SurfacePart::kTeethUpper ? report_.upper_teeth_vertices : report_.lower_teeth_vertices) =
        static_cast<int>(ids.size());
    (jaw == SurfacePart::kTeethUpper ? report_.upper_teeth_rms_mm : report_.lower_teeth_rms_mm) = rms;
    (jaw == SurfacePart::kTeethUpper ? report_.upper_teeth_max_mm : report_.lower_teeth_max_mm) = max_d;
  }
}

Eigen::Matrix3Xd TruthModel::SurfaceAtVertices(const HeadModel& head) const {
  Eigen::Matrix3Xd out = Eigen::Matrix3Xd::Constant(3, static_cast<Eigen::Index>(part_.size()), kNan);
  for (size_t v = 0; v < part_.size(); ++v) {
    if (part_[v] == SurfacePart::kNone) continue;
    out.col(static_cast<Eigen::Index>(v)) =
        head.SurfacePoint(part_[v], uv_(0, static_cast<Eigen::Index>(v)), uv_(1, static_cast<Eigen::Index>(v)));
  }
  return out;
}

Eigen::Matrix3Xd TruthModel::VerticesInModelFrame(const HeadModel& head,
                                                  const SimilarityTransform& model_from_generator) const {
  Eigen::Matrix3Xd out = model_from_generator.Apply(SurfaceAtVertices(head));
  inner_.Apply(&out);
  return out;
}

Eigen::Matrix3Xd TruthModel::AlbedoAtVertices(const HeadModel& head) const {
  Eigen::Matrix3Xd out = mean_color_;
  for (size_t v = 0; v < part_.size(); ++v) {
    if (part_[v] == SurfacePart::kNone) continue;
    out.col(static_cast<Eigen::Index>(v)) =
        head.SurfaceColor(part_[v], uv_(0, static_cast<Eigen::Index>(v)), uv_(1, static_cast<Eigen::Index>(v)));
  }
  return out;
}

SimilarityTransform TruthModel::AlignToModelMean(const Eigen::Matrix3Xd& surface) const {
  Eigen::Matrix3Xd source(3, static_cast<Eigen::Index>(upper_face_.size())), target(3, source.cols());
  for (size_t i = 0; i < upper_face_.size(); ++i) {
    source.col(static_cast<Eigen::Index>(i)) = surface.col(upper_face_[i]);
    target.col(static_cast<Eigen::Index>(i)) = mean_.col(upper_face_[i]);
  }
  return AbsoluteOrientation(source, target);
}

}  // namespace mm::fit_truth
