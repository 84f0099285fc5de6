#include "builder/model/model_build.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>

#include "builder/ingest/ingest.h"
#include "builder/core/mesh_io.h"
#include "builder/model/mouth.h"
#include "builder/correspondence/optical_flow.h"
#include "builder/core/pca.h"
#include "builder/correspondence/reference_mesh.h"
#include "builder/model/teeth.h"
#include "formats/correspondence_file.h"
#include "formats/error.h"
#include "formats/sha256.h"

namespace fs = std::filesystem;

namespace mm {

namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

bool IsMeshFile(const fs::path& path) {
  std::string name = path.filename().string();
  if (name.size() > 3 && name.substr(name.size() - 3) == ".gz") name = name.substr(0, name.size() - 3);
  const std::string ext = fs::path(name).extension().string();
  return ext == ".ply" || ext == ".obj";
}

std::string MeshStem(const fs::path& path) {
  std::string name = path.filename().string();
  if (name.size() > 3 && name.substr(name.size() - 3) == ".gz") name = name.substr(0, name.size() - 3);
  return fs::path(name).stem().string();
}

// A mesh scan, ingested once into work_dir/ingested (re-ingested when its content changes).
std::string IngestOnce(const fs::path& mesh_path, const std::string& kind, const ModelBuildOptions& options) {
  const fs::path dir = fs::path(options.work_dir) / "ingested" / kind;
  fs::create_directories(dir);
  const std::string sha = Sha256FileHex(mesh_path.string());
  const fs::path out = dir / (MeshStem(mesh_path) + "-" + sha.substr(0, 16) + ".exr");
  if (fs::exists(out)) return out.string();
  IngestOptions ingest;
  ingest.subject_id = kind == "expressions" ? "subject" : MeshStem(mesh_path);
  ingest.expression_label = kind == "expressions" ? MeshStem(mesh_path) : "neutral";
  WriteScan(IngestMesh(ReadMesh(mesh_path.string()), ingest), out.string());
  return out.string();
}

// The scans of one folder of the layout expressions/ identities/ (no manifest).
std::vector<std::string> ListFolder(const fs::path& dir, const std::string& kind, const ModelBuildOptions& options,
                                    std::vector<std::string>* skipped) {
  std::vector<fs::path> files;
  if (!fs::is_directory(dir)) return {};
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.is_regular_file()) files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  std::vector<std::string> scans;
  for (const fs::path& f : files) {
    if (f.extension() == ".exr") {
      scans.push_back(f.string());
    } else if (IsMeshFile(f)) {
      try {
        scans.push_back(IngestOnce(f, kind, options));
      } catch (const std::exception& e) {
        if (!options.skip_bad_scans) throw;
        skipped->push_back(f.string() + ": " + e.what());
      }
    }
  }
  return scans;
}

std::string FindByLabel(const std::vector<std::string>& scans, const std::string& label) {
  for (const std::string& s : scans) {
    if (fs::path(s).stem().string() == label) return s;
  }
  for (const std::string& s : scans) {  // ingested meshes carry a content suffix
    const std::string stem = fs::path(s).stem().string();
    if (stem.rfind(label + "-", 0) == 0 && stem.size() == label.size() + 17) return s;
  }
  return "";
}

Eigen::Matrix3Xf AsPoints(const Eigen::VectorXf& v) {
  return Eigen::Map<const Eigen::Matrix3Xf>(v.data(), 3, v.size() / 3);
}

Eigen::Matrix3Xf Transformed(const SimilarityTransform& t, const Eigen::Matrix3Xf& points) {
  const Eigen::Matrix3Xd source = points.cast<double>();
  const Eigen::Matrix3Xd moved = t.Apply(source);
  return moved.cast<float>();
}

// What one example contributes: its face vertices (reference order), aligned into the reference frame.
struct Example {
  std::string label, path;
  Eigen::Matrix3Xf face_mm;     // 3 by #N_face, reference frame
  std::vector<std::uint8_t> measured;
  SimilarityTransform to_reference;  // scan frame -> reference frame
  double alignment_rms_mm = 0;
};

Example LoadExample(const std::string& corr_path) {
  const CorrespondenceFile file = ReadCorrespondenceFile(corr_path);
  Example e;
  e.label = file.scan_label;
  e.path = file.scan_path;
  e.face_mm = file.shape_mm;
  e.measured = file.measured;
  return e;
}

// The inner mouth surface of section 2.4: `rings` rings from the inner lip edge (the loop of face vertices
// around the opening) back towards the pharynx, closed by one vertex at the back. Ring r of an example
// moves from the lip loop towards the loop's centre and back along -z by depth * r / rings, so its front
// edge is connected to the lips in every example.
struct InnerMouthLayout {
  std::vector<int> lip_loop;  // face vertex ids, ordered around the opening
  int rings = 0;
  double depth_mm = 0;
  int num_vertices() const { return lip_loop.empty() ? 0 : rings * static_cast<int>(lip_loop.size()) + 1; }
};

Eigen::Matrix3Xf InnerMouthPoints(const InnerMouthLayout& layout, const Eigen::Matrix3Xf& face_mm) {
  const int loop = static_cast<int>(layout.lip_loop.size());
  Eigen::Matrix3Xf points(3, layout.num_vertices());
  if (loop == 0) return points;
  Eigen::Vector3f centre = Eigen::Vector3f::Zero();
  for (int id : layout.lip_loop) centre += face_mm.col(id);
  centre /= static_cast<float>(loop);
  const Eigen::Vector3f back(0, 0, -1);
  for (int r = 1; r <= layout.rings; ++r) {
    const float t = static_cast<float>(r) / static_cast<float>(layout.rings + 1);
    for (int l = 0; l < loop; ++l) {
      const Eigen::Vector3f lip = face_mm.col(layout.lip_loop[static_cast<size_t>(l)]);
      // The cavity narrows a little towards the throat (0.5 of the way to the centre at the back).
      points.col((r - 1) * loop + l) = lip + 0.5f * t * (centre - lip) + static_cast<float>(layout.depth_mm) * t * back;
    }
  }
  points.col(layout.rings * loop) = centre + static_cast<float>(layout.depth_mm) * back;
  return points;
}

// Triangles of the inner mouth, indices relative to its first vertex; lip loop ids are encoded as
// -(id + 1) and resolved by the caller.
Eigen::Matrix3Xi InnerMouthTriangles(const InnerMouthLayout& layout) {
  const int loop = static_cast<int>(layout.lip_loop.size());
  std::vector<Eigen::Vector3i> tris;
  auto ring_vertex = [&](int r, int l) {
    l = (l + loop) % loop;
    return r == 0 ? -(layout.lip_loop[static_cast<size_t>(l)] + 1) : (r - 1) * loop + l;
  };
  for (int r = 0; r < layout.rings; ++r) {
    for (int l = 0; l < loop; ++l) {
      const int a = ring_vertex(r, l), b = ring_vertex(r, l + 1), c = ring_vertex(r + 1, l), d = ring_vertex(r + 1, l + 1);
      tris.emplace_back(a, b, d);
      tris.emplace_back(a, d, c);
    }
  }
  const int back = layout.rings * loop;
  for (int l = 0; l < loop; ++l) tris.emplace_back(ring_vertex(layout.rings, l), ring_vertex(layout.rings, l + 1), back);
  Eigen::Matrix3Xi out(3, static_cast<Eigen::Index>(tris.size()));
  for (size_t i = 0; i < tris.size(); ++i) out.col(static_cast<Eigen::Index>(i)) = tris[i];
  return out;
}

// Colour of the inner mouth: the dark red of the inner lips towards black at the throat.
Eigen::Matrix3Xf InnerMouthColors(const InnerMouthLayout& layout) {
  const int loop = static_cast<int>(layout.lip_loop.size());
  Eigen::Matrix3Xf colors(3, layout.num_vertices());
  const Eigen::Vector3f front(0.30f, 0.08f, 0.08f), throat(0.02f, 0.005f, 0.005f);
  for (int i = 0; i < colors.cols(); ++i) {
    const int r = loop == 0 ? layout.rings : std::min(layout.rings, i / loop + 1);
    const float t = static_cast<float>(r) / static_cast<float>(layout.rings + 1);
    colors.col(i) = (1 - t) * front + t * throat;
  }
  return colors;
}

// The inner lip edge: the boundary of the hole the mouth opening leaves in the face mesh (kept triangles'
// edges without a twin, walked into loops), the loop with most vertices next to the opening, as new face
// ids. Connecting the inner mouth to exactly these edges leaves no gap between lips and mouth.
std::vector<int> OpeningBoundaryLoop(const ReferenceMesh& mesh, const std::vector<std::uint8_t>& keep,
                                     const std::vector<int>& new_id) {
  std::set<std::pair<int, int>> edges;
  for (int c = 0; c < mesh.triangles.cols(); ++c) {
    const Eigen::Vector3i t = mesh.triangles.col(c);
    if (!keep[static_cast<size_t>(t[0])] || !keep[static_cast<size_t>(t[1])] || !keep[static_cast<size_t>(t[2])]) continue;
    for (int q = 0; q < 3; ++q) edges.insert({t[q], t[(q + 1) % 3]});
  }
  auto touches_opening = [&](int v) {
    for (int w : mesh.neighbours[static_cast<size_t>(v)]) {
      if (!keep[static_cast<size_t>(w)]) return true;
    }
    return false;
  };
  // Every boundary loop of the kept mesh (the opening's hole may merge with missing data inside the mouth,
  // so its loop is not made of opening-adjacent edges only); the one with most vertices next to the opening.
  std::multimap<int, int> next;
  for (const auto& [a, b] : edges) {
    if (edges.count({b, a}) == 0) next.emplace(a, b);
  }
  std::set<std::pair<int, int>> used;
  std::vector<int> best;
  int best_touching = 0;
  for (const auto& start : next) {
    if (used.count(start) != 0) continue;
    std::vector<int> loop;
    std::pair<int, int> edge = start;
    bool closed = false;
    while (used.insert(edge).second) {
      loop.push_back(edge.first);
      if (edge.second == start.first) {
        closed = true;
        break;
      }
      const auto range = next.equal_range(edge.second);
      std::pair<int, int> following{-1, -1};
      for (auto it = range.first; it != range.second; ++it) {
        if (used.count(*it) == 0) {
          following = *it;
          break;
        }
      }
      if (following.first < 0) break;
      edge = following;
    }
    if (!closed) continue;
    int touching = 0;
    for (int v : loop) touching += touches_opening(v);
    if (touching > best_touching) {
      best_touching = touching;
      best = loop;
    }
  }
  std::vector<int> ids;
  for (int v : best) ids.push_back(new_id[static_cast<size_t>(v)]);
  return ids;
}

// Keeps the teeth vertices that lie at least `margin_mm` behind the frontmost skin (the face seen along
// -z, rasterised at 0.25 mm) where `face_mm` covers them, with the triangles among them; `teeth_points` is
// where the teeth are in that face's configuration, `points_ref` (same order as teeth) is filtered too.
// Returns the number of vertices before filtering.
int KeepHiddenTeeth(const Eigen::Matrix3Xf& face_mm, const std::vector<Eigen::Vector3i>& face_triangles,
                    const Eigen::Matrix3Xf& teeth_points, TeethMesh* teeth, Eigen::Matrix3Xf* points_ref,
                    float margin_mm = 0.5f) {
  const int n = static_cast<int>(teeth_points.cols());
  if (n == 0) return 0;
  const float cell = 0.25f;
  const Eigen::Vector3f lo = teeth_points.rowwise().minCoeff().array() - 2.0f;
  const Eigen::Vector3f hi = teeth_points.rowwise().maxCoeff().array() + 2.0f;
  const int gw = static_cast<int>((hi.x() - lo.x()) / cell) + 1, gh = static_cast<int>((hi.y() - lo.y()) / cell) + 1;
  std::vector<float> front(static_cast<size_t>(gw) * gh, -1e30f);
  for (const Eigen::Vector3i& t : face_triangles) {
    const Eigen::Vector3f a = face_mm.col(t[0]), b = face_mm.col(t[1]), c = face_mm.col(t[2]);
    const float x0 = std::min({a.x(), b.x(), c.x()}), x1 = std::max({a.x(), b.x(), c.x()});
    const float y0 = std::min({a.y(), b.y(), c.y()}), y1 = std::max({a.y(), b.y(), c.y()});
    if (x1 < lo.x() || x0 > hi.x() || y1 < lo.y() || y0 > hi.y()) continue;
    const float det = (b.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (b.y() - a.y());
    if (std::abs(det) < 1e-9f) continue;
    for (int gy = std::max(0, static_cast<int>((y0 - lo.y()) / cell)); gy <= std::min(gh - 1, static_cast<int>((y1 - lo.y()) / cell) + 1); ++gy) {
      for (int gx = std::max(0, static_cast<int>((x0 - lo.x()) / cell)); gx <= std::min(gw - 1, static_cast<int>((x1 - lo.x()) / cell) + 1); ++gx) {
        const float px = lo.x() + gx * cell, py = lo.y() + gy * cell;
        const float w1 = ((px - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (py - a.y())) / det;
        const float w2 = ((b.x() - a.x()) * (py - a.y()) - (px - a.x()) * (b.y() - a.y())) / det;
        if (w1 < 0 || w2 < 0 || w1 + w2 > 1) continue;
        float& f = front[static_cast<size_t>(gy) * gw + gx];
        f = std::max(f, a.z() + w1 * (b.z() - a.z()) + w2 * (c.z() - a.z()));
      }
    }
  }
  std::vector<int> new_index(static_cast<size_t>(n), -1);
  int kept = 0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3f p = teeth_points.col(i);
    const int gx = static_cast<int>(std::lround((p.x() - lo.x()) / cell)), gy = static_cast<int>(std::lround((p.y() - lo.y()) / cell));
    const float f = front[static_cast<size_t>(gy) * gw + gx];
    if (f > -1e29f && p.z() > f - margin_mm) continue;  // would show through (or in front of) the skin
    new_index[static_cast<size_t>(i)] = kept++;
  }
  TeethMesh out;
  out.points_mm.resize(3, kept);
  out.color.resize(3, kept);
  out.scan_pixel.resize(2, kept);
  Eigen::Matrix3Xf ref(3, kept);
  for (int i = 0; i < n; ++i) {
    const int j = new_index[static_cast<size_t>(i)];
    if (j < 0) continue;
    out.points_mm.col(j) = teeth->points_mm.col(i);
    out.color.col(j) = teeth->color.col(i);
    out.scan_pixel.col(j) = teeth->scan_pixel.col(i);
    ref.col(j) = points_ref->col(i);
  }
  std::vector<Eigen::Vector3i> tris;
  for (int c = 0; c < teeth->triangles.cols(); ++c) {
    const Eigen::Vector3i t = teeth->triangles.col(c);
    const Eigen::Vector3i m(new_index[static_cast<size_t>(t[0])], new_index[static_cast<size_t>(t[1])], new_index[static_cast<size_t>(t[2])]);
    if (m.minCoeff() >= 0) tris.push_back(m);
  }
  out.triangles.resize(3, static_cast<Eigen::Index>(tris.size()));
  for (size_t i = 0; i < tris.size(); ++i) out.triangles.col(static_cast<Eigen::Index>(i)) = tris[i];
  out.pixels_selected = teeth->pixels_selected;
  *teeth = out;
  *points_ref = ref;
  return n;
}

// The nearest face vertex to a pixel on the reference grid (search over the grid's cells nearby).
int NearestGridVertex(const std::map<std::pair<int, int>, int>& grid, int step, const Eigen::Vector2f& pixel,
                      const std::vector<std::uint8_t>* allowed = nullptr) {
  const int r0 = static_cast<int>(std::lround(pixel.x() / step)), c0 = static_cast<int>(std::lround(pixel.y() / step));
  int best = -1;
  float best_d = 1e30f;
  for (int radius = 0; radius <= 4 && best < 0; ++radius) {
    for (int dr = -radius; dr <= radius; ++dr) {
      for (int dc = -radius; dc <= radius; ++dc) {
        const auto it = grid.find({(r0 + dr) * step, (c0 + dc) * step});
        if (it == grid.end()) continue;
        if (allowed != nullptr && !(*allowed)[static_cast<size_t>(it->second)]) continue;
        const float d = Eigen::Vector2f(static_cast<float>((r0 + dr) * step) - pixel.x(),
                                        static_cast<float>((c0 + dc) * step) - pixel.y()).squaredNorm();
        if (d < best_d) {
          best_d = d;
          best = it->second;
        }
      }
    }
  }
  return best;
}

std::map<std::pair<int, int>, int> GridIndex(const Eigen::Matrix2Xf& pixel) {
  std::map<std::pair<int, int>, int> grid;
  for (int k = 0; k < pixel.cols(); ++k) {
    grid[{static_cast<int>(std::lround(pixel(0, k))), static_cast<int>(std::lround(pixel(1, k)))}] = k;
  }
  return grid;
}

// The cache salt: everything besides the two scans' content that a match depends on.
// MM_CORRESPONDENCE_CODE_HASH (builder/CMakeLists.txt): SHA-256 over the sources the matches are computed
// by, so that a changed matcher never reuses old matches, and a rebuild without such a change does.
std::string CacheSalt(const ModelBuildOptions& options) {
  return std::string(MM_TOOLKIT_VERSION) + " " + MM_CORRESPONDENCE_CODE_HASH + " " + options.ToJson().dump() +
         " flow:" + options.correspond.flow.Key() + " bootstrap:" + options.correspond.bootstrap.Key();
}

CorrespondStageOptions StageOptions(const ModelBuildOptions& options) {
  CorrespondStageOptions stage = options.correspond;
  stage.cache_dir = (fs::path(options.work_dir) / "cache").string();
  stage.cache_salt = CacheSalt(options);
  return stage;
}

}  // namespace

bool ModelBuildOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (work_dir.empty()) return fail("work_dir is empty: must name a folder for the per-scan results");
  if (!(upper_face_above_lip_line_mm > 0)) {
    return fail("upper_face_above_lip_line_mm = " + std::to_string(upper_face_above_lip_line_mm) + ": must be > 0");
  }
  if (!(upper_face_max_azimuth_deg > 0 && upper_face_max_azimuth_deg <= 180)) {
    return fail("upper_face_max_azimuth_deg = " + std::to_string(upper_face_max_azimuth_deg) + ": must be in (0, 180]");
  }
  if (inner_mouth_rings < 1) return fail("inner_mouth_rings = " + std::to_string(inner_mouth_rings) + ": must be >= 1");
  if (!(inner_mouth_depth_mm > 0)) {
    return fail("inner_mouth_depth_mm = " + std::to_string(inner_mouth_depth_mm) + ": must be > 0");
  }
  if (max_identities < 0) return fail("max_identities = " + std::to_string(max_identities) + ": must be >= 0");
  if (max_identity_components < 0 || max_expression_components < 0) {
    return fail("max_identity_components / max_expression_components must be >= 0");
  }
  try {
    correspond.Check();
  } catch (const OptionsError& e) {
    return fail(e.what());
  }
  return true;
}

nlohmann::json ModelBuildOptions::ToJson() const {
  nlohmann::json j;
  j["expression_reference"] = expression_reference;
  j["identity_reference"] = identity_reference;
  j["closed_label"] = closed_label;
  j["teeth_upper_label"] = teeth_upper_label;
  j["teeth_lower_label"] = teeth_lower_label;
  j["upper_face_above_lip_line_mm"] = upper_face_above_lip_line_mm;
  j["upper_face_max_azimuth_deg"] = upper_face_max_azimuth_deg;
  j["inner_mouth_rings"] = inner_mouth_rings;
  j["inner_mouth_depth_mm"] = inner_mouth_depth_mm;
  j["max_identities"] = max_identities;
  j["max_identity_components"] = max_identity_components;
  j["max_expression_components"] = max_expression_components;
  j["correspond"] = {{"batches", correspond.batches},
                     {"bootstrap", correspond.bootstrap_enabled},
                     {"bootstrap_acceptance", correspond.bootstrap_acceptance},
                     {"cross_subject_preset", correspond.cross_subject_preset},
                     {"mesh_step_px", correspond.mesh.step_px}};
  return j;
}

BuildInputs DiscoverInputs(const std::string& scans_dir, const ModelBuildOptions& options) {
  std::string error;
  if (!options.Check(&error)) throw OptionsError("ModelBuildOptions: " + error);
  if (!fs::is_directory(scans_dir)) throw FormatError(scans_dir, "scans folder", "a folder of scans", "no such folder");
  BuildInputs in;
  in.scans_dir = scans_dir;
  const fs::path root(scans_dir);
  std::string suggested_reference;
  if (fs::exists(root / "manifest.json")) {
    const nlohmann::json manifest = nlohmann::json::parse(ReadFileBytes((root / "manifest.json").string()), nullptr, false);
    if (manifest.is_discarded() || !manifest.contains("scans")) {
      throw FormatError((root / "manifest.json").string(), "scans", "a JSON manifest with a scans list", "something else");
    }
    for (const auto& s : manifest["scans"]) {
      const std::string file = (root / s.value("file", "")).string();
      (s.value("kind", "") == "identity" ? in.identities : in.expressions).push_back(file);
    }
    suggested_reference = manifest.value("reference_suggestion", "");
  } else {
    in.expressions = ListFolder(root / "expressions", "expressions", options, &in.skipped);
    in.identities = ListFolder(root / "identities", "identities", options, &in.skipped);
  }
  // A bad scan is named and left out, or stops the build, before any work is done.
  for (std::vector<std::string>* list : {&in.expressions, &in.identities}) {
    std::vector<std::string> good;
    for (const std::string& path : *list) {
      try {
        ValidateScan(path);
        good.push_back(path);
      } catch (const std::exception& e) {
        if (!options.skip_bad_scans) throw;
        in.skipped.push_back(std::string(e.what()));
      }
    }
    *list = good;
  }
  if (options.max_identities > 0 && static_cast<int>(in.identities.size()) > options.max_identities) {
    std::sort(in.identities.begin(), in.identities.end());
    in.identities.resize(static_cast<size_t>(options.max_identities));
  }
  if (in.expressions.size() < 3) {
    throw FormatError(scans_dir, "expression scans", "at least 3 (in expressions/ or the manifest)",
                      std::to_string(in.expressions.size()));
  }
  if (in.identities.size() < 2) {
    throw FormatError(scans_dir, "identity scans", "at least 2 (in identities/ or the manifest)",
                      std::to_string(in.identities.size()));
  }
  auto find = [&](const std::vector<std::string>& scans, const std::string& wanted, const std::string& what) {
    const std::string found = FindByLabel(scans, wanted);
    if (found.empty()) throw FormatError(scans_dir, what, "a scan named \"" + wanted + "\"", "none");
    return found;
  };
  if (!options.expression_reference.empty()) {
    in.expression_reference = (root / options.expression_reference).string();
    if (std::find(in.expressions.begin(), in.expressions.end(), in.expression_reference) == in.expressions.end()) {
      throw FormatError(in.expression_reference, "expression reference", "one of the expression scans", "not among them");
    }
  } else if (!suggested_reference.empty()) {
    in.expression_reference = (root / suggested_reference).string();
  } else {
    in.expression_reference = find(in.expressions, "open-2", "expression reference");
  }
  in.identity_reference = options.identity_reference.empty() ? in.identities.front()
                                                             : (root / options.identity_reference).string();
  in.closed = find(in.expressions, options.closed_label, "closed-mouth scan");
  in.teeth_upper = find(in.expressions, options.teeth_upper_label, "upper teeth scan");
  in.teeth_lower = find(in.expressions, options.teeth_lower_label, "lower teeth scan");
  return in;
}

void RunScanJob(const BuildInputs& inputs, const ModelBuildOptions& options, int job) {
  if (job < 0 || job >= inputs.num_jobs()) {
    throw OptionsError("scan job " + std::to_string(job) + ": must be in [0, " + std::to_string(inputs.num_jobs()) + ")");
  }
  CorrespondStageOptions stage = StageOptions(options);
  stage.threads = 1;
  stage.write_previews = false;
  stage.bootstrap_enabled = false;  // the direct match only; bootstrapping needs the earlier batches
  const bool expression = job < static_cast<int>(inputs.expressions.size());
  const std::string& scan = expression ? inputs.expressions[static_cast<size_t>(job)]
                                       : inputs.identities[static_cast<size_t>(job) - inputs.expressions.size()];
  const std::string reference = expression ? inputs.expression_reference : inputs.identity_reference;
  RunCorrespondStage(reference, {scan}, (fs::path(options.work_dir) / "jobs" / std::to_string(job)).string(), stage);
}

Eigen::MatrixXf ResampleOnGrid(const Eigen::MatrixXf& values, const Eigen::Matrix2Xf& grid_pixel, int step_px,
                               const Eigen::Matrix2Xf& at_pixel, std::vector<std::uint8_t>* ok) {
  const std::map<std::pair<int, int>, int> grid = GridIndex(grid_pixel);
  Eigen::MatrixXf out = Eigen::MatrixXf::Zero(values.rows(), at_pixel.cols());
  if (ok) ok->assign(static_cast<size_t>(at_pixel.cols()), 0);
  for (int k = 0; k < at_pixel.cols(); ++k) {
    const float r = at_pixel(0, k) / static_cast<float>(step_px), c = at_pixel(1, k) / static_cast<float>(step_px);
    const int r0 = static_cast<int>(std::floor(r)), c0 = static_cast<int>(std::floor(c));
    const float fr = r - static_cast<float>(r0), fc = c - static_cast<float>(c0);
    int corner[4];
    bool all = true;
    for (int q = 0; q < 4; ++q) {
      const auto it = grid.find({(r0 + q / 2) * step_px, (c0 + q % 2) * step_px});
      corner[q] = it == grid.end() ? -1 : it->second;
      all = all && corner[q] >= 0;
    }
    if (all) {
      out.col(k) = (1 - fr) * (1 - fc) * values.col(corner[0]) + (1 - fr) * fc * values.col(corner[1]) +
                   fr * (1 - fc) * values.col(corner[2]) + fr * fc * values.col(corner[3]);
      if (ok) (*ok)[static_cast<size_t>(k)] = 1;
      continue;
    }
    const int nearest = NearestGridVertex(grid, step_px, at_pixel.col(k));
    if (nearest >= 0) {
      out.col(k) = values.col(nearest);
      if (ok) (*ok)[static_cast<size_t>(k)] = 1;
    }
  }
  return out;
}

SimilarityTransform AlignOnSubset(const Eigen::Matrix3Xf& points, const Eigen::Matrix3Xf& reference_points,
                                  const std::vector<int>& subset, const std::vector<std::uint8_t>& measured,
                                  const std::vector<std::uint8_t>& reference_measured) {
  std::vector<int> use;
  for (int k : subset) {
    if ((measured.empty() || measured[static_cast<size_t>(k)]) &&
        (reference_measured.empty() || reference_measured[static_cast<size_t>(k)])) {
      use.push_back(k);
    }
  }
  if (use.size() < 3) {
    throw OptionsError("alignment: " + std::to_string(use.size()) + " usable upper-face vertices, need >= 3");
  }
  Eigen::Matrix3Xd source(3, static_cast<Eigen::Index>(use.size())), target(3, static_cast<Eigen::Index>(use.size()));
  for (size_t i = 0; i < use.size(); ++i) {
    source.col(static_cast<Eigen::Index>(i)) = points.col(use[i]).cast<double>();
    target.col(static_cast<Eigen::Index>(i)) = reference_points.col(use[i]).cast<double>();
  }
  // Trimmed least squares: what still moves on the upper face (cheeks raised by a smile, the nose's wings
  // with a raised upper lip) is left out of the next fit, so that only the rigid skull decides the pose.
  Eigen::VectorXd weights = Eigen::VectorXd::Ones(source.cols());
  SimilarityTransform pose = AbsoluteOrientation(source, target, weights);
  for (int round = 0; round < 3; ++round) {
    Eigen::VectorXd residual(source.cols());
    for (Eigen::Index i = 0; i < source.cols(); ++i) {
      residual[i] = (pose.Apply(Eigen::Vector3d(source.col(i))) - target.col(i)).norm();
    }
    std::vector<double> sorted(residual.data(), residual.data() + residual.size());
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
    const double limit = std::max(0.3, 2.5 * sorted[sorted.size() / 2]);
    for (Eigen::Index i = 0; i < source.cols(); ++i) weights[i] = residual[i] <= limit ? 1.0 : 0.0;
    if (weights.sum() < 3) break;
    pose = AbsoluteOrientation(source, target, weights);
  }
  return pose;
}

ModelFile BuildModel(const BuildInputs& inputs, const ModelBuildOptions& options, ModelBuildReport* report_out,
                     const BuildProgressCallback& progress) {
  std::string error;
  if (!options.Check(&error)) throw OptionsError("ModelBuildOptions: " + error);
  const auto build_start = Clock::now();
  ModelBuildReport report;
  report.skipped = inputs.skipped;
  report.expressions = static_cast<int>(inputs.expressions.size());
  report.identities = static_cast<int>(inputs.identities.size());
  auto stage_done = [&](const std::string& name, Clock::time_point start) {
    report.stages.push_back({name, SecondsSince(start)});
  };
  const int total_scans = inputs.num_jobs();
  int scans_done = 0;
  auto scan_progress = [&](const std::string& stage) {
    return [&, stage](const std::string& line) {
      ++scans_done;
      if (progress) progress({stage, scans_done, total_scans, line});
    };
  };
  const CorrespondStageOptions stage = StageOptions(options);

  // 1. Correspondence (section 2.3): the expressions to their reference in batches with bootstrapping,
  // the neutral identities to theirs.
  auto t = Clock::now();
  report.expression_stage = RunCorrespondStage(inputs.expression_reference, inputs.expressions,
                                               (fs::path(options.work_dir) / "expressions").string(), stage,
                                               scan_progress("correspond expressions"));
  stage_done("correspond expressions", t);
  t = Clock::now();
  report.identity_stage = RunCorrespondStage(inputs.identity_reference, inputs.identities,
                                             (fs::path(options.work_dir) / "identities").string(), stage,
                                             scan_progress("correspond identities"));
  stage_done("correspond identities", t);
  if (progress) progress({"assemble", total_scans, total_scans, "alignment, teeth, joining, PCA"});

  // 2. Alignment (section 2.4) on the upper face, found from the reference's lip line.
  t = Clock::now();
  const CylindricalScan reference = ReadScan(inputs.expression_reference);
  const ReferenceMesh mesh = MakeReferenceMesh(reference, options.correspond.mesh);
  const MouthRegions mouth = SegmentMouth(reference);
  std::vector<int> upper_face;
  {
    const double max_azimuth = options.upper_face_max_azimuth_deg * M_PI / 180.0;
    for (int k = 0; k < mesh.num_vertices(); ++k) {
      const float row = mesh.pixel(0, k), col = mesh.pixel(1, k);
      const double h_above = (mouth.lip_line_centre_px.x() - row) * reference.mm_per_h_step;
      const double phi = (col - reference.width / 2.0) * reference.radians_per_phi_step;
      if (h_above >= options.upper_face_above_lip_line_mm && std::abs(phi) <= max_azimuth &&
          h_above <= options.upper_face_above_lip_line_mm + 90.0) {
        upper_face.push_back(k);
      }
    }
  }
  report.upper_face_vertices = static_cast<int>(upper_face.size());
  std::map<std::string, Example> expressions;  // by scan path
  std::vector<std::string> expression_order;
  for (const StageScanReport& s : report.expression_stage.scans) {
    expressions[s.scan_path] = LoadExample(s.output_path);
    expression_order.push_back(s.scan_path);
  }
  const Example& reference_example = expressions.at(inputs.expression_reference);
  const Eigen::Matrix3Xf reference_face = reference_example.face_mm;
  const std::vector<std::uint8_t> reference_measured = reference_example.measured;
  double rms_sum = 0;
  for (auto& [path, e] : expressions) {
    e.to_reference = AlignOnSubset(e.face_mm, reference_face, upper_face, e.measured, reference_measured);
    Eigen::Matrix3Xd src(3, static_cast<Eigen::Index>(upper_face.size())), dst(3, static_cast<Eigen::Index>(upper_face.size()));
    for (size_t i = 0; i < upper_face.size(); ++i) {
      src.col(static_cast<Eigen::Index>(i)) = e.face_mm.col(upper_face[i]).cast<double>();
      dst.col(static_cast<Eigen::Index>(i)) = reference_face.col(upper_face[i]).cast<double>();
    }
    e.alignment_rms_mm = RmsResidual(e.to_reference, src, dst);
    rms_sum += e.alignment_rms_mm;
    e.face_mm = Transformed(e.to_reference, e.face_mm);
  }
  report.alignment_rms_mm = rms_sum / static_cast<double>(expressions.size());
  for (const std::string& path : expression_order) {
    const Example& e = expressions.at(path);
    report.alignments.push_back({path, e.label, e.to_reference, e.alignment_rms_mm});
  }
  stage_done("align", t);

  // 3. The mesh: face vertices outside the reference's mouth opening, the inner mouth from the inner lip
  // edge back to the pharynx, and the teeth (section 2.4).
  t = Clock::now();
  const int n_all = mesh.num_vertices();
  std::vector<std::uint8_t> keep(static_cast<size_t>(n_all), 1);
  for (int k = 0; k < n_all; ++k) {
    const int row = static_cast<int>(std::lround(mesh.pixel(0, k))), col = static_cast<int>(std::lround(mesh.pixel(1, k)));
    if (!mouth.closed && mouth.opening[mouth.index(row, col)]) keep[static_cast<size_t>(k)] = 0;
  }
  std::vector<int> face_ids;  // new face vertex -> reference mesh vertex
  std::vector<int> new_id(static_cast<size_t>(n_all), -1);
  for (int k = 0; k < n_all; ++k) {
    if (keep[static_cast<size_t>(k)]) {
      new_id[static_cast<size_t>(k)] = static_cast<int>(face_ids.size());
      face_ids.push_back(k);
    }
  }
  const int n_face = static_cast<int>(face_ids.size());
  InnerMouthLayout inner;
  inner.rings = options.inner_mouth_rings;
  inner.depth_mm = options.inner_mouth_depth_mm;
  const std::map<std::pair<int, int>, int> grid = GridIndex(mesh.pixel);
  inner.lip_loop = OpeningBoundaryLoop(mesh, keep, new_id);
  if (inner.lip_loop.size() < 3) inner.lip_loop.clear();  // closed reference: no inner mouth
  const int n_inner = inner.num_vertices();

  // Teeth polygons extracted from the two teeth scans, moved into the reference frame by those scans'
  // alignment; the lower teeth are measured relative to a vertex on the tip of the chin.
  const CylindricalScan upper_scan = ReadScan(inputs.teeth_upper), lower_scan = ReadScan(inputs.teeth_lower);
  TeethMesh upper_teeth = ExtractTeeth(upper_scan, Jaw::kUpper);
  TeethMesh lower_teeth = ExtractTeeth(lower_scan, Jaw::kLower);
  Eigen::Matrix3Xf upper_teeth_mm = Transformed(expressions.at(inputs.teeth_upper).to_reference, upper_teeth.points_mm);
  Eigen::Matrix3Xf lower_teeth_mm = Transformed(expressions.at(inputs.teeth_lower).to_reference, lower_teeth.points_mm);
  // The chin tip: on the midline, the most forward reference vertex 15 to 45 mm below the lip line.
  int chin = -1, nose = -1;
  {
    float best_chin = -1e30f, best_nose = -1e30f;
    for (int i = 0; i < n_face; ++i) {
      const int k = face_ids[static_cast<size_t>(i)];
      if (std::abs(mesh.pixel(1, k) - reference.width / 2.0f) > 1.5f * options.correspond.mesh.step_px) continue;
      const float below = (mesh.pixel(0, k) - mouth.lip_line_centre_px.x()) * reference.mm_per_h_step;
      const float z = reference_face(2, k);
      if (below > 15 && below < 45 && z > best_chin) {
        best_chin = z;
        chin = i;
      }
      if (below < -10 && below > -70 && z > best_nose) {
        best_nose = z;
        nose = i;
      }
    }
    if (chin < 0) throw FormatError(inputs.expression_reference, "chin", "a midline vertex below the lips", "none");
  }
  // Behind closed lips (section 2.5) no tooth may show: teeth polygons that the closed-mouth example's
  // skin does not cover from the front (lateral teeth that the teeth scans show past the mouth corners,
  // within the correspondence's error of the skin) are left out.
  {
    const Eigen::Matrix3Xf& closed_face_mm = expressions.at(inputs.closed).face_mm;
    const Eigen::Vector3f chin_in_lower_scan = expressions.at(inputs.teeth_lower).face_mm.col(face_ids[static_cast<size_t>(chin)]);
    const Eigen::Matrix3Xf lower_in_closed =
        (lower_teeth_mm.colwise() - chin_in_lower_scan).colwise() + Eigen::Vector3f(closed_face_mm.col(face_ids[static_cast<size_t>(chin)]));
    std::vector<Eigen::Vector3i> face_tris;
    for (int c = 0; c < mesh.triangles.cols(); ++c) {
      const Eigen::Vector3i tri = mesh.triangles.col(c);
      if (keep[static_cast<size_t>(tri[0])] && keep[static_cast<size_t>(tri[1])] && keep[static_cast<size_t>(tri[2])]) face_tris.push_back(tri);
    }
    const int upper_before = KeepHiddenTeeth(closed_face_mm, face_tris, upper_teeth_mm, &upper_teeth, &upper_teeth_mm);
    const int lower_before = KeepHiddenTeeth(closed_face_mm, face_tris, lower_in_closed, &lower_teeth, &lower_teeth_mm);
    report.teeth_vertices_dropped = upper_before - static_cast<int>(upper_teeth.points_mm.cols()) + lower_before -
                                    static_cast<int>(lower_teeth.points_mm.cols());
  }
  const int n_upper = static_cast<int>(upper_teeth_mm.cols()), n_lower = static_cast<int>(lower_teeth_mm.cols());
  const int n_total = n_face + n_inner + n_upper + n_lower;
  const int inner_begin = n_face, upper_begin = n_face + n_inner, lower_begin = upper_begin + n_upper;
  const Eigen::Vector3f chin_in_teeth_scan = expressions.at(inputs.teeth_lower).face_mm.col(face_ids[static_cast<size_t>(chin)]);
  const Eigen::Matrix3Xf lower_teeth_offset = lower_teeth_mm.colwise() - chin_in_teeth_scan;

  // One example's full shape vector: face, inner mouth, upper teeth fixed, lower teeth with the chin.
  auto full_shape = [&](const Eigen::Matrix3Xf& face_ref_order, const Eigen::Vector3f& teeth_shift) {
    Eigen::Matrix3Xf all(3, n_total);
    for (int i = 0; i < n_face; ++i) all.col(i) = face_ref_order.col(face_ids[static_cast<size_t>(i)]);
    if (n_inner > 0) all.middleCols(inner_begin, n_inner) = InnerMouthPoints(inner, all.leftCols(n_face));
    all.middleCols(upper_begin, n_upper) = upper_teeth_mm.colwise() + teeth_shift;
    all.middleCols(lower_begin, n_lower) = lower_teeth_offset.colwise() + Eigen::Vector3f(all.col(chin));
    return all;
  };
  stage_done("teeth and inner mouth", t);

  // 4. The expression set E (section 2.5): displacements from the closed-mouth example.
  t = Clock::now();
  const Eigen::Matrix3Xf closed_full = full_shape(expressions.at(inputs.closed).face_mm, Eigen::Vector3f::Zero());
  Eigen::MatrixXd expression_samples(3 * n_total, static_cast<Eigen::Index>(expression_order.size()));
  std::vector<std::string> expression_labels;
  for (size_t i = 0; i < expression_order.size(); ++i) {
    const Example& e = expressions.at(expression_order[i]);
    const Eigen::Matrix3Xf d = full_shape(e.face_mm, Eigen::Vector3f::Zero()) - closed_full;
    expression_samples.col(static_cast<Eigen::Index>(i)) =
        Eigen::Map<const Eigen::VectorXf>(d.data(), 3 * n_total).cast<double>();
    std::string label = e.label.empty() ? fs::path(e.path).stem().string() : e.label;
    expression_labels.push_back(label);
  }

  // 5. Identities joined (section 2.5): their reference matched to the closed-mouth scan; every identity
  // resampled through that mapping, aligned on the upper face to the closed example, teeth placed behind
  // its lips relative to the centre of the mouth corners and the lip line centre.
  const CylindricalScan closed_scan = ReadScan(inputs.closed);
  const CylindricalScan identity_reference = ReadScan(inputs.identity_reference);
  const ScanFlow link = ComputeScanFlow(closed_scan, identity_reference, ScanFlowOptions::CrossSubject());
  const CorrespondenceFile closed_corr = ReadCorrespondenceFile(
      [&] {
        for (const StageScanReport& s : report.expression_stage.scans) {
          if (s.scan_path == inputs.closed) return s.output_path;
        }
        return std::string();
      }());
  // Position on the identity reference of every expression-reference vertex.
  Eigen::Matrix2Xf on_identity_reference(2, n_all);
  for (int k = 0; k < n_all; ++k) {
    const float row = closed_corr.scan_pixel(0, k), col = closed_corr.scan_pixel(1, k);
    const int r0 = std::clamp(static_cast<int>(std::floor(row)), 0, closed_scan.height - 2);
    const int c0 = static_cast<int>(std::floor(col));
    const float fr = row - static_cast<float>(r0), fc = col - static_cast<float>(c0);
    float dr = 0, dc = 0;
    for (int q = 0; q < 4; ++q) {
      const int rr = r0 + q / 2, cc = ((c0 + q % 2) % closed_scan.width + closed_scan.width) % closed_scan.width;
      const float w = (q / 2 ? fr : 1 - fr) * (q % 2 ? fc : 1 - fc);
      dr += w * link.d_row[closed_scan.index(rr, cc)];
      dc += w * link.d_col[closed_scan.index(rr, cc)];
    }
    on_identity_reference.col(k) = Eigen::Vector2f(row + dr, col + dc);
  }
  const ReferenceMesh identity_mesh = MakeReferenceMesh(identity_reference, options.correspond.mesh);
  const int mouth_left = NearestGridVertex(grid, options.correspond.mesh.step_px, mouth.left_corner_px, &keep);
  const int mouth_right = NearestGridVertex(grid, options.correspond.mesh.step_px, mouth.right_corner_px, &keep);
  const int lip_centre = NearestGridVertex(grid, options.correspond.mesh.step_px, mouth.lip_line_centre_px, &keep);
  if (mouth_left < 0 || mouth_right < 0 || lip_centre < 0) {
    throw FormatError(inputs.expression_reference, "mouth landmarks", "vertices at the mouth corners and lip line", "none");
  }
  auto mouth_centre = [&](const Eigen::Matrix3Xf& face_ref_order) -> Eigen::Vector3f {
    return (face_ref_order.col(mouth_left) + face_ref_order.col(mouth_right) + face_ref_order.col(lip_centre)) / 3.0f;
  };
  const Eigen::Vector3f closed_mouth_centre = mouth_centre(expressions.at(inputs.closed).face_mm);
  const Eigen::Matrix3Xf closed_face = expressions.at(inputs.closed).face_mm;
  const std::vector<std::uint8_t> closed_measured = expressions.at(inputs.closed).measured;
  const Eigen::Matrix3Xf inner_colors = InnerMouthColors(inner);
  Eigen::MatrixXd identity_shapes(3 * n_total, static_cast<Eigen::Index>(report.identity_stage.scans.size()));
  Eigen::MatrixXd identity_colors(3 * n_total, static_cast<Eigen::Index>(report.identity_stage.scans.size()));
  std::vector<std::string> identity_labels;
  for (size_t j = 0; j < report.identity_stage.scans.size(); ++j) {
    const CorrespondenceFile id = ReadCorrespondenceFile(report.identity_stage.scans[j].output_path);
    Eigen::MatrixXf values(6, id.shape_mm.cols());
    values.topRows(3) = id.shape_mm;
    values.bottomRows(3) = id.color;
    std::vector<std::uint8_t> ok;
    const Eigen::MatrixXf resampled = ResampleOnGrid(values, identity_mesh.pixel, options.correspond.mesh.step_px,
                                                     on_identity_reference, &ok);
    Eigen::Matrix3Xf face = resampled.topRows(3);
    const SimilarityTransform pose = AlignOnSubset(face, closed_face, upper_face, ok, closed_measured);
    face = Transformed(pose, face);
    const Eigen::Vector3f shift = mouth_centre(face) - closed_mouth_centre;
    Eigen::Matrix3Xf shape = full_shape(face, shift);
    // Lower teeth: the closed example's, shifted with the mouth like the upper ones (not with this
    // person's chin: the teeth sit behind closed lips at a fixed position, section 2.5).
    shape.middleCols(lower_begin, n_lower) = closed_full.middleCols(lower_begin, n_lower).colwise() + shift;
    identity_shapes.col(static_cast<Eigen::Index>(j)) = Eigen::Map<const Eigen::VectorXf>(shape.data(), 3 * n_total).cast<double>();
    Eigen::Matrix3Xf color(3, n_total);
    for (int i = 0; i < n_face; ++i) color.col(i) = resampled.block<3, 1>(3, face_ids[static_cast<size_t>(i)]);
    if (n_inner > 0) color.middleCols(inner_begin, n_inner) = inner_colors;
    color.middleCols(upper_begin, n_upper) = upper_teeth.color;
    color.middleCols(lower_begin, n_lower) = lower_teeth.color;
    identity_colors.col(static_cast<Eigen::Index>(j)) = Eigen::Map<const Eigen::VectorXf>(color.data(), 3 * n_total).cast<double>();
    identity_labels.push_back(fs::path(report.identity_stage.scans[j].scan_path).stem().string());
  }
  stage_done("join identities", t);

  // 6. PCA (section 2.5), kept separate: identity shape and colour, expression displacements.
  t = Clock::now();
  PcaOptions identity_pca;
  identity_pca.max_components = options.max_identity_components;
  PcaOptions expression_pca;
  expression_pca.max_components = options.max_expression_components;
  const PcaResult shape_pca = ComputePca(identity_shapes, identity_pca);
  const PcaResult color_pca = ComputePca(identity_colors, identity_pca);
  const PcaResult expression_result = ComputePca(expression_samples, expression_pca);
  stage_done("PCA", t);

  // 7. The model file.
  ModelFile model;
  model.version_major = 0;
  model.version_minor = 9;
  Eigen::Matrix3Xi cells;
  {
    std::vector<Eigen::Vector3i> tris;
    for (int c = 0; c < mesh.triangles.cols(); ++c) {
      const Eigen::Vector3i tri = mesh.triangles.col(c);
      const int a = new_id[static_cast<size_t>(tri[0])], b = new_id[static_cast<size_t>(tri[1])], d = new_id[static_cast<size_t>(tri[2])];
      if (a >= 0 && b >= 0 && d >= 0) tris.emplace_back(a, b, d);
    }
    if (n_inner > 0) {
      const Eigen::Matrix3Xi inner_tris = InnerMouthTriangles(inner);
      const Eigen::Matrix3Xf reference_full = full_shape(reference_face, Eigen::Vector3f::Zero());
      Eigen::Vector3f front = Eigen::Vector3f::Zero();
      for (int id : inner.lip_loop) front += reference_full.col(id);
      front /= static_cast<float>(inner.lip_loop.size());
      front.z() += 20.0f;  // a point in front of the mouth: the inner surface faces it
      for (int c = 0; c < inner_tris.cols(); ++c) {
        Eigen::Vector3i tri;
        for (int q = 0; q < 3; ++q) {
          const int v = inner_tris(q, c);
          tri[q] = v < 0 ? -v - 1 : inner_begin + v;
        }
        const Eigen::Vector3f p0 = reference_full.col(tri[0]), p1 = reference_full.col(tri[1]), p2 = reference_full.col(tri[2]);
        const Eigen::Vector3f normal = (p1 - p0).cross(p2 - p0);
        if (normal.dot(front - (p0 + p1 + p2) / 3.0f) < 0) std::swap(tri[1], tri[2]);
        tris.push_back(tri);
      }
    }
    for (const auto& [teeth, begin] : {std::pair<const TeethMesh*, int>{&upper_teeth, upper_begin}, {&lower_teeth, lower_begin}}) {
      for (int c = 0; c < teeth->triangles.cols(); ++c) tris.emplace_back(teeth->triangles.col(c).array() + begin);
    }
    cells.resize(3, static_cast<Eigen::Index>(tris.size()));
    for (size_t i = 0; i < tris.size(); ++i) cells.col(static_cast<Eigen::Index>(i)) = tris[i];
  }
  model.shape = MakePcaBlock(shape_pca, cells, "gravis::MeshShapeRepresenter");
  model.color = MakePcaBlock(color_pca, cells, "gravis::MeshColorRepresenter");
  model.expression = MakePcaBlock(expression_result, cells, "gravis::MeshExpressionRepresenter");
  const Eigen::Matrix3Xf mean_points = AsPoints(model.shape.mean);
  for (PcaBlock* b : {&model.shape, &model.color, &*model.expression}) b->points = mean_points;
  const int left_id = new_id[static_cast<size_t>(mouth_left)], right_id = new_id[static_cast<size_t>(mouth_right)];
  const int centre_id = new_id[static_cast<size_t>(lip_centre)];
  model.landmarks = {{"mouth.corner.left", mean_points.col(left_id), "left corner of the mouth (subject's left)"},
                     {"mouth.corner.right", mean_points.col(right_id), "right corner of the mouth"},
                     {"lipline.centre", mean_points.col(centre_id), "centre of the lip line (section 2.5)"},
                     {"chin.tip", mean_points.col(chin), "tip of the chin: carries the lower teeth (section 2.4)"}};
  if (nose >= 0) model.landmarks.push_back({"nose.tip", mean_points.col(nose), "tip of the nose"});

  ModelExtension ext;
  ext.vertex_segments.assign(static_cast<size_t>(n_total), static_cast<std::uint8_t>(Segment::kSkin));
  for (int i = 0; i < n_face; ++i) {
    const int k = face_ids[static_cast<size_t>(i)];
    const int row = static_cast<int>(std::lround(mesh.pixel(0, k))), col = static_cast<int>(std::lround(mesh.pixel(1, k)));
    if (mouth.lips[mouth.index(row, col)]) ext.vertex_segments[static_cast<size_t>(i)] = static_cast<std::uint8_t>(Segment::kLips);
  }
  for (int i = 0; i < n_inner; ++i) ext.vertex_segments[static_cast<size_t>(inner_begin + i)] = static_cast<std::uint8_t>(Segment::kMouthInterior);
  for (int i = 0; i < n_upper; ++i) {
    ext.vertex_segments[static_cast<size_t>(upper_begin + i)] = static_cast<std::uint8_t>(Segment::kUpperTeeth);
    ext.teeth.upper_teeth_vertices.push_back(upper_begin + i);
  }
  for (int i = 0; i < n_lower; ++i) {
    ext.vertex_segments[static_cast<size_t>(lower_begin + i)] = static_cast<std::uint8_t>(Segment::kLowerTeeth);
    ext.teeth.lower_teeth_vertices.push_back(lower_begin + i);
  }
  ext.teeth.chin_vertex = n_lower > 0 ? chin : -1;
  if (n_lower > 0) ext.teeth.lower_teeth_offset_from_chin_mm = lower_teeth_offset.rowwise().mean();
  // iBUG-68 points we know on the mesh: mouth corners (48, 54), inner lip centres (62, 66), chin (8),
  // nose tip (30); the rest are not located by the builder (-1).
  ext.ibug68_vertices.assign(68, -1);
  ext.ibug68_vertices[48] = right_id;
  ext.ibug68_vertices[54] = left_id;
  ext.ibug68_vertices[62] = centre_id;
  ext.ibug68_vertices[66] = centre_id;
  ext.ibug68_vertices[8] = chin;
  if (nose >= 0) ext.ibug68_vertices[30] = nose;
  for (size_t i = 0; i < expression_labels.size(); ++i) {
    std::string label = expression_labels[i];
    for (int dup = 2; std::any_of(ext.expression_examples.begin(), ext.expression_examples.end(),
                                  [&](const ExpressionExample& x) { return x.label == label; });
         ++dup) {
      label = expression_labels[i] + "-" + std::to_string(dup);
    }
    ext.expression_examples.push_back({label, expression_result.scores.col(static_cast<Eigen::Index>(i)).cast<float>()});
  }
  for (size_t j = 0; j < identity_labels.size(); ++j) {
    ext.identity_examples.push_back({identity_labels[j], shape_pca.scores.col(static_cast<Eigen::Index>(j)).cast<float>(),
                                     color_pca.scores.col(static_cast<Eigen::Index>(j)).cast<float>()});
  }
  ext.shape_stddev = StandardDeviations(model.shape);
  ext.color_stddev = StandardDeviations(model.color);
  ext.expression_stddev = StandardDeviations(*model.expression);
  ext.reference_h_phi.resize(2, n_total);
  for (int v = 0; v < n_total; ++v) {
    const Eigen::Vector3f p = mean_points.col(v) - reference.axis_origin_mm;
    ext.reference_h_phi.col(v) = Eigen::Vector2f(p.y(), std::atan2(p.x(), p.z()));
  }
  for (int i = 0; i < n_face; ++i) {  // face vertices: where they sit on the reference scan
    const int k = face_ids[static_cast<size_t>(i)];
    ext.reference_h_phi.col(i) = Eigen::Vector2f((reference.height / 2.0f - mesh.pixel(0, k)) * reference.mm_per_h_step,
                                                 (mesh.pixel(1, k) - reference.width / 2.0f) * reference.radians_per_phi_step);
  }
  std::vector<std::string> input_paths = inputs.expressions;
  input_paths.insert(input_paths.end(), inputs.identities.begin(), inputs.identities.end());
  ext.provenance = MakeProvenance(input_paths, options.ToJson().dump(), "unknown");
  model.extension = ext;

  report.vertices = n_total;
  report.triangles = static_cast<int>(cells.cols());
  report.face_vertices = n_face;
  report.inner_mouth_vertices = n_inner;
  report.upper_teeth_vertices = n_upper;
  report.lower_teeth_vertices = n_lower;
  report.seconds = SecondsSince(build_start);
  CheckModel(model, "built model");
  if (report_out) *report_out = report;
  return model;
}

std::string ModelBuildReport::Summary() const {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(2);
  out << "model: " << vertices << " vertices (" << face_vertices << " face, " << inner_mouth_vertices << " inner mouth, "
      << upper_teeth_vertices << " upper teeth, " << lower_teeth_vertices << " lower teeth), " << triangles
      << " triangles\n";
  out << "examples: " << expressions << " expression scans, " << identities << " identities";
  if (!skipped.empty()) out << ", " << skipped.size() << " skipped";
  out << "\n";
  int cached = 0, total = 0;
  for (const StageReport* s : {&expression_stage, &identity_stage}) {
    for (const StageScanReport& r : s->scans) {
      cached += r.from_cache;
      ++total;
    }
  }
  out << "scans matched: " << total - cached << " (" << cached << " reused from the cache)\n";
  if (teeth_vertices_dropped > 0) out << "teeth: " << teeth_vertices_dropped << " extracted vertices not hidden behind the closed lips, left out\n";
  out << "alignment on " << upper_face_vertices << " upper-face vertices: mean residual " << alignment_rms_mm << " mm\n";
  out << "stages:";
  for (const BuildStageTime& s : stages) out << " " << s.name << " " << s.seconds << " s;";
  out << " total " << seconds << " s\n";
  for (const std::string& s : skipped) out << "skipped: " << s << "\n";
  return out.str();
}

nlohmann::json ModelBuildReport::ToJson() const {
  nlohmann::json j;
  j["vertices"] = vertices;
  j["triangles"] = triangles;
  j["face_vertices"] = face_vertices;
  j["inner_mouth_vertices"] = inner_mouth_vertices;
  j["upper_teeth_vertices"] = upper_teeth_vertices;
  j["lower_teeth_vertices"] = lower_teeth_vertices;
  j["expressions"] = expressions;
  j["identities"] = identities;
  j["skipped"] = skipped;
  j["upper_face_vertices"] = upper_face_vertices;
  j["alignment_rms_mm"] = alignment_rms_mm;
  j["teeth_vertices_dropped"] = teeth_vertices_dropped;
  j["seconds"] = seconds;
  for (const BuildStageTime& s : stages) j["stage_seconds"][s.name] = s.seconds;
  j["expression_correspondence"] = nlohmann::json::parse(expression_stage.ToJson());
  j["identity_correspondence"] = nlohmann::json::parse(identity_stage.ToJson());
  return j;
}

}  // namespace mm
