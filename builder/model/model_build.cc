#include "builder/model/model_build.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>

#include "builder/core/mesh_io.h"
#include "builder/core/pca.h"
#include "builder/correspondence/optical_flow.h"
#include "builder/correspondence/reference_mesh.h"
#include "builder/ingest/ingest.h"
#include "builder/model/ibug68.h"
#include "builder/model/lip_seam.h"
#include "builder/model/mouth.h"
#include "builder/model/teeth.h"
#include "formats/correspondence_file.h"
#include "formats/error.h"
#include "formats/landmarks.h"
#include "formats/options.h"
#include "formats/sha256.h"
#include "formats/units.h"
#include "formats/version.h"

namespace fs = std::filesystem;

namespace mm {

namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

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
  Eigen::Matrix3Xf face_mm;  // 3 by #N_face, reference frame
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
  double narrowing = 0.5;  // fraction of the way to the loop's centre at the back (ModelBuildOptions)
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
      // The cavity narrows a little towards the throat (`narrowing` of the way to the centre at the back).
      points.col((r - 1) * loop + l) = lip + static_cast<float>(layout.narrowing) * t * (centre - lip) +
                                       static_cast<float>(layout.depth_mm) * t * back;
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
      const int a = ring_vertex(r, l), b = ring_vertex(r, l + 1), c = ring_vertex(r + 1, l),
                d = ring_vertex(r + 1, l + 1);
      tris.emplace_back(a, b, d);
      tris.emplace_back(a, d, c);
    }
  }
  const int back = layout.rings * loop;
  for (int l = 0; l < loop; ++l)
    tris.emplace_back(ring_vertex(layout.rings, l), ring_vertex(layout.rings, l + 1), back);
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
    if (!keep[static_cast<size_t>(t[0])] || !keep[static_cast<size_t>(t[1])] || !keep[static_cast<size_t>(t[2])])
      continue;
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
  ids.reserve(best.size());
  for (int v : best) ids.push_back(new_id[static_cast<size_t>(v)]);
  return ids;
}

// The occlusion test of KeepHiddenTeeth (ModelBuildOptions::teeth_*), mm.
struct TeethOcclusion {
  float margin_mm = 0.5f;   // how far behind the skin a kept vertex lies at least
  float cell_mm = 0.25f;    // raster cell of the skin seen along -z
  float padding_mm = 2.0f;  // raster area: the teeth's bounding box grown by this
};

// Keeps the teeth vertices that lie at least `margin_mm` behind the frontmost skin (the face seen along
// -z, rasterised at `cell_mm`) where `face_mm` covers them, with the triangles among them; `teeth_points`
// is where the teeth are in that face's configuration, `points_ref` (same order as teeth) is filtered too.
// Returns the number of vertices before filtering.
int KeepHiddenTeeth(const Eigen::Matrix3Xf& face_mm, const std::vector<Eigen::Vector3i>& face_triangles,
                    const Eigen::Matrix3Xf& teeth_points, TeethMesh* teeth, Eigen::Matrix3Xf* points_ref,
                    const TeethOcclusion& occlusion) {
  const int n = static_cast<int>(teeth_points.cols());
  if (n == 0) return 0;
  const float cell = occlusion.cell_mm, margin_mm = occlusion.margin_mm;
  const Eigen::Vector3f lo = teeth_points.rowwise().minCoeff().array() - occlusion.padding_mm;
  const Eigen::Vector3f hi = teeth_points.rowwise().maxCoeff().array() + occlusion.padding_mm;
  const int gw = static_cast<int>((hi.x() - lo.x()) / cell) + 1, gh = static_cast<int>((hi.y() - lo.y()) / cell) + 1;
  std::vector<float> front(static_cast<size_t>(gw) * gh, -1e30f);
  for (const Eigen::Vector3i& t : face_triangles) {
    const Eigen::Vector3f a = face_mm.col(t[0]), b = face_mm.col(t[1]), c = face_mm.col(t[2]);
    const float x0 = std::min({a.x(), b.x(), c.x()}), x1 = std::max({a.x(), b.x(), c.x()});
    const float y0 = std::min({a.y(), b.y(), c.y()}), y1 = std::max({a.y(), b.y(), c.y()});
    if (x1 < lo.x() || x0 > hi.x() || y1 < lo.y() || y0 > hi.y()) continue;
    const float det = (b.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (b.y() - a.y());
    if (std::abs(det) < 1e-9f) continue;
    for (int gy = std::max(0, static_cast<int>((y0 - lo.y()) / cell));
         gy <= std::min(gh - 1, static_cast<int>((y1 - lo.y()) / cell) + 1); ++gy) {
      for (int gx = std::max(0, static_cast<int>((x0 - lo.x()) / cell));
           gx <= std::min(gw - 1, static_cast<int>((x1 - lo.x()) / cell) + 1); ++gx) {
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
    const int gx = static_cast<int>(std::lround((p.x() - lo.x()) / cell)),
              gy = static_cast<int>(std::lround((p.y() - lo.y()) / cell));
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
    const Eigen::Vector3i m(new_index[static_cast<size_t>(t[0])], new_index[static_cast<size_t>(t[1])],
                            new_index[static_cast<size_t>(t[2])]);
    if (m.minCoeff() >= 0) tris.push_back(m);
  }
  out.triangles.resize(3, static_cast<Eigen::Index>(tris.size()));
  for (size_t i = 0; i < tris.size(); ++i) out.triangles.col(static_cast<Eigen::Index>(i)) = tris[i];
  out.pixels_selected = teeth->pixels_selected;
  *teeth = out;
  *points_ref = ref;
  return n;
}

// The nearest face vertex to a pixel on the reference grid (search over the grid's cells nearby: rings of
// up to `max_radius_cells` cells, stopping at the first ring with a vertex).
int NearestGridVertex(const std::map<std::pair<int, int>, int>& grid, int step, const Eigen::Vector2f& pixel,
                      int max_radius_cells, const std::vector<std::uint8_t>* allowed = nullptr) {
  const int r0 = static_cast<int>(std::lround(pixel.x() / step)), c0 = static_cast<int>(std::lround(pixel.y() / step));
  int best = -1;
  float best_d = 1e30f;
  for (int radius = 0; radius <= max_radius_cells && best < 0; ++radius) {
    for (int dr = -radius; dr <= radius; ++dr) {
      for (int dc = -radius; dc <= radius; ++dc) {
        const auto it = grid.find({(r0 + dr) * step, (c0 + dc) * step});
        if (it == grid.end()) continue;
        if (allowed != nullptr && !(*allowed)[static_cast<size_t>(it->second)]) continue;
        const float d = Eigen::Vector2f(static_cast<float>((r0 + dr) * step) - pixel.x(),
                                        static_cast<float>((c0 + dc) * step) - pixel.y())
                            .squaredNorm();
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

void ModelBuildOptions::Check() const {
  const OptionChecker check("ModelBuildOptions");
  check.Require(!work_dir.empty(), "work_dir", "\"\"", "must name a folder for the per-scan results");
  check.Require(upper_face_above_lip_line_mm > 0, "upper_face_above_lip_line_mm", upper_face_above_lip_line_mm,
                "must be > 0");
  check.Require(upper_face_max_azimuth_deg > 0 && upper_face_max_azimuth_deg <= 180, "upper_face_max_azimuth_deg",
                upper_face_max_azimuth_deg, "must be in (0, 180]");
  check.Require(upper_face_height_mm > 0, "upper_face_height_mm", upper_face_height_mm, "must be > 0");
  check.Require(alignment_trim_rounds >= 0, "alignment_trim_rounds", alignment_trim_rounds, "must be >= 0");
  check.Require(alignment_trim_median_factor > 0, "alignment_trim_median_factor", alignment_trim_median_factor,
                "must be > 0");
  check.Require(alignment_trim_min_residual_mm >= 0, "alignment_trim_min_residual_mm", alignment_trim_min_residual_mm,
                "must be >= 0");
  check.Require(inner_mouth_rings >= 1, "inner_mouth_rings", inner_mouth_rings, "must be >= 1");
  check.Require(inner_mouth_depth_mm > 0, "inner_mouth_depth_mm", inner_mouth_depth_mm, "must be > 0");
  check.Require(inner_mouth_narrowing >= 0 && inner_mouth_narrowing <= 1, "inner_mouth_narrowing",
                inner_mouth_narrowing, "must be in [0, 1]");
  check.Require(inner_mouth_facing_point_mm > 0, "inner_mouth_facing_point_mm", inner_mouth_facing_point_mm,
                "must be > 0");
  check.Require(lip_seam_radius_mm >= 0, "lip_seam_radius_mm", lip_seam_radius_mm, "must be >= 0");
  check.Require(midline_half_width_steps > 0, "midline_half_width_steps", midline_half_width_steps, "must be > 0");
  check.Require(chin_min_below_lip_line_mm < chin_max_below_lip_line_mm, "chin_min_below_lip_line_mm",
                chin_min_below_lip_line_mm, "must be < chin_max_below_lip_line_mm");
  check.Require(nose_min_above_lip_line_mm < nose_max_above_lip_line_mm, "nose_min_above_lip_line_mm",
                nose_min_above_lip_line_mm, "must be < nose_max_above_lip_line_mm");
  check.Require(landmark_search_radius_cells >= 0, "landmark_search_radius_cells", landmark_search_radius_cells,
                "must be >= 0");
  check.Require(identity_resample_radius_cells >= 0, "identity_resample_radius_cells", identity_resample_radius_cells,
                "must be >= 0");
  check.Require(teeth_hidden_margin_mm >= 0, "teeth_hidden_margin_mm", teeth_hidden_margin_mm, "must be >= 0");
  check.Require(teeth_occlusion_cell_mm > 0, "teeth_occlusion_cell_mm", teeth_occlusion_cell_mm, "must be > 0");
  check.Require(teeth_occlusion_padding_mm >= 0, "teeth_occlusion_padding_mm", teeth_occlusion_padding_mm,
                "must be >= 0");
  check.Require(reference_landmark_max_distance_mm > 0, "reference_landmark_max_distance_mm",
                reference_landmark_max_distance_mm, "must be > 0");
  check.Require(max_identities >= 0, "max_identities", max_identities, "must be >= 0");
  check.Require(max_identity_components >= 0, "max_identity_components", max_identity_components, "must be >= 0");
  check.Require(max_expression_components >= 0, "max_expression_components", max_expression_components, "must be >= 0");
  check.Nested("correspond", correspond);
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
  j["upper_face_height_mm"] = upper_face_height_mm;
  j["alignment_trim_rounds"] = alignment_trim_rounds;
  j["alignment_trim_median_factor"] = alignment_trim_median_factor;
  j["alignment_trim_min_residual_mm"] = alignment_trim_min_residual_mm;
  j["inner_mouth_narrowing"] = inner_mouth_narrowing;
  j["lip_seam_radius_mm"] = lip_seam_radius_mm;
  j["close_identity_lips"] = close_identity_lips;
  j["inner_mouth_facing_point_mm"] = inner_mouth_facing_point_mm;
  j["midline_half_width_steps"] = midline_half_width_steps;
  j["chin_below_lip_line_mm"] = {chin_min_below_lip_line_mm, chin_max_below_lip_line_mm};
  j["nose_above_lip_line_mm"] = {nose_min_above_lip_line_mm, nose_max_above_lip_line_mm};
  j["landmark_search_radius_cells"] = landmark_search_radius_cells;
  j["identity_resample_radius_cells"] = identity_resample_radius_cells;
  j["teeth_hidden_margin_mm"] = teeth_hidden_margin_mm;
  j["teeth_occlusion_cell_mm"] = teeth_occlusion_cell_mm;
  j["teeth_occlusion_padding_mm"] = teeth_occlusion_padding_mm;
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

nlohmann::json ModelBuildOptions::ProvenanceJson() const {
  nlohmann::json j = ToJson();
  j["reference_landmarks"] = reference_landmarks;
  j["reference_landmark_max_distance_mm"] = reference_landmark_max_distance_mm;
  return j;
}

namespace {

// The reference scan's iBUG annotation: the given file (which must exist), else REFERENCE.landmarks.json
// beside the reference scan when there is one; checked here, before any work is done.
std::string FindReferenceLandmarks(const std::string& expression_reference, const ModelBuildOptions& options) {
  std::string path = options.reference_landmarks;
  if (path.empty()) {
    fs::path beside(expression_reference);
    beside.replace_extension(".landmarks.json");
    if (!fs::exists(beside)) return "";
    path = beside.string();
  }
  if (!fs::is_regular_file(path)) {
    throw FormatError(path, "reference landmarks", "a landmarks file (schemas/landmarks.md)", "no such file");
  }
  ValidateLandmarks(path);
  return path;
}

}  // namespace

BuildInputs DiscoverInputs(const std::string& scans_dir, const ModelBuildOptions& options) {
  options.Check();
  if (!fs::is_directory(scans_dir)) throw FormatError(scans_dir, "scans folder", "a folder of scans", "no such folder");
  BuildInputs in;
  in.scans_dir = scans_dir;
  const fs::path root(scans_dir);
  std::string suggested_reference;
  if (fs::exists(root / "manifest.json")) {
    const nlohmann::json manifest =
        nlohmann::json::parse(ReadFileBytes((root / "manifest.json").string()), nullptr, false);
    if (manifest.is_discarded() || !manifest.contains("scans")) {
      throw FormatError((root / "manifest.json").string(), "scans", "a JSON manifest with a scans list",
                        "something else");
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
    std::string found = FindByLabel(scans, wanted);
    if (found.empty()) throw FormatError(scans_dir, what, "a scan named \"" + wanted + "\"", "none");
    return found;
  };
  if (!options.expression_reference.empty()) {
    in.expression_reference = (root / options.expression_reference).string();
    if (std::find(in.expressions.begin(), in.expressions.end(), in.expression_reference) == in.expressions.end()) {
      throw FormatError(in.expression_reference, "expression reference", "one of the expression scans",
                        "not among them");
    }
  } else if (!suggested_reference.empty()) {
    in.expression_reference = (root / suggested_reference).string();
  } else {
    in.expression_reference = find(in.expressions, "open-2", "expression reference");
  }
  in.identity_reference =
      options.identity_reference.empty() ? in.identities.front() : (root / options.identity_reference).string();
  in.reference_landmarks = FindReferenceLandmarks(in.expression_reference, options);
  in.closed = find(in.expressions, options.closed_label, "closed-mouth scan");
  in.teeth_upper = find(in.expressions, options.teeth_upper_label, "upper teeth scan");
  in.teeth_lower = find(in.expressions, options.teeth_lower_label, "lower teeth scan");
  return in;
}

void RunScanJob(const BuildInputs& inputs, const ModelBuildOptions& options, int job) {
  if (job < 0 || job >= inputs.num_jobs()) {
    throw OptionsError("scan job " + std::to_string(job) + ": must be in [0, " + std::to_string(inputs.num_jobs()) +
                       ")");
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
                               const Eigen::Matrix2Xf& at_pixel, std::vector<std::uint8_t>* ok,
                               int search_radius_cells) {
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
    const int nearest = NearestGridVertex(grid, step_px, at_pixel.col(k), search_radius_cells);
    if (nearest >= 0) {
      out.col(k) = values.col(nearest);
      if (ok) (*ok)[static_cast<size_t>(k)] = 1;
    }
  }
  return out;
}

SimilarityTransform AlignOnSubset(const Eigen::Matrix3Xf& points, const Eigen::Matrix3Xf& reference_points,
                                  const std::vector<int>& subset, const std::vector<std::uint8_t>& measured,
                                  const std::vector<std::uint8_t>& reference_measured, const AlignmentTrim& trim) {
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
  for (int round = 0; round < trim.rounds; ++round) {
    Eigen::VectorXd residual(source.cols());
    for (Eigen::Index i = 0; i < source.cols(); ++i) {
      residual[i] = (pose.Apply(Eigen::Vector3d(source.col(i))) - target.col(i)).norm();
    }
    std::vector<double> sorted(residual.data(), residual.data() + residual.size());
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
    const double limit = std::max(trim.min_residual_mm, trim.median_factor * sorted[sorted.size() / 2]);
    for (Eigen::Index i = 0; i < source.cols(); ++i) weights[i] = residual[i] <= limit ? 1.0 : 0.0;
    if (weights.sum() < 3) break;
    pose = AbsoluteOrientation(source, target, weights);
  }
  return pose;
}

namespace {

// What lives across the stages of BuildModel, filled stage by stage in the order of the pipeline.
struct BuildState {
  BuildState(const BuildInputs& in, const ModelBuildOptions& opt, const BuildProgressCallback& cb)
      : inputs(in), options(opt), progress(cb) {}
  const BuildInputs& inputs;
  const ModelBuildOptions& options;
  const BuildProgressCallback& progress;
  ModelBuildReport report;
  CorrespondStageOptions stage;
  int total_scans = 0, scans_done = 0;

  // Alignment (section 2.4): the expression reference, its mesh and mouth; the examples aligned to it.
  CylindricalScan reference;
  ReferenceMesh mesh;
  MouthRegions mouth;
  std::vector<int> upper_face;                 // reference mesh vertices that define the pose
  std::map<std::string, Example> expressions;  // by scan path
  std::vector<std::string> expression_order;   // the expression stage's order
  Eigen::Matrix3Xf reference_face;
  std::vector<std::uint8_t> reference_measured;

  // The model's mesh: face vertices (outside the reference's opening), inner mouth, upper and lower teeth.
  int n_all = 0, n_face = 0, n_inner = 0, n_upper = 0, n_lower = 0, n_total = 0;
  int inner_begin = 0, upper_begin = 0, lower_begin = 0;
  std::vector<std::uint8_t> keep;  // #n_all: reference mesh vertex kept in the face
  std::vector<int> face_ids;       // new face vertex -> reference mesh vertex
  std::vector<int> new_id;         // reference mesh vertex -> new face vertex, or -1
  InnerMouthLayout inner;
  LipSeam seam;                             // closing the lips of closed examples and of the identities
  std::map<std::pair<int, int>, int> grid;  // reference mesh pixel -> vertex
  TeethMesh upper_teeth, lower_teeth;
  Eigen::Matrix3Xf upper_teeth_mm, lower_teeth_mm;  // reference frame
  Eigen::Matrix3Xf lower_teeth_offset;              // lower teeth relative to the chin tip
  int chin = -1, nose = -1;                         // new face vertex ids (nose may stay -1)
  std::vector<AnnotatedVertex> annotation;          // the reference's iBUG annotation on the reference mesh

  // The expression set E and the identities (section 2.5).
  Eigen::Matrix3Xf closed_full;  // the closed-mouth example's full shape
  Eigen::MatrixXd expression_samples;
  std::vector<std::string> expression_labels;
  int mouth_left = -1, mouth_right = -1, lip_centre = -1;  // reference mesh vertices
  Eigen::MatrixXd identity_shapes, identity_colors;
  std::vector<std::string> identity_labels;

  // PCA (section 2.5) and the model's triangles.
  PcaResult shape_pca, color_pca, expression_pca;
  Eigen::Matrix3Xi cells;

  void StageDone(const std::string& name, Clock::time_point start) {
    report.stages.push_back({name, SecondsSince(start)});
  }
  std::function<void(const std::string&)> ScanProgress(const std::string& stage_name) {
    return [this, stage_name](const std::string& line) {
      ++scans_done;
      if (progress) progress({stage_name, scans_done, total_scans, line});
    };
  }
  // One example's full shape vector: face, inner mouth, upper teeth fixed, lower teeth with the chin.
  Eigen::Matrix3Xf FullShape(const Eigen::Matrix3Xf& face_ref_order, const Eigen::Vector3f& teeth_shift) const {
    Eigen::Matrix3Xf all(3, n_total);
    for (int i = 0; i < n_face; ++i) all.col(i) = face_ref_order.col(face_ids[static_cast<size_t>(i)]);
    if (n_inner > 0) all.middleCols(inner_begin, n_inner) = InnerMouthPoints(inner, all.leftCols(n_face));
    all.middleCols(upper_begin, n_upper) = upper_teeth_mm.colwise() + teeth_shift;
    all.middleCols(lower_begin, n_lower) = lower_teeth_offset.colwise() + Eigen::Vector3f(all.col(chin));
    return all;
  }
  // The centre of mass of the mouth corners and the lip line centre (section 2.5).
  Eigen::Vector3f MouthCentre(const Eigen::Matrix3Xf& face_ref_order) const {
    return (face_ref_order.col(mouth_left) + face_ref_order.col(mouth_right) + face_ref_order.col(lip_centre)) / 3.0f;
  }
};

// 1. Correspondence (section 2.3): the expressions to their reference in batches with bootstrapping.
void CorrespondExpressions(BuildState* s) {
  const auto t = Clock::now();
  s->report.expression_stage = RunCorrespondStage(s->inputs.expression_reference, s->inputs.expressions,
                                                  (fs::path(s->options.work_dir) / "expressions").string(), s->stage,
                                                  s->ScanProgress("correspond expressions"));
  s->StageDone("correspond expressions", t);
}

// ... and the neutral identities to theirs.
void CorrespondIdentities(BuildState* s) {
  const auto t = Clock::now();
  s->report.identity_stage = RunCorrespondStage(s->inputs.identity_reference, s->inputs.identities,
                                                (fs::path(s->options.work_dir) / "identities").string(), s->stage,
                                                s->ScanProgress("correspond identities"));
  s->StageDone("correspond identities", t);
}

// The upper face of section 2.4 on the reference mesh: the band above the lip line within the azimuth window.
std::vector<int> UpperFaceVertices(const BuildState& s) {
  std::vector<int> upper_face;
  const double max_azimuth = s.options.upper_face_max_azimuth_deg * kPi / 180.0;
  for (int k = 0; k < s.mesh.num_vertices(); ++k) {
    const float row = s.mesh.pixel(0, k), col = s.mesh.pixel(1, k);
    const double h_above = (s.mouth.lip_line_centre_px.x() - row) * s.reference.mm_per_h_step;
    const double phi = (col - s.reference.width / 2.0) * s.reference.radians_per_phi_step;
    if (h_above >= s.options.upper_face_above_lip_line_mm && std::abs(phi) <= max_azimuth &&
        h_above <= s.options.upper_face_above_lip_line_mm + s.options.upper_face_height_mm) {
      upper_face.push_back(k);
    }
  }
  return upper_face;
}

AlignmentTrim TrimOptions(const ModelBuildOptions& options) {
  AlignmentTrim trim;
  trim.rounds = options.alignment_trim_rounds;
  trim.median_factor = options.alignment_trim_median_factor;
  trim.min_residual_mm = options.alignment_trim_min_residual_mm;
  return trim;
}

// 2. Alignment (section 2.4) of every expression example on the upper face, found from the reference's
// lip line.
void AlignExpressions(BuildState* s) {
  const auto t = Clock::now();
  s->reference = ReadScan(s->inputs.expression_reference);
  s->mesh = MakeReferenceMesh(s->reference, s->options.correspond.mesh);
  s->mouth = SegmentMouth(s->reference);
  s->upper_face = UpperFaceVertices(*s);
  const std::vector<int>& upper_face = s->upper_face;
  s->report.upper_face_vertices = static_cast<int>(upper_face.size());
  for (const StageScanReport& scan : s->report.expression_stage.scans) {
    s->expressions[scan.scan_path] = LoadExample(scan.output_path);
    s->expression_order.push_back(scan.scan_path);
  }
  const Example& reference_example = s->expressions.at(s->inputs.expression_reference);
  s->reference_face = reference_example.face_mm;
  s->reference_measured = reference_example.measured;
  const Eigen::Matrix3Xf& reference_face = s->reference_face;
  const AlignmentTrim trim = TrimOptions(s->options);
  double rms_sum = 0;
  for (auto& [path, e] : s->expressions) {
    e.to_reference = AlignOnSubset(e.face_mm, reference_face, upper_face, e.measured, s->reference_measured, trim);
    Eigen::Matrix3Xd src(3, static_cast<Eigen::Index>(upper_face.size())),
        dst(3, static_cast<Eigen::Index>(upper_face.size()));
    for (size_t i = 0; i < upper_face.size(); ++i) {
      src.col(static_cast<Eigen::Index>(i)) = e.face_mm.col(upper_face[i]).cast<double>();
      dst.col(static_cast<Eigen::Index>(i)) = reference_face.col(upper_face[i]).cast<double>();
    }
    e.alignment_rms_mm = RmsResidual(e.to_reference, src, dst);
    rms_sum += e.alignment_rms_mm;
    e.face_mm = Transformed(e.to_reference, e.face_mm);
  }
  s->report.alignment_rms_mm = rms_sum / static_cast<double>(s->expressions.size());
  for (const std::string& path : s->expression_order) {
    const Example& e = s->expressions.at(path);
    s->report.alignments.push_back({path, e.label, e.to_reference, e.alignment_rms_mm});
  }
  s->StageDone("align", t);
}

// The face vertices outside the reference's mouth opening, and the inner mouth from the inner lip edge
// back to the pharynx (section 2.4).
void LayOutFaceAndInnerMouth(BuildState* s) {
  const ReferenceMesh& mesh = s->mesh;
  const MouthRegions& mouth = s->mouth;
  s->n_all = mesh.num_vertices();
  const int n_all = s->n_all;
  s->keep.assign(static_cast<size_t>(n_all), 1);
  for (int k = 0; k < n_all; ++k) {
    const int row = static_cast<int>(std::lround(mesh.pixel(0, k))),
              col = static_cast<int>(std::lround(mesh.pixel(1, k)));
    if (!mouth.closed && mouth.opening[mouth.index(row, col)]) s->keep[static_cast<size_t>(k)] = 0;
  }
  s->new_id.assign(static_cast<size_t>(n_all), -1);
  for (int k = 0; k < n_all; ++k) {
    if (s->keep[static_cast<size_t>(k)]) {
      s->new_id[static_cast<size_t>(k)] = static_cast<int>(s->face_ids.size());
      s->face_ids.push_back(k);
    }
  }
  s->n_face = static_cast<int>(s->face_ids.size());
  s->inner.rings = s->options.inner_mouth_rings;
  s->inner.depth_mm = s->options.inner_mouth_depth_mm;
  s->inner.narrowing = s->options.inner_mouth_narrowing;
  s->grid = GridIndex(mesh.pixel);
  s->inner.lip_loop = OpeningBoundaryLoop(mesh, s->keep, s->new_id);
  if (s->inner.lip_loop.size() < 3) s->inner.lip_loop.clear();  // closed reference: no inner mouth
  s->n_inner = s->inner.num_vertices();
  std::vector<int> lip_loop;  // as reference mesh ids (the faces the seam closes are in reference order)
  for (int id : s->inner.lip_loop) lip_loop.push_back(s->face_ids[static_cast<size_t>(id)]);
  s->seam = LipSeam(lip_loop, s->reference_face, s->keep, s->options.lip_seam_radius_mm);
}

// Closed lips (ModelBuildOptions::lip_seam_radius_mm): every expression example whose scan shows no mouth
// opening gets its inner lip edge's chains brought together.
void CloseLipsOfClosedExamples(BuildState* s) {
  if (s->seam.empty()) return;
  double gap_sum = 0;
  for (auto& [path, e] : s->expressions) {
    bool closed = false;
    try {
      closed = SegmentMouth(ReadScan(path)).closed;
    } catch (const FormatError&) {
      closed = false;  // no lips to see: left as matched
    }
    if (!closed) continue;
    gap_sum += s->seam.Close(&e.face_mm);
    ++s->report.lip_seams_closed;
  }
  if (s->report.lip_seams_closed > 0) s->report.lip_seam_mean_gap_mm = gap_sum / s->report.lip_seams_closed;
}

// The chin tip: on the midline, the most forward reference vertex in the chin window below the lip line;
// the nose tip likewise above it.
void FindMidlineLandmarks(BuildState* s) {
  const ModelBuildOptions& options = s->options;
  const ReferenceMesh& mesh = s->mesh;
  const float half_width = static_cast<float>(options.midline_half_width_steps) * options.correspond.mesh.step_px;
  const float chin_lo = static_cast<float>(options.chin_min_below_lip_line_mm);
  const float chin_hi = static_cast<float>(options.chin_max_below_lip_line_mm);
  const float nose_lo = static_cast<float>(options.nose_min_above_lip_line_mm);
  const float nose_hi = static_cast<float>(options.nose_max_above_lip_line_mm);
  float best_chin = -1e30f, best_nose = -1e30f;
  for (int i = 0; i < s->n_face; ++i) {
    const int k = s->face_ids[static_cast<size_t>(i)];
    if (std::abs(mesh.pixel(1, k) - s->reference.width / 2.0f) > half_width) continue;
    const float below = (mesh.pixel(0, k) - s->mouth.lip_line_centre_px.x()) * s->reference.mm_per_h_step;
    const float z = s->reference_face(2, k);
    if (below > chin_lo && below < chin_hi && z > best_chin) {
      best_chin = z;
      s->chin = i;
    }
    if (below < -nose_lo && below > -nose_hi && z > best_nose) {
      best_nose = z;
      s->nose = i;
    }
  }
  if (s->chin < 0) throw FormatError(s->inputs.expression_reference, "chin", "a midline vertex below the lips", "none");
}

// Behind closed lips (section 2.5) no tooth may show: teeth polygons that the closed-mouth example's
// skin does not cover from the front (lateral teeth that the teeth scans show past the mouth corners,
// within the correspondence's error of the skin) are left out.
void HideTeethBehindClosedLips(BuildState* s) {
  const ModelBuildOptions& options = s->options;
  const size_t chin_k = static_cast<size_t>(s->face_ids[static_cast<size_t>(s->chin)]);
  const Eigen::Matrix3Xf& closed_face_mm = s->expressions.at(s->inputs.closed).face_mm;
  const Eigen::Vector3f chin_in_lower_scan =
      s->expressions.at(s->inputs.teeth_lower).face_mm.col(static_cast<Eigen::Index>(chin_k));
  const Eigen::Matrix3Xf lower_in_closed = (s->lower_teeth_mm.colwise() - chin_in_lower_scan).colwise() +
                                           Eigen::Vector3f(closed_face_mm.col(static_cast<Eigen::Index>(chin_k)));
  std::vector<Eigen::Vector3i> face_tris;
  for (int c = 0; c < s->mesh.triangles.cols(); ++c) {
    const Eigen::Vector3i tri = s->mesh.triangles.col(c);
    if (s->keep[static_cast<size_t>(tri[0])] && s->keep[static_cast<size_t>(tri[1])] &&
        s->keep[static_cast<size_t>(tri[2])])
      face_tris.push_back(tri);
  }
  TeethOcclusion occlusion;
  occlusion.margin_mm = static_cast<float>(options.teeth_hidden_margin_mm);
  occlusion.cell_mm = static_cast<float>(options.teeth_occlusion_cell_mm);
  occlusion.padding_mm = static_cast<float>(options.teeth_occlusion_padding_mm);
  const int upper_before =
      KeepHiddenTeeth(closed_face_mm, face_tris, s->upper_teeth_mm, &s->upper_teeth, &s->upper_teeth_mm, occlusion);
  const int lower_before =
      KeepHiddenTeeth(closed_face_mm, face_tris, lower_in_closed, &s->lower_teeth, &s->lower_teeth_mm, occlusion);
  s->report.teeth_vertices_dropped = upper_before - static_cast<int>(s->upper_teeth.points_mm.cols()) + lower_before -
                                     static_cast<int>(s->lower_teeth.points_mm.cols());
}

// 3. The mesh: face, inner mouth and the teeth (section 2.4). Teeth polygons extracted from the two teeth
// scans, moved into the reference frame by those scans' alignment; the lower teeth are measured relative
// to a vertex on the tip of the chin.
void BuildTeethAndInnerMouth(BuildState* s) {
  const auto t = Clock::now();
  LayOutFaceAndInnerMouth(s);
  CloseLipsOfClosedExamples(s);
  const CylindricalScan upper_scan = ReadScan(s->inputs.teeth_upper), lower_scan = ReadScan(s->inputs.teeth_lower);
  s->upper_teeth = ExtractTeeth(upper_scan, Jaw::kUpper);
  s->lower_teeth = ExtractTeeth(lower_scan, Jaw::kLower);
  s->upper_teeth_mm = Transformed(s->expressions.at(s->inputs.teeth_upper).to_reference, s->upper_teeth.points_mm);
  s->lower_teeth_mm = Transformed(s->expressions.at(s->inputs.teeth_lower).to_reference, s->lower_teeth.points_mm);
  FindMidlineLandmarks(s);
  HideTeethBehindClosedLips(s);
  s->n_upper = static_cast<int>(s->upper_teeth_mm.cols());
  s->n_lower = static_cast<int>(s->lower_teeth_mm.cols());
  s->n_total = s->n_face + s->n_inner + s->n_upper + s->n_lower;
  s->inner_begin = s->n_face;
  s->upper_begin = s->n_face + s->n_inner;
  s->lower_begin = s->upper_begin + s->n_upper;
  const Eigen::Vector3f chin_in_teeth_scan =
      s->expressions.at(s->inputs.teeth_lower).face_mm.col(s->face_ids[static_cast<size_t>(s->chin)]);
  s->lower_teeth_offset = s->lower_teeth_mm.colwise() - chin_in_teeth_scan;
  s->StageDone("teeth and inner mouth", t);
}

// 4. The expression set E (section 2.5): displacements from the closed-mouth example.
void CollectExpressionSet(BuildState* s) {
  const int n_total = s->n_total;
  s->closed_full = s->FullShape(s->expressions.at(s->inputs.closed).face_mm, Eigen::Vector3f::Zero());
  s->expression_samples.resize(3 * n_total, static_cast<Eigen::Index>(s->expression_order.size()));
  for (size_t i = 0; i < s->expression_order.size(); ++i) {
    const Example& e = s->expressions.at(s->expression_order[i]);
    const Eigen::Matrix3Xf d = s->FullShape(e.face_mm, Eigen::Vector3f::Zero()) - s->closed_full;
    s->expression_samples.col(static_cast<Eigen::Index>(i)) =
        Eigen::Map<const Eigen::VectorXf>(d.data(), 3 * n_total).cast<double>();
    std::string label = e.label.empty() ? fs::path(e.path).stem().string() : e.label;
    s->expression_labels.push_back(label);
  }
}

// Position on the identity reference of every expression-reference vertex: the closed-mouth scan's match
// to the expression reference, continued by the flow from the closed-mouth scan to the identity reference.
Eigen::Matrix2Xf OnIdentityReference(const BuildState& s, const CylindricalScan& closed_scan,
                                     const CylindricalScan& identity_reference) {
  const ScanFlow link = ComputeScanFlow(closed_scan, identity_reference, ScanFlowOptions::CrossSubject());
  const CorrespondenceFile closed_corr = ReadCorrespondenceFile([&] {
    for (const StageScanReport& scan : s.report.expression_stage.scans) {
      if (scan.scan_path == s.inputs.closed) return scan.output_path;
    }
    return std::string();
  }());
  Eigen::Matrix2Xf on_identity_reference(2, s.n_all);
  for (int k = 0; k < s.n_all; ++k) {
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
  return on_identity_reference;
}

// The reference mesh vertices of the mouth corners and the lip line centre (section 2.5).
void FindMouthLandmarks(BuildState* s) {
  const int step_px = s->options.correspond.mesh.step_px, radius = s->options.landmark_search_radius_cells;
  s->mouth_left = NearestGridVertex(s->grid, step_px, s->mouth.left_corner_px, radius, &s->keep);
  s->mouth_right = NearestGridVertex(s->grid, step_px, s->mouth.right_corner_px, radius, &s->keep);
  s->lip_centre = NearestGridVertex(s->grid, step_px, s->mouth.lip_line_centre_px, radius, &s->keep);
  if (s->mouth_left < 0 || s->mouth_right < 0 || s->lip_centre < 0) {
    throw FormatError(s->inputs.expression_reference, "mouth landmarks", "vertices at the mouth corners and lip line",
                      "none");
  }
}

// The reference scan's hand annotation of the iBUG points (issue 14), each on the nearest face vertex of
// the reference mesh, where the annotated point lies on the surface the scan shows (not in the mouth
// opening, which the face mesh leaves out).
void LocateAnnotatedLandmarks(BuildState* s) {
  const std::string& path = s->inputs.reference_landmarks;
  if (path.empty()) return;
  const Landmarks2D landmarks = ReadLandmarks(path);
  std::vector<std::uint8_t> surface(s->mouth.opening.size(), 1);
  for (std::size_t i = 0; i < surface.size(); ++i) surface[i] = s->mouth.opening[i] ? 0 : 1;
  s->annotation = MapAnnotationToVertices(landmarks, path, s->reference, s->mesh.pixel, s->keep, surface,
                                          s->options.reference_landmark_max_distance_mm);
  ModelBuildReport& r = s->report;
  r.reference_landmarks = path;
  r.landmarks_annotated = static_cast<int>(s->annotation.size());
  double sum = 0;
  for (const AnnotatedVertex& a : s->annotation) {
    if (a.vertex < 0) continue;
    ++r.landmarks_on_mesh;
    sum += a.distance_mm;
    r.landmark_max_distance_mm = std::max(r.landmark_max_distance_mm, a.distance_mm);
  }
  if (r.landmarks_on_mesh > 0) r.landmark_mean_distance_mm = sum / r.landmarks_on_mesh;
}

// One identity's colour vector: the face's resampled colour, the inner mouth's and the teeth's fixed.
Eigen::Matrix3Xf IdentityColor(const BuildState& s, const Eigen::MatrixXf& resampled,
                               const Eigen::Matrix3Xf& inner_colors) {
  Eigen::Matrix3Xf color(3, s.n_total);
  for (int i = 0; i < s.n_face; ++i) color.col(i) = resampled.block<3, 1>(3, s.face_ids[static_cast<size_t>(i)]);
  if (s.n_inner > 0) color.middleCols(s.inner_begin, s.n_inner) = inner_colors;
  color.middleCols(s.upper_begin, s.n_upper) = s.upper_teeth.color;
  color.middleCols(s.lower_begin, s.n_lower) = s.lower_teeth.color;
  return color;
}

// 5. Identities joined (section 2.5): their reference matched to the closed-mouth scan; every identity
// resampled through that mapping, aligned on the upper face to the closed example, teeth placed behind
// its lips relative to the centre of the mouth corners and the lip line centre.
void JoinIdentities(BuildState* s) {
  const ModelBuildOptions& options = s->options;
  const int n_total = s->n_total, lower_begin = s->lower_begin, n_lower = s->n_lower;
  const CylindricalScan closed_scan = ReadScan(s->inputs.closed);
  const CylindricalScan identity_reference = ReadScan(s->inputs.identity_reference);
  const Eigen::Matrix2Xf on_identity_reference = OnIdentityReference(*s, closed_scan, identity_reference);
  const ReferenceMesh identity_mesh = MakeReferenceMesh(identity_reference, options.correspond.mesh);
  FindMouthLandmarks(s);
  const Eigen::Vector3f closed_mouth_centre = s->MouthCentre(s->expressions.at(s->inputs.closed).face_mm);
  const Eigen::Matrix3Xf closed_face = s->expressions.at(s->inputs.closed).face_mm;
  const std::vector<std::uint8_t> closed_measured = s->expressions.at(s->inputs.closed).measured;
  const Eigen::Matrix3Xf inner_colors = InnerMouthColors(s->inner);
  const AlignmentTrim trim = TrimOptions(options);
  const std::vector<StageScanReport>& scans = s->report.identity_stage.scans;
  s->identity_shapes.resize(3 * n_total, static_cast<Eigen::Index>(scans.size()));
  s->identity_colors.resize(3 * n_total, static_cast<Eigen::Index>(scans.size()));
  for (size_t j = 0; j < scans.size(); ++j) {
    const CorrespondenceFile id = ReadCorrespondenceFile(scans[j].output_path);
    Eigen::MatrixXf values(6, id.shape_mm.cols());
    values.topRows(3) = id.shape_mm;
    values.bottomRows(3) = id.color;
    std::vector<std::uint8_t> ok;
    const Eigen::MatrixXf resampled =
        ResampleOnGrid(values, identity_mesh.pixel, options.correspond.mesh.step_px, on_identity_reference, &ok,
                       options.identity_resample_radius_cells);
    Eigen::Matrix3Xf face = resampled.topRows(3);
    const SimilarityTransform pose = AlignOnSubset(face, closed_face, s->upper_face, ok, closed_measured, trim);
    face = Transformed(pose, face);
    if (options.close_identity_lips) s->seam.Close(&face);
    const Eigen::Vector3f shift = s->MouthCentre(face) - closed_mouth_centre;
    Eigen::Matrix3Xf shape = s->FullShape(face, shift);
    // Lower teeth: the closed example's, shifted with the mouth like the upper ones (not with this
    // person's chin: the teeth sit behind closed lips at a fixed position, section 2.5).
    shape.middleCols(lower_begin, n_lower) = s->closed_full.middleCols(lower_begin, n_lower).colwise() + shift;
    s->identity_shapes.col(static_cast<Eigen::Index>(j)) =
        Eigen::Map<const Eigen::VectorXf>(shape.data(), 3 * n_total).cast<double>();
    const Eigen::Matrix3Xf color = IdentityColor(*s, resampled, inner_colors);
    s->identity_colors.col(static_cast<Eigen::Index>(j)) =
        Eigen::Map<const Eigen::VectorXf>(color.data(), 3 * n_total).cast<double>();
    s->identity_labels.push_back(fs::path(scans[j].scan_path).stem().string());
  }
}

// 6. PCA (section 2.5), kept separate: identity shape and colour, expression displacements.
void ComputeModelPca(BuildState* s) {
  const auto t = Clock::now();
  PcaOptions identity_pca;
  identity_pca.max_components = s->options.max_identity_components;
  PcaOptions expression_pca;
  expression_pca.max_components = s->options.max_expression_components;
  s->shape_pca = ComputePca(s->identity_shapes, identity_pca);
  s->color_pca = ComputePca(s->identity_colors, identity_pca);
  s->expression_pca = ComputePca(s->expression_samples, expression_pca);
  s->StageDone("PCA", t);
}

// The inner mouth's triangles in model vertex ids, each turned to face a point in front of the mouth.
void AppendInnerMouthTriangles(const BuildState& s, std::vector<Eigen::Vector3i>* tris) {
  const Eigen::Matrix3Xi inner_tris = InnerMouthTriangles(s.inner);
  const Eigen::Matrix3Xf reference_full = s.FullShape(s.reference_face, Eigen::Vector3f::Zero());
  Eigen::Vector3f front = Eigen::Vector3f::Zero();
  for (int id : s.inner.lip_loop) front += reference_full.col(id);
  front /= static_cast<float>(s.inner.lip_loop.size());
  front.z() += static_cast<float>(s.options.inner_mouth_facing_point_mm);  // the inner surface faces it
  for (int c = 0; c < inner_tris.cols(); ++c) {
    Eigen::Vector3i tri;
    for (int q = 0; q < 3; ++q) {
      const int v = inner_tris(q, c);
      tri[q] = v < 0 ? -v - 1 : s.inner_begin + v;
    }
    const Eigen::Vector3f p0 = reference_full.col(tri[0]), p1 = reference_full.col(tri[1]),
                          p2 = reference_full.col(tri[2]);
    const Eigen::Vector3f normal = (p1 - p0).cross(p2 - p0);
    if (normal.dot(front - (p0 + p1 + p2) / 3.0f) < 0) std::swap(tri[1], tri[2]);
    tris->push_back(tri);
  }
}

// The model's triangles: face, inner mouth, upper and lower teeth.
Eigen::Matrix3Xi ModelTriangles(const BuildState& s) {
  std::vector<Eigen::Vector3i> tris;
  for (int c = 0; c < s.mesh.triangles.cols(); ++c) {
    const Eigen::Vector3i tri = s.mesh.triangles.col(c);
    const int a = s.new_id[static_cast<size_t>(tri[0])], b = s.new_id[static_cast<size_t>(tri[1])],
              d = s.new_id[static_cast<size_t>(tri[2])];
    if (a >= 0 && b >= 0 && d >= 0) tris.emplace_back(a, b, d);
  }
  if (s.n_inner > 0) AppendInnerMouthTriangles(s, &tris);
  for (const auto& [teeth, begin] :
       {std::pair<const TeethMesh*, int>{&s.upper_teeth, s.upper_begin}, {&s.lower_teeth, s.lower_begin}}) {
    for (int c = 0; c < teeth->triangles.cols(); ++c) tris.emplace_back(teeth->triangles.col(c).array() + begin);
  }
  Eigen::Matrix3Xi cells(3, static_cast<Eigen::Index>(tris.size()));
  for (size_t i = 0; i < tris.size(); ++i) cells.col(static_cast<Eigen::Index>(i)) = tris[i];
  return cells;
}

// The segment of every model vertex, the teeth's vertex lists and the chin that carries the lower teeth.
void FillSegmentsAndTeeth(const BuildState& s, ModelExtension* ext) {
  ext->vertex_segments.assign(static_cast<size_t>(s.n_total), static_cast<std::uint8_t>(Segment::kSkin));
  for (int i = 0; i < s.n_face; ++i) {
    const int k = s.face_ids[static_cast<size_t>(i)];
    const int row = static_cast<int>(std::lround(s.mesh.pixel(0, k))),
              col = static_cast<int>(std::lround(s.mesh.pixel(1, k)));
    if (s.mouth.lips[s.mouth.index(row, col)])
      ext->vertex_segments[static_cast<size_t>(i)] = static_cast<std::uint8_t>(Segment::kLips);
  }
  for (int i = 0; i < s.n_inner; ++i)
    ext->vertex_segments[static_cast<size_t>(s.inner_begin) + static_cast<size_t>(i)] =
        static_cast<std::uint8_t>(Segment::kMouthInterior);
  for (int i = 0; i < s.n_upper; ++i) {
    ext->vertex_segments[static_cast<size_t>(s.upper_begin) + static_cast<size_t>(i)] =
        static_cast<std::uint8_t>(Segment::kUpperTeeth);
    ext->teeth.upper_teeth_vertices.push_back(s.upper_begin + i);
  }
  for (int i = 0; i < s.n_lower; ++i) {
    ext->vertex_segments[static_cast<size_t>(s.lower_begin) + static_cast<size_t>(i)] =
        static_cast<std::uint8_t>(Segment::kLowerTeeth);
    ext->teeth.lower_teeth_vertices.push_back(s.lower_begin + i);
  }
  ext->teeth.chin_vertex = s.n_lower > 0 ? s.chin : -1;
  if (s.n_lower > 0) ext->teeth.lower_teeth_offset_from_chin_mm = s.lower_teeth_offset.rowwise().mean();
}

// The examples' coefficients, labels made unique ("aa", "aa-2", ...).
void FillExamples(const BuildState& s, ModelExtension* ext) {
  for (size_t i = 0; i < s.expression_labels.size(); ++i) {
    std::string label = s.expression_labels[i];
    for (int dup = 2; std::any_of(ext->expression_examples.begin(), ext->expression_examples.end(),
                                  [&](const ExpressionExample& x) { return x.label == label; });
         ++dup) {
      label = s.expression_labels[i] + "-" + std::to_string(dup);
    }
    ext->expression_examples.push_back(
        {label, s.expression_pca.scores.col(static_cast<Eigen::Index>(i)).cast<float>()});
  }
  for (size_t j = 0; j < s.identity_labels.size(); ++j) {
    ext->identity_examples.push_back({s.identity_labels[j],
                                      s.shape_pca.scores.col(static_cast<Eigen::Index>(j)).cast<float>(),
                                      s.color_pca.scores.col(static_cast<Eigen::Index>(j)).cast<float>()});
  }
}

// Where every vertex sits on the reference scan's cylinder (h, phi): face vertices where they were
// sampled, the others from their mean position.
void FillReferenceCylinder(const BuildState& s, const Eigen::Matrix3Xf& mean_points, ModelExtension* ext) {
  const CylindricalScan& reference = s.reference;
  ext->reference_h_phi.resize(2, s.n_total);
  for (int v = 0; v < s.n_total; ++v) {
    const Eigen::Vector3f p = mean_points.col(v) - reference.axis_origin_mm;
    ext->reference_h_phi.col(v) = Eigen::Vector2f(p.y(), std::atan2(p.x(), p.z()));
  }
  for (int i = 0; i < s.n_face; ++i) {  // face vertices: where they sit on the reference scan
    const int k = s.face_ids[static_cast<size_t>(i)];
    ext->reference_h_phi.col(i) =
        Eigen::Vector2f((reference.height / 2.0f - s.mesh.pixel(0, k)) * reference.mm_per_h_step,
                        (s.mesh.pixel(1, k) - reference.width / 2.0f) * reference.radians_per_phi_step);
  }
}

// The iBUG-68 points on the model: without an annotation of the reference, those the builder finds
// (mouth corners 48 and 54, inner lip centres 62 and 66 on the lip line's centre, chin tip 8, nose tip
// 30), the rest -1; with one, each annotated point's vertex, those six where the annotation has no point,
// and every located point also as a named landmark "ibug68.NN" at its mean position (Basel layout).
void FillIbug68(const BuildState& s, const Eigen::Matrix3Xf& mean_points, ModelFile* model, ModelExtension* ext) {
  std::vector<std::int32_t>& ibug = ext->ibug68_vertices;
  ibug.assign(kIbug68Points, -1);
  ibug[48] = s.new_id[static_cast<size_t>(s.mouth_right)];
  ibug[54] = s.new_id[static_cast<size_t>(s.mouth_left)];
  ibug[62] = s.new_id[static_cast<size_t>(s.lip_centre)];
  ibug[66] = ibug[62];
  ibug[8] = s.chin;
  if (s.nose >= 0) ibug[30] = s.nose;
  if (s.inputs.reference_landmarks.empty()) return;
  for (const AnnotatedVertex& a : s.annotation) {
    ibug[static_cast<size_t>(a.ibug_id)] = a.vertex < 0 ? -1 : s.new_id[static_cast<size_t>(a.vertex)];
  }
  for (int i = 0; i < kIbug68Points; ++i) {
    const int v = ibug[static_cast<size_t>(i)];
    if (v >= 0) model->landmarks.push_back({Ibug68LandmarkId(i), mean_points.col(v), Ibug68Description(i)});
  }
}

// 7. The model file: the PCA blocks on the model's mesh, landmarks and the extension.
ModelFile WriteModel(BuildState* s) {
  ModelFile model;
  model.version_major = 0;
  model.version_minor = 9;
  s->cells = ModelTriangles(*s);
  const Eigen::Matrix3Xi& cells = s->cells;
  model.shape = MakePcaBlock(s->shape_pca, cells, "gravis::MeshShapeRepresenter");
  model.color = MakePcaBlock(s->color_pca, cells, "gravis::MeshColorRepresenter");
  model.expression = MakePcaBlock(s->expression_pca, cells, "gravis::MeshExpressionRepresenter");
  const Eigen::Matrix3Xf mean_points = AsPoints(model.shape.mean);
  for (PcaBlock* b : {&model.shape, &model.color, &*model.expression}) b->points = mean_points;
  const int left_id = s->new_id[static_cast<size_t>(s->mouth_left)],
            right_id = s->new_id[static_cast<size_t>(s->mouth_right)];
  const int centre_id = s->new_id[static_cast<size_t>(s->lip_centre)];
  const int chin = s->chin, nose = s->nose;
  model.landmarks = {{"mouth.corner.left", mean_points.col(left_id), "left corner of the mouth (subject's left)"},
                     {"mouth.corner.right", mean_points.col(right_id), "right corner of the mouth"},
                     {"lipline.centre", mean_points.col(centre_id), "centre of the lip line (section 2.5)"},
                     {"chin.tip", mean_points.col(chin), "tip of the chin: carries the lower teeth (section 2.4)"}};
  if (nose >= 0) model.landmarks.push_back({"nose.tip", mean_points.col(nose), "tip of the nose"});

  ModelExtension ext;
  FillSegmentsAndTeeth(*s, &ext);
  FillIbug68(*s, mean_points, &model, &ext);
  s->report.ibug68_vertices = static_cast<int>(
      std::count_if(ext.ibug68_vertices.begin(), ext.ibug68_vertices.end(), [](int v) { return v >= 0; }));
  FillExamples(*s, &ext);
  ext.shape_stddev = StandardDeviations(model.shape);
  ext.color_stddev = StandardDeviations(model.color);
  ext.expression_stddev = StandardDeviations(*model.expression);
  FillReferenceCylinder(*s, mean_points, &ext);
  std::vector<std::string> input_paths = s->inputs.expressions;
  input_paths.insert(input_paths.end(), s->inputs.identities.begin(), s->inputs.identities.end());
  if (!s->inputs.reference_landmarks.empty()) input_paths.push_back(s->inputs.reference_landmarks);
  ext.provenance = MakeProvenance(input_paths, s->options.ProvenanceJson().dump(), GitCommit());
  model.extension = ext;
  return model;
}

}  // namespace

ModelFile BuildModel(const BuildInputs& inputs, const ModelBuildOptions& options, ModelBuildReport* report_out,
                     const BuildProgressCallback& progress) {
  options.Check();
  const auto build_start = Clock::now();
  BuildState s(inputs, options, progress);
  s.report.skipped = inputs.skipped;
  s.report.expressions = static_cast<int>(inputs.expressions.size());
  s.report.identities = static_cast<int>(inputs.identities.size());
  s.total_scans = inputs.num_jobs();
  s.stage = StageOptions(options);

  CorrespondExpressions(&s);
  CorrespondIdentities(&s);
  if (progress) progress({"assemble", s.total_scans, s.total_scans, "alignment, teeth, joining, PCA"});
  AlignExpressions(&s);
  BuildTeethAndInnerMouth(&s);
  LocateAnnotatedLandmarks(&s);
  const auto join_start = Clock::now();
  CollectExpressionSet(&s);
  JoinIdentities(&s);
  s.StageDone("join identities", join_start);
  ComputeModelPca(&s);
  ModelFile model = WriteModel(&s);

  ModelBuildReport& report = s.report;
  report.vertices = s.n_total;
  report.triangles = static_cast<int>(s.cells.cols());
  report.face_vertices = s.n_face;
  report.inner_mouth_vertices = s.n_inner;
  report.upper_teeth_vertices = s.n_upper;
  report.lower_teeth_vertices = s.n_lower;
  report.seconds = SecondsSince(build_start);
  CheckModel(model, "built model");
  if (report_out) *report_out = report;
  return model;
}

std::string ModelBuildReport::Summary() const {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(2);
  out << "model: " << vertices << " vertices (" << face_vertices << " face, " << inner_mouth_vertices
      << " inner mouth, " << upper_teeth_vertices << " upper teeth, " << lower_teeth_vertices << " lower teeth), "
      << triangles << " triangles\n";
  out << "examples: " << expressions << " expression scans, " << identities << " identities";
  if (!skipped.empty()) out << ", " << skipped.size() << " skipped";
  out << "\n";
  int scans = 0, reused = 0, computed = 0;
  for (const StageReport* s : {&expression_stage, &identity_stage}) {
    for (const StageScanReport& r : s->scans) {
      ++scans;
      reused += r.matches_reused;
      computed += r.matches_computed;
    }
  }
  out << "scans matched: " << scans << " (" << computed << " matches computed, " << reused
      << " reused from the cache)\n";
  if (teeth_vertices_dropped > 0)
    out << "teeth: " << teeth_vertices_dropped << " extracted vertices not hidden behind the closed lips, left out\n";
  out << "alignment on " << upper_face_vertices << " upper-face vertices: mean residual " << alignment_rms_mm
      << " mm\n";
  if (lip_seams_closed > 0) {
    out << "closed lips: " << lip_seams_closed << " examples, inner lip edges " << lip_seam_mean_gap_mm
        << " mm apart on average before closing\n";
  }
  out << "iBUG-68 points on the model: " << ibug68_vertices << " of 68";
  if (!reference_landmarks.empty()) {
    out << " (" << landmarks_on_mesh << " of " << landmarks_annotated << " annotated in " << reference_landmarks
        << "; annotation to vertex mean " << landmark_mean_distance_mm << " mm, max " << landmark_max_distance_mm
        << " mm)";
  }
  out << "\n";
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
  j["lip_seams_closed"] = lip_seams_closed;
  j["lip_seam_mean_gap_mm"] = lip_seam_mean_gap_mm;
  j["alignment_rms_mm"] = alignment_rms_mm;
  j["teeth_vertices_dropped"] = teeth_vertices_dropped;
  j["ibug68_vertices"] = ibug68_vertices;
  j["reference_landmarks"] = {{"file", reference_landmarks},
                              {"annotated", landmarks_annotated},
                              {"on_mesh", landmarks_on_mesh},
                              {"mean_distance_mm", landmark_mean_distance_mm},
                              {"max_distance_mm", landmark_max_distance_mm}};
  j["seconds"] = seconds;
  for (const BuildStageTime& s : stages) j["stage_seconds"][s.name] = s.seconds;
  j["expression_correspondence"] = nlohmann::json::parse(expression_stage.ToJson());
  j["identity_correspondence"] = nlohmann::json::parse(identity_stage.ToJson());
  return j;
}

}  // namespace mm
