// Correspondence accuracy on real face shapes (issue 4: "scans made by mesh ingest from the ICT-FaceKit
// shapes (identities and mouth expressions, with a UV-painted texture): mean <= 1.5 mm").
// Ground truth: the kit's meshes share one topology, so the triangle and barycentric coordinates that a
// reference scan pixel sees (IngestHits) give, evaluated on a target mesh, the true corresponding point on
// the target. Error = 3D distance between the point the match (seed paper section 2.3, MatchDirect) found
// on the target scan and that true point, in mm, over the skin and lips of the narrow face area.
// All scans of one comparison are made with the neutral mesh's automatic axis, as a real scanner keeps its
// axis fixed while the subject changes expression or is replaced by another.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <random>

#include "builder/core/cylinder.h"
#include "builder/core/mesh_io.h"
#include "builder/core/scan_preview.h"
#include "builder/correspondence/correspondence.h"
#include "builder/correspondence/correspondence_preview.h"
#include "builder/correspondence/reference_mesh.h"
#include "builder/ingest/ingest.h"
#include "builder/synth/head_model.h"
#include "builder/synth/ict_texture.h"
#include "tests/builder/ict_meshes.h"

namespace mm {
namespace {

using test::kIctDir;
using test::kNarrowFaceEnd;
using test::LoadIct;

// A true point counts as seen by the target scan when the target's radius at its projection is within
// this distance of the point's own radius (else something else, e.g. the other lip, hides it), mm.
constexpr double kVisibleTolMm = 1.0;

// neutral + sum_k weight_k * (mesh_k - neutral): the kit's blendshape and identity model.
TriMesh Blend(const TriMesh& neutral, const std::vector<std::pair<const TriMesh*, float>>& terms) {
  TriMesh out = neutral;
  for (const auto& [mesh, weight] : terms) {
    for (std::size_t v = 0; v < out.positions_mm.size(); ++v) {
      out.positions_mm[v] += weight * (mesh->positions_mm[v] - neutral.positions_mm[v]);
    }
  }
  return out;
}

struct Projection {
  double row, col, radius_mm;
};
Projection Project(const CylindricalScan& s, const Eigen::Vector3d& p_mm) {
  const Eigen::Vector3d q = p_mm - s.axis_origin_mm.cast<double>();
  const CylinderGrid grid = CylinderGrid::Of(s);
  const Eigen::Vector2d pixel = grid.PixelOfAxisRelative(q);
  return {pixel.x(), grid.WrapColumn(pixel.y()), AxisDistance(q)};
}

Eigen::Vector3d PixelPointMm(const CylindricalScan& s, std::size_t index) {
  float xyz[3];
  ScanPointMm(s, static_cast<float>(index / static_cast<std::size_t>(s.width)),
              static_cast<float>(index % static_cast<std::size_t>(s.width)), s.radius_mm[index], xyz);
  return Eigen::Vector3d(xyz[0], xyz[1], xyz[2]);
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const std::size_t k = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

struct TargetError {
  double mean_mm = 0, p95_mm = 0, max_mm = 0;
  double moved_mean_mm = 0;  // mean |true point - reference point| over the same vertices: how far the target is
  int evaluated = 0, hidden = 0, filled = 0;
  std::vector<float> per_vertex_mm;  // #N, NaN where not evaluated
};

// The error of `match` (reference mesh vertex -> target scan) against the truth from the reference's hits
// evaluated on `target_mesh`.
TargetError Evaluate(const ReferenceMesh& mesh, const CylindricalScan& reference, const IngestHits& reference_hits,
                     const TriMesh& face_mesh, const TriMesh& target_mesh, const CylindricalScan& target,
                     const ScanMatch& match) {
  TargetError out;
  out.per_vertex_mm.assign(static_cast<std::size_t>(mesh.num_vertices()), std::numeric_limits<float>::quiet_NaN());
  std::vector<double> errors;
  for (int k = 0; k < mesh.num_vertices(); ++k) {
    const std::size_t idx = reference.index(static_cast<int>(mesh.pixel(0, k)), static_cast<int>(mesh.pixel(1, k)));
    const int f = reference_hits.triangle[idx];
    if (f < 0 || face_mesh.triangles[static_cast<std::size_t>(f)].maxCoeff() >= kNarrowFaceEnd) continue;
    if (!match.vectors.measured[static_cast<std::size_t>(k)]) {
      ++out.filled;
      continue;
    }
    Eigen::Vector3d truth;
    if (!reference_hits.PointMm(target_mesh, idx, &truth)) continue;
    const Projection p = Project(target, truth);
    ScanSample sample;
    if (!SampleScan(target, static_cast<float>(p.row), static_cast<float>(p.col), &sample) ||
        std::abs(sample.radius_mm - p.radius_mm) > kVisibleTolMm) {
      ++out.hidden;
      continue;
    }
    const Eigen::Vector3d found = match.vectors.shape_mm.segment<3>(3 * k).cast<double>();
    const double e = (found - truth).norm();
    errors.push_back(e);
    out.moved_mean_mm += (truth - PixelPointMm(reference, idx)).norm();
    out.per_vertex_mm[static_cast<std::size_t>(k)] = static_cast<float>(e);
  }
  out.evaluated = static_cast<int>(errors.size());
  if (!errors.empty()) {
    double sum = 0;
    for (double e : errors) sum += e;
    out.mean_mm = sum / static_cast<double>(errors.size());
    out.moved_mean_mm /= static_cast<double>(errors.size());
    out.p95_mm = Percentile(errors, 0.95);
    out.max_mm = *std::max_element(errors.begin(), errors.end());
  }
  return out;
}

// ---- the ground truth itself, on the synthetic head (no data needed) ----

TEST(IngestHits, ReproduceTheScanAndFollowTheMesh) {
  const HeadModel head(SampleIdentity(3), HeadExpression());
  HeadMeshOptions mesh_options;
  mesh_options.include_teeth = false;
  const TriMesh mesh = head.BuildMesh(mesh_options);
  IngestOptions options;
  options.units = "mm";
  IngestReport report;
  IngestHits hits;
  const CylindricalScan scan = IngestMesh(mesh, options, &report, &hits);
  ASSERT_EQ(hits.triangle.size(), scan.valid.size());
  // Every valid pixel has a hit, every other none; the hit evaluated on the mesh is the scanned point.
  int with_hit = 0;
  double worst_mm = 0;
  for (std::size_t k = 0; k < scan.valid.size(); ++k) {
    ASSERT_EQ(scan.valid[k] != 0, hits.triangle[k] >= 0) << "pixel " << k;
    if (!scan.valid[k]) continue;
    ++with_hit;
    EXPECT_GE(hits.b1[k], 0.0f);
    EXPECT_GE(hits.b2[k], 0.0f);
    EXPECT_LE(hits.b1[k] + hits.b2[k], 1.0f + 1e-6f);
    Eigen::Vector3d p;
    ASSERT_TRUE(hits.PointMm(mesh, k, &p));
    worst_mm = std::max(worst_mm, (p - PixelPointMm(scan, k)).norm());
  }
  EXPECT_EQ(with_hit, report.valid);
  EXPECT_LT(worst_mm, 1e-3);
  // The same hits on a moved copy of the mesh (same topology) move by exactly that motion; in cm with z
  // up, the recorded transform maps it into the same mm frame.
  TriMesh moved = mesh;
  const Eigen::Vector3f shift_mm(4.0f, -2.5f, 1.0f);
  for (Eigen::Vector3f& p : moved.positions_mm) p += shift_mm;
  IngestHits cm_hits = hits;
  cm_hits.scale_to_mm = 10.0;
  cm_hits.z_up = true;
  TriMesh moved_cm_z_up = moved;
  for (Eigen::Vector3f& p : moved_cm_z_up.positions_mm) p = Eigen::Vector3f(p.x(), -p.z(), p.y()) / 10.0f;
  double worst_moved_mm = 0, worst_cm_mm = 0;
  for (std::size_t k = 0; k < scan.valid.size(); k += 7) {
    Eigen::Vector3d p, q, r;
    if (!hits.PointMm(mesh, k, &p)) continue;
    ASSERT_TRUE(hits.PointMm(moved, k, &q));
    ASSERT_TRUE(cm_hits.PointMm(moved_cm_z_up, k, &r));
    worst_moved_mm = std::max(worst_moved_mm, (q - p - shift_mm.cast<double>()).norm());
    worst_cm_mm = std::max(worst_cm_mm, (r - q).norm());
  }
  EXPECT_LT(worst_moved_mm, 1e-4);
  EXPECT_LT(worst_cm_mm, 1e-3);
  Eigen::Vector3d unused;
  EXPECT_FALSE(hits.PointMm(mesh, scan.valid.size(), &unused));  // out of range: false, no crash
  TriMesh tiny;
  tiny.positions_mm = {Eigen::Vector3f::Zero()};
  tiny.triangles = {Eigen::Vector3i(0, 0, 0)};
  for (std::size_t k = 0; k < scan.valid.size(); ++k) {
    if (hits.triangle[k] > 0) {
      EXPECT_FALSE(hits.PointMm(tiny, k, &unused));  // triangle index beyond the other mesh
      break;
    }
  }
}

// ---- the measurement on the ICT-FaceKit shapes ----

struct Target {
  std::string name;
  bool cross_subject;  // another person: ScanFlowOptions::CrossSubject()
  // Override of ScanFlowOptions::radius_weight_level_factor (0 = the settings' own value).
  float radius_weight_level_factor;
  std::vector<std::pair<std::string, float>> terms;  // (file, weight) added to the neutral as deltas
  // Seed of the target's own skin blotches (IctTextureOptions::variation_seed); 0 = the reference's
  // texture. Another person's skin detail has no counterpart on the reference; lips, brows and markers
  // stay where the landmarks put them.
  unsigned own_skin_seed;
  double mean_limit_mm;  // the issue's 1.5 mm unless measured otherwise (below)
};

class IctCorrespondence : public ::testing::Test {
 protected:
  struct Shared {
    TriMesh neutral;
    cv::Mat texture;
    IngestOptions options;  // with the neutral scan's axis
    CylindricalScan reference;
    IngestHits reference_hits;
    ReferenceMesh mesh;
  };
  static std::unique_ptr<Shared> shared_;

  void SetUp() override {
    if (!std::filesystem::exists(kIctDir + "/generic_neutral_mesh.obj.gz")) {
      GTEST_SKIP() << "ICT-FaceKit data not found at " << kIctDir << " (test data, not shipped)";
    }
    if (shared_) return;
    auto s = std::make_unique<Shared>();
    s->neutral = LoadIct("generic_neutral_mesh");
    s->texture = PaintIctTexture(s->neutral);
    s->neutral.texture = s->texture;
    IngestReport report;
    s->reference = IngestMesh(s->neutral, s->options, &report, &s->reference_hits);
    s->options.axis_x_mm = report.axis_origin_mm.x();
    s->options.origin_y_mm = report.axis_origin_mm.y();
    s->options.axis_z_mm = report.axis_origin_mm.z();
    s->mesh = MakeReferenceMesh(s->reference);
    shared_ = std::move(s);
  }

  void Measure(const std::vector<Target>& targets) {
    const Shared& s = *shared_;
    std::map<std::string, TriMesh> loaded;
    std::printf("%-27s %5s %8s %7s %8s %7s %7s %8s %6s %6s %5s\n", "target (reference: neutral)", "flow", "moved_mm",
                "zero_mm", "mean_mm", "p95_mm", "max_mm", "vertices", "hidden", "filled", "sec");
    for (const Target& t : targets) {
      std::vector<std::pair<const TriMesh*, float>> terms;
      for (const auto& [file, weight] : t.terms) {
        if (!loaded.count(file)) loaded[file] = LoadIct(file);
        terms.emplace_back(&loaded[file], weight);
      }
      TriMesh target_mesh = Blend(s.neutral, terms);
      if (t.own_skin_seed == 0) {
        target_mesh.texture = s.texture;
      } else {
        IctTextureOptions own;
        own.variation_seed = t.own_skin_seed;
        target_mesh.texture = PaintIctTexture(s.neutral, own);
      }
      const CylindricalScan target = IngestMesh(target_mesh, s.options);
      const auto start = std::chrono::steady_clock::now();
      ScanFlowOptions flow = t.cross_subject ? ScanFlowOptions::CrossSubject() : ScanFlowOptions();
      if (t.radius_weight_level_factor > 0) flow.radius_weight_level_factor = t.radius_weight_level_factor;
      const ScanMatch match = MatchDirect(s.mesh, s.reference, target, flow);
      const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      const TargetError e = Evaluate(s.mesh, s.reference, s.reference_hits, s.neutral, target_mesh, target, match);
      // The baseline no flow at all would give: each vertex at the same (h, phi) pixel of the target.
      ScanMatch unmoved;
      unmoved.vectors = SampleFaceVectors(s.mesh, target, ZeroFlow(target.height, target.width));
      const TargetError zero = Evaluate(s.mesh, s.reference, s.reference_hits, s.neutral, target_mesh, target, unmoved);
      std::printf("%-27s %5s %8.2f %7.2f %8.3f %7.3f %7.2f %8d %6d %6d %5.2f\n", t.name.c_str(),
                  t.cross_subject ? "cross" : "same", e.moved_mean_mm, zero.mean_mm, e.mean_mm, e.p95_mm, e.max_mm,
                  e.evaluated, e.hidden, e.filled, seconds);
      std::fflush(stdout);
      EXPECT_GT(e.evaluated, 8000) << t.name << ": too few face vertices evaluated";
      EXPECT_LE(e.mean_mm, t.mean_limit_mm) << t.name;
      const std::string png = std::string(MM_BINARY_DIR) + "/ict-correspondence-" + t.name + ".png";
      CorrespondencePreviewOptions preview;
      preview.scale = 1;
      WritePngAtomically(png, RenderCorrespondencePreview(target, s.mesh, match, e.per_vertex_mm, preview));
    }
  }
};
std::unique_ptr<IctCorrespondence::Shared> IctCorrespondence::shared_;

TEST_F(IctCorrespondence, GroundTruthOfTheReferenceIsItsOwnScan) {
  // The truth of the reference against itself: the hits evaluated on the neutral mesh are the scan points.
  const Shared& s = *shared_;
  double worst_mm = 0;
  int face = 0;
  for (std::size_t k = 0; k < s.reference.valid.size(); ++k) {
    Eigen::Vector3d p;
    if (!s.reference_hits.PointMm(s.neutral, k, &p)) continue;
    face += s.neutral.triangles[static_cast<std::size_t>(s.reference_hits.triangle[k])].maxCoeff() < kNarrowFaceEnd;
    worst_mm = std::max(worst_mm, (p - PixelPointMm(s.reference, k)).norm());
  }
  EXPECT_LT(worst_mm, 1e-3);
  EXPECT_GT(face, 30000);  // narrow-face pixels of the 512 x 512 scan
}

// A random identity of the kit's model: neutral + sum_i w_i (identity_i - neutral), w_i ~ N(0, 1) over the
// 20 identity components (README), by Box-Muller on mt19937 so that every standard library draws the same.
std::vector<std::pair<std::string, float>> RandomIdentity(unsigned seed) {
  std::mt19937 rng(seed);
  auto uniform = [&] { return (static_cast<double>(rng()) + 0.5) / 4294967296.0; };
  std::vector<std::pair<std::string, float>> terms;
  for (int i = 0; i < 20; ++i) {
    const double w = std::sqrt(-2.0 * std::log(uniform())) * std::cos(2.0 * 3.14159265358979323846 * uniform());
    char name[32];
    std::snprintf(name, sizeof(name), "identity%03d", i);
    terms.emplace_back(name, static_cast<float>(w));
  }
  return terms;
}

// Measured 2026-12-13 (this test's table): the five single components (1 sd each, 0.9-3.5 mm from the
// neutral) are matched to about 0.1 mm; random identities (all 20 components at N(0, 1), 4.4-6.8 mm from the
// neutral) are not, by direct flow: 1.70 mm with the reference's own skin pattern, 1.54 and 2.41 mm with
// another skin pattern (5-15 mm errors along the jaw line and under the chin: the heat maps
// ict-correspondence-random-identity-*.png in the build folder). Limits below are the measured values with a
// ~10 % margin. Bootstrapped from the 20 components they meet the issue's 1.5 mm (the next test).
TEST_F(IctCorrespondence, Identities) {
  Measure({{"identity000", true, 0, {{"identity000", 1.0f}}, 0, 1.5},
           {"identity001", true, 0, {{"identity001", 1.0f}}, 0, 1.5},
           {"identity002", true, 0, {{"identity002", 1.0f}}, 0, 1.5},
           {"identity003", true, 0, {{"identity003", 1.0f}}, 0, 1.5},
           {"identity004", true, 0, {{"identity004", 1.0f}}, 0, 1.5},
           {"random-identity-1", true, 0, RandomIdentity(1), 0, 1.9},             // direct: 1.70 mm measured
           {"random-identity-1-own-skin", true, 0, RandomIdentity(1), 2, 2.7},    // direct: 2.41 mm measured
           {"random-identity-2-own-skin", true, 0, RandomIdentity(2), 3, 1.7}});  // direct: 1.54 mm measured
}

// Bootstrapping (section 2.3) on real face shapes: batch 1 = the kit's 20 identity components (1 sd each,
// close to the reference, matched directly), their linear space; batch 2 = the random identities above,
// each matched through the closest linear combination fitted to its scan image (eq. 4) and the flow from
// that approximation (BootstrapOptions::CrossSubject). The issue's bar for ICT-FaceKit scans: 1.5 mm.
TEST_F(IctCorrespondence, RandomIdentitiesBootstrappedFromTheComponents) {
  const Shared& s = *shared_;
  std::map<std::string, TriMesh> loaded;
  auto scan_of = [&](const std::vector<std::pair<std::string, float>>& weights, unsigned own_skin_seed,
                     TriMesh* mesh_out) {
    std::vector<std::pair<const TriMesh*, float>> terms;
    for (const auto& [file, weight] : weights) {
      if (!loaded.count(file)) loaded[file] = LoadIct(file);
      terms.emplace_back(&loaded[file], weight);
    }
    *mesh_out = Blend(s.neutral, terms);
    if (own_skin_seed == 0) {
      mesh_out->texture = s.texture;
    } else {
      IctTextureOptions own;
      own.variation_seed = own_skin_seed;
      mesh_out->texture = PaintIctTexture(s.neutral, own);
    }
    return IngestMesh(*mesh_out, s.options);
  };
  const FaceVectors self = SampleFaceVectors(s.mesh, s.reference, ZeroFlow(s.reference.height, s.reference.width));
  std::vector<FaceVectors> batch1;
  double worst_batch1_mm = 0;
  for (int i = 0; i < 20; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "identity%03d", i);
    TriMesh mesh;
    const CylindricalScan scan = scan_of({{name, 1.0f}}, 0, &mesh);
    const ScanMatch match = MatchDirect(s.mesh, s.reference, scan, ScanFlowOptions::CrossSubject());
    const TargetError e = Evaluate(s.mesh, s.reference, s.reference_hits, s.neutral, mesh, scan, match);
    worst_batch1_mm = std::max(worst_batch1_mm, e.mean_mm);
    batch1.push_back(match.vectors);
  }
  std::vector<const FaceVectors*> samples = {&self};
  for (const FaceVectors& v : batch1) samples.push_back(&v);
  const LinearFaceSpace space = BuildLinearSpace(samples);
  std::printf("batch 1: the 20 identity components matched directly, worst mean %.3f mm\n", worst_batch1_mm);
  std::printf("%-27s %8s %8s %13s %7s %5s\n", "target (reference: neutral)", "direct", "boot", "approximation", "p95",
              "sec");
  struct Random {
    const char* name;
    unsigned seed, own_skin_seed;
  };
  for (const Random& t : {Random{"random-identity-1", 1, 0}, Random{"random-identity-1-own-skin", 1, 2},
                          Random{"random-identity-2-own-skin", 2, 3}, Random{"random-identity-3-own-skin", 3, 4},
                          Random{"random-identity-4-own-skin", 4, 5}}) {
    TriMesh mesh;
    const CylindricalScan scan = scan_of(RandomIdentity(t.seed), t.own_skin_seed, &mesh);
    const TargetError direct = Evaluate(s.mesh, s.reference, s.reference_hits, s.neutral, mesh, scan,
                                        MatchDirect(s.mesh, s.reference, scan, ScanFlowOptions::CrossSubject()));
    BootstrapStats stats;
    const ScanMatch boot =
        MatchBootstrapped(s.mesh, s.reference, space, scan, BootstrapOptions::CrossSubject(), &stats);
    const TargetError e = Evaluate(s.mesh, s.reference, s.reference_hits, s.neutral, mesh, scan, boot);
    // The fitted combination itself, every vertex where the approximation puts it.
    ScanMatch approximation = boot;
    const int n = s.mesh.num_vertices();
    const Eigen::Matrix3Xd fitted = stats.pose.Apply(
        Eigen::Matrix3Xd((space.shape.mean + space.shape.basis * stats.shape_coefficients).reshaped(3, n)));
    approximation.vectors.shape_mm = fitted.reshaped().cast<float>();
    const TargetError a = Evaluate(s.mesh, s.reference, s.reference_hits, s.neutral, mesh, scan, approximation);
    std::printf("%-27s %8.3f %8.3f %13.3f %7.3f %5.2f\n", t.name, direct.mean_mm, e.mean_mm, a.mean_mm, e.p95_mm,
                boot.seconds);
    std::fflush(stdout);
    EXPECT_GT(e.evaluated, 8000) << t.name;
    EXPECT_LE(e.mean_mm, 1.5) << t.name;             // the issue's bar
    EXPECT_LT(e.mean_mm, direct.mean_mm) << t.name;  // bootstrapping measurably better than the direct flow
    const std::string png = std::string(MM_BINARY_DIR) + "/ict-correspondence-bootstrapped-" + t.name + ".png";
    CorrespondencePreviewOptions preview;
    preview.scale = 1;
    WritePngAtomically(png, RenderCorrespondencePreview(scan, s.mesh, boot, e.per_vertex_mm, preview));
  }
}

// With the same-person defaults. A coarse-to-fine pass with the 3x coarse-level radius weight alone carries
// the lower face 5-10 mm too far on jawOpen 0.6 and on jaw open with closed lips (3.09 and 2.16 mm; the
// coarse levels follow the chin's silhouette in the radius); the second coarse pass with factor 1
// (ScanFlowOptions::alternative_radius_weight_level_factor) wins there by its level-1 cost, and every
// expression meets the issue's 1.5 mm (measured 0.06-0.50 mm).
TEST_F(IctCorrespondence, MouthExpressions) {
  Measure({{"jawOpen-0.3", false, 0, {{"jawOpen", 0.3f}}, 0, 1.5},
           {"jawOpen-0.6", false, 0, {{"jawOpen", 0.6f}}, 0, 1.5},
           {"mouthSmile_L+R", false, 0, {{"mouthSmile_L", 1.0f}, {"mouthSmile_R", 1.0f}}, 0, 1.5},
           {"mouthFunnel", false, 0, {{"mouthFunnel", 1.0f}}, 0, 1.5},
           {"mouthPucker", false, 0, {{"mouthPucker", 1.0f}}, 0, 1.5},
           {"jawOpen+mouthClose-0.5", false, 0, {{"jawOpen", 0.5f}, {"mouthClose", 0.5f}}, 0, 1.5}});
}

// The same expressions with the radius weight equal at all pyramid levels (radius_weight_level_factor = 1,
// no second pass): every expression meets the issue's 1.5 mm (measured 0.06-0.27 mm); jawOpen 0.3, funnel
// and pucker are better than with the defaults, which keep the 3x pass there (level-1 cost ratios 0.61-0.77
// against the 0.5 that switches).
TEST_F(IctCorrespondence, MouthExpressionsWithoutCoarseRadiusBoost) {
  Measure({{"jawOpen-0.3-rlf1", false, 1, {{"jawOpen", 0.3f}}, 0, 1.5},
           {"jawOpen-0.6-rlf1", false, 1, {{"jawOpen", 0.6f}}, 0, 1.5},
           {"mouthSmile_L+R-rlf1", false, 1, {{"mouthSmile_L", 1.0f}, {"mouthSmile_R", 1.0f}}, 0, 1.5},
           {"mouthFunnel-rlf1", false, 1, {{"mouthFunnel", 1.0f}}, 0, 1.5},
           {"mouthPucker-rlf1", false, 1, {{"mouthPucker", 1.0f}}, 0, 1.5},
           {"jawOpen+mouthClose-0.5-rlf1", false, 1, {{"jawOpen", 0.5f}, {"mouthClose", 0.5f}}, 0, 1.5}});
}

}  // namespace
}  // namespace mm
