#include "builder/correspondence/correspond_stage.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "builder/core/scan_preview.h"
#include "builder/correspondence/correspondence_preview.h"
#include "builder/correspondence/correspondence_truth.h"
#include "formats/atomic_file.h"
#include "formats/correspondence_file.h"
#include "formats/error.h"
#include "formats/ground_truth.h"
#include "formats/options.h"
#include "formats/sha256.h"

namespace fs = std::filesystem;

namespace mm {

void CorrespondStageOptions::Check() const {
  const OptionChecker check("CorrespondStageOptions");
  check.Require(batches >= 1, "batches", batches, "must be >= 1");
  check.Require(threads >= 1, "threads", threads, "must be >= 1");
  check.Nested("flow", flow);
  check.Nested("mesh", mesh);
  check.Nested("bootstrap", bootstrap);
}

std::string FindGroundTruth(const std::string& scan_path) {
  std::error_code ec;
  fs::path scan = fs::absolute(scan_path, ec);
  for (fs::path dir = scan.parent_path(); !dir.empty() && dir != dir.root_path(); dir = dir.parent_path()) {
    if (!fs::exists(dir / "manifest.json", ec)) continue;
    fs::path relative = fs::relative(scan, dir, ec);
    fs::path truth = dir / "ground-truth" / relative;
    truth.replace_extension(".mmgt");
    return fs::exists(truth, ec) ? truth.string() : std::string();
  }
  return {};
}

namespace {

// Batches from the synthetic dataset's manifest (scan file -> batch), if the scans come with one.
std::map<std::string, int> ManifestBatches(const std::string& scan_path) {
  std::map<std::string, int> batches;
  std::error_code ec;
  const fs::path scan = fs::absolute(scan_path, ec);
  for (fs::path dir = scan.parent_path(); !dir.empty() && dir != dir.root_path(); dir = dir.parent_path()) {
    const fs::path manifest = dir / "manifest.json";
    if (!fs::exists(manifest, ec)) continue;
    try {
      const nlohmann::json j = nlohmann::json::parse(ReadFileBytes(manifest.string()));
      for (const auto& s : j.at("scans")) {
        if (s.contains("batch") && s["batch"].is_number_integer() && s["batch"].get<int>() > 0) {
          batches[(dir / s.at("file").get<std::string>()).lexically_normal().string()] = s["batch"].get<int>();
        }
      }
    } catch (const std::exception& e) {
      throw FormatError(manifest.string(), "batches", "a dataset manifest with scans[].file and batch", e.what());
    }
    break;
  }
  return batches;
}

struct Truth {
  ScanGroundTruth truth;
  bool present = false;
};

Truth LoadTruth(const std::string& scan_path) {
  Truth t;
  const std::string path = FindGroundTruth(scan_path);
  if (path.empty()) return t;
  t.truth = ReadGroundTruth(path);
  t.present = true;
  return t;
}

// Mean squared colour difference between the reference's vertices and the matched points: the texture
// term of eq. (4) after matching.
double ColorResidual(const FaceVectors& reference, const FaceVectors& match) {
  double sum = 0;
  int n = 0;
  for (size_t k = 0; k < match.measured.size(); ++k) {
    if (!match.measured[k]) continue;
    sum += (match.color.segment<3>(3 * static_cast<Eigen::Index>(k)) -
            reference.color.segment<3>(3 * static_cast<Eigen::Index>(k)))
               .squaredNorm();
    ++n;
  }
  return n > 0 ? sum / n : 0;
}

std::string OutputName(const std::string& scan_path, const std::string& out_dir) {
  std::string stem = fs::path(scan_path).stem().string();
  const std::string parent = fs::path(scan_path).parent_path().filename().string();
  if (!parent.empty()) stem = parent + "-" + stem;
  return (fs::path(out_dir) / (stem + ".corr.h5")).string();
}

// What the stage knows of the two scans of a match, for its correspondence file.
struct MatchFileContext {
  const ReferenceMesh* mesh = nullptr;
  std::string reference_path, reference_sha;
  int reference_height = 0, reference_width = 0;
  std::string scan_path, scan_sha;
  const CylindricalScan* scan = nullptr;
};

// The correspondence file of a match (positions clamped into the scan, colours into [0, 1], as the format
// requires).
CorrespondenceFile MakeCorrespondenceFile(const MatchFileContext& c, const ScanMatch& match, bool write_flow) {
  CorrespondenceFile file;
  file.reference_path = c.reference_path;
  file.reference_sha256 = c.reference_sha;
  file.reference_height = c.reference_height;
  file.reference_width = c.reference_width;
  file.scan_path = c.scan_path;
  file.scan_sha256 = c.scan_sha;
  file.scan_height = c.scan->height;
  file.scan_width = c.scan->width;
  file.scan_label = c.scan->expression_label;
  file.subject_id = c.scan->subject_id;
  const int n = c.mesh->num_vertices();
  file.reference_pixel = c.mesh->pixel;
  file.scan_pixel = match.scan_pixel;
  for (int k = 0; k < n; ++k) {
    file.scan_pixel(0, k) = std::clamp(file.scan_pixel(0, k), 0.f, static_cast<float>(c.scan->height) - 1e-3f);
    file.scan_pixel(1, k) = WrapColumn(file.scan_pixel(1, k), c.scan->width);
  }
  file.shape_mm = Eigen::Map<const Eigen::Matrix3Xf>(match.vectors.shape_mm.data(), 3, n);
  file.color = Eigen::Map<const Eigen::Matrix3Xf>(match.vectors.color.data(), 3, n).cwiseMax(0.f).cwiseMin(1.f);
  file.measured = match.vectors.measured;
  file.triangles = c.mesh->triangles;
  if (write_flow && match.method != "bootstrap") {
    file.flow_d_row = match.flow.d_row;
    file.flow_d_col = match.flow.d_col;
    file.flow_confidence = match.flow.confidence;
  }
  file.stats.method = match.method;
  file.stats.seconds = match.seconds;
  file.stats.final_cost = match.flow_stats.final_cost;
  int measured = 0;
  for (std::uint8_t m : match.vectors.measured) measured += m;
  file.stats.measured_fraction = static_cast<double>(measured) / n;
  return file;
}

// The match as stored in a correspondence file (without the dense flow unless stored).
ScanMatch MatchFromFile(const CorrespondenceFile& file) {
  ScanMatch match;
  const Eigen::Index n = file.shape_mm.cols();
  match.vectors.shape_mm = Eigen::Map<const Eigen::VectorXf>(file.shape_mm.data(), 3 * n);
  match.vectors.color = Eigen::Map<const Eigen::VectorXf>(file.color.data(), 3 * n);
  match.vectors.measured = file.measured;
  match.vectors.scan_pixel = file.scan_pixel;
  match.vectors.measured_fraction = file.stats.measured_fraction;
  match.scan_pixel = file.scan_pixel;
  match.method = file.stats.method;
  match.seconds = file.stats.seconds;
  match.flow_stats.final_cost = file.stats.final_cost;
  if (!file.flow_d_row.empty()) {
    match.flow.height = file.scan_height;
    match.flow.width = file.scan_width;
    match.flow.d_row = file.flow_d_row;
    match.flow.d_col = file.flow_d_col;
    match.flow.confidence = file.flow_confidence;
  }
  return match;
}

}  // namespace

std::string StageReport::ToJson() const {
  nlohmann::json j;
  j["format"] = "mm-correspondence-report";
  j["version"] = "1.0";
  j["seconds"] = seconds;
  j["scans"] = nlohmann::json::array();
  for (const StageScanReport& s : scans) {
    nlohmann::json e;
    e["scan"] = s.scan_path;
    e["output"] = s.output_path;
    e["label"] = s.label;
    e["batch"] = s.batch;
    e["method"] = s.method;
    e["seconds"] = s.seconds;
    e["measured_fraction"] = s.measured_fraction;
    e["from_cache"] = s.from_cache;
    e["matches_reused"] = s.matches_reused;
    e["matches_computed"] = s.matches_computed;
    if (s.batch > 1) {
      e["direct_color_residual"] = s.direct_color_residual;
      e["bootstrap_color_residual"] = s.bootstrap_color_residual;
    }
    if (s.has_truth) {
      e["mean_mm"] = s.mean_mm;
      e["p95_mm"] = s.p95_mm;
      e["vertices_evaluated"] = s.truth_vertices;
      if (s.compared) {
        // Both matches of a later batch, measured: the direct flow and the bootstrapped one.
        e["direct_mean_mm"] = s.method == "bootstrap" ? s.direct_mean_mm : s.mean_mm;
        e["direct_p95_mm"] = s.method == "bootstrap" ? s.direct_p95_mm : s.p95_mm;
        e["bootstrap_mean_mm"] = s.method == "bootstrap" ? s.mean_mm : s.bootstrap_mean_mm;
        e["bootstrap_p95_mm"] = s.method == "bootstrap" ? s.p95_mm : s.bootstrap_p95_mm;
      }
    }
    j["scans"].push_back(e);
  }
  return j.dump(2) + "\n";
}

namespace {

// One scan of the stage, from its file to its written correspondence file and report entry.
struct StageItem {
  std::string path;
  CylindricalScan scan;
  Truth truth;
  int batch = 1;  // 0 until assigned (no manifest entry, or bootstrapping off)
  std::string sha;
  ScanMatch direct, final_match, rejected;  // rejected: a bootstrapped match the colour residual turned down
  std::string direct_key, final_key;        // cache keys (also when no cache is used: they name the inputs)
  bool bootstrap_rejected = false, direct_cached = false, boot_cached = false;
  StageScanReport report;
};

// What every step of the stage shares: the options, the reference read once, and the progress count.
struct StageContext {
  const CorrespondStageOptions& options;
  std::string out_dir;
  std::string reference_path, reference_sha;
  CylindricalScan reference;
  Truth reference_truth;
  ReferenceMesh mesh;
  FaceVectors reference_vectors;                          // the reference's own vectors (zero flow)
  std::unique_ptr<GroundTruthLocator> reference_locator;  // null without the reference's ground truth
  std::string salt;  // what else the cache keys depend on: the caller's salt and the mesh
  std::function<void(const std::string&)> progress;
  std::mutex progress_mutex;
  int done = 0, total = 0;
};

void LoadReference(const std::string& reference_path, StageContext* ctx) {
  const CorrespondStageOptions& options = ctx->options;
  ctx->reference_path = reference_path;
  ctx->reference = ReadScan(reference_path);
  ctx->reference_sha = Sha256FileHex(reference_path);
  ctx->reference_truth = LoadTruth(reference_path);
  ctx->mesh = MakeReferenceMesh(ctx->reference, options.mesh);
  ctx->reference_vectors =
      SampleFaceVectors(ctx->mesh, ctx->reference, ZeroFlow(ctx->reference.height, ctx->reference.width));
  if (ctx->reference_truth.present) {
    ctx->reference_locator = std::make_unique<GroundTruthLocator>(ctx->reference_truth.truth, ctx->reference);
  }
  ctx->salt = options.cache_salt + "|mesh " + std::to_string(options.mesh.step_px) + " " +
              std::to_string(options.mesh.row_begin) + " " + std::to_string(options.mesh.row_end);
}

// Reads every scan with its ground truth and manifest batch (a bad one stops the stage with its one-line
// error before any work is done).
void LoadItems(const StageContext& ctx, const std::vector<std::string>& scan_paths,
               const std::map<std::string, int>& manifest, std::vector<StageItem>* items) {
  const CylindricalScan& reference = ctx.reference;
  for (size_t i = 0; i < scan_paths.size(); ++i) {
    StageItem& item = (*items)[i];
    item.path = scan_paths[i];
    item.scan = ReadScan(scan_paths[i]);
    if (item.scan.height != reference.height || item.scan.width != reference.width) {
      throw FormatError(
          scan_paths[i], "size",
          std::to_string(reference.height) + "x" + std::to_string(reference.width) + " like the reference",
          std::to_string(item.scan.height) + "x" + std::to_string(item.scan.width));
    }
    item.sha = Sha256FileHex(scan_paths[i]);
    item.truth = LoadTruth(scan_paths[i]);
    const auto it = manifest.find(fs::absolute(scan_paths[i]).lexically_normal().string());
    item.batch = ctx.options.bootstrap_enabled && it != manifest.end() ? it->second : 0;
  }
}

// Runs `work(i)` for the given items, at most `threads` at a time (a TBB arena of that size, one task per
// item). Every item runs even when another fails; then the first error caught is thrown. Each item's work
// touches only that item, so results do not depend on the scheduling.
void ForEachItem(int threads, const std::vector<size_t>& which, const std::function<void(size_t)>& work) {
  std::mutex error_mutex;
  std::string first_error;
  tbb::task_arena arena(threads);
  arena.execute([&] {
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, which.size(), 1),
        [&](const tbb::blocked_range<size_t>& range) {
          for (size_t n = range.begin(); n != range.end(); ++n) {
            try {
              work(which[n]);
            } catch (const std::exception& e) {
              std::lock_guard<std::mutex> lock(error_mutex);
              if (first_error.empty()) first_error = e.what();
            }
          }
        },
        tbb::simple_partitioner());
  });
  if (!first_error.empty()) throw std::runtime_error(first_error);
}

// Between different persons (another subject id) colour is compared band-passed, with a smoother flow.
ScanFlowOptions FlowOptionsFor(const StageContext& ctx, const CylindricalScan& scan) {
  const CorrespondStageOptions& options = ctx.options;
  if (!options.cross_subject_preset || scan.subject_id == ctx.reference.subject_id) return options.flow;
  ScanFlowOptions cross = ScanFlowOptions::CrossSubject();
  cross.radius_weight = options.flow.radius_weight;
  cross.color_weight = options.flow.color_weight;
  return cross;
}

MatchFileContext ContextOf(const StageContext& ctx, const StageItem& item) {
  MatchFileContext c;
  c.mesh = &ctx.mesh;
  c.reference_path = ctx.reference_path;
  c.reference_sha = ctx.reference_sha;
  c.reference_height = ctx.reference.height;
  c.reference_width = ctx.reference.width;
  c.scan_path = item.path;
  c.scan_sha = item.sha;
  c.scan = &item.scan;
  return c;
}

// The cache (options.cache_dir): every match goes through its file, computed or read back.
ScanMatch CachedMatch(const StageContext& ctx, const StageItem& item, const std::string& key, bool* from_cache,
                      const std::function<ScanMatch()>& compute) {
  if (ctx.options.cache_dir.empty()) return compute();
  const std::string path = (fs::path(ctx.options.cache_dir) / (key + ".corr.h5")).string();
  if (fs::exists(path)) {
    try {
      const CorrespondenceFile file = ReadCorrespondenceFile(path);
      if (file.reference_sha256 == ctx.reference_sha && file.scan_sha256 == item.sha &&
          file.shape_mm.cols() == ctx.mesh.num_vertices()) {
        *from_cache = true;
        return MatchFromFile(file);
      }
    } catch (const std::exception&) {
      // An unreadable cache entry (e.g. from an older toolkit) is recomputed and replaced.
    }
  }
  const CorrespondenceFile file = MakeCorrespondenceFile(ContextOf(ctx, item), compute(), false);
  WriteCorrespondenceFile(file, path);
  return MatchFromFile(file);
}

// The direct flow of one scan: batch 1's match, the automatic batching, and the comparison for later batches.
void MatchOneDirect(const StageContext& ctx, StageItem* item) {
  const bool cross = ctx.options.cross_subject_preset && item->scan.subject_id != ctx.reference.subject_id;
  item->direct_key =
      Sha256Hex("direct|" + ctx.salt + "|" + ctx.reference_sha + "|" + item->sha + (cross ? "|cross" : ""));
  item->direct = CachedMatch(ctx, *item, item->direct_key, &item->direct_cached, [&] {
    return MatchDirect(ctx.mesh, ctx.reference, item->scan, FlowOptionsFor(ctx, item->scan));
  });
}

// Without a manifest: `batches` batches of equal size by the direct flow's remaining cost. Scans still
// without a batch (bootstrapping off) go to batch 1.
void AssignBatches(const CorrespondStageOptions& options, bool have_manifest, std::vector<StageItem>* items) {
  if (options.bootstrap_enabled && !have_manifest) {
    std::vector<size_t> order(items->size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
      return (*items)[a].direct.flow_stats.final_cost < (*items)[b].direct.flow_stats.final_cost;
    });
    for (size_t r = 0; r < order.size(); ++r) {
      (*items)[order[r]].batch = 1 + static_cast<int>(r * static_cast<size_t>(options.batches) / order.size());
    }
  }
  for (StageItem& item : *items) {
    if (item.batch <= 0) item.batch = 1;
  }
}

// The report's errors against the ground truth (where the scan and the reference have one), both matches'
// for a later batch; returns the written match's per-vertex errors for the preview (empty without truth).
std::vector<float> EvaluateAgainstTruth(const StageContext& ctx, const StageItem& item, const ScanMatch& match,
                                        StageScanReport* r) {
  if (!item.truth.present || !ctx.reference_locator) return {};
  const GroundTruthLocator scan_locator(item.truth.truth, item.scan);
  const MatchError e = EvaluateMatch(ctx.mesh, *ctx.reference_locator, scan_locator, match.vectors);
  r->mean_mm = e.mean_mm;
  r->p95_mm = e.p95_mm;
  r->has_truth = e.count > 0;
  r->truth_vertices = e.count;
  if (match.method == "bootstrap") {
    const MatchError d = EvaluateMatch(ctx.mesh, *ctx.reference_locator, scan_locator, item.direct.vectors);
    r->direct_mean_mm = d.mean_mm;
    r->direct_p95_mm = d.p95_mm;
    r->compared = true;
  } else if (item.bootstrap_rejected) {
    r->direct_mean_mm = r->mean_mm;
    r->direct_p95_mm = r->p95_mm;
    const MatchError b = EvaluateMatch(ctx.mesh, *ctx.reference_locator, scan_locator, item.rejected.vectors);
    r->bootstrap_mean_mm = b.mean_mm;
    r->bootstrap_p95_mm = b.p95_mm;
    r->compared = true;
  }
  return e.per_vertex_mm;
}

// The correspondence file of this scan, OUT_DIR/<scan>.corr.h5.
void WriteResult(const StageContext& ctx, const StageItem& item, const ScanMatch& match, StageScanReport* r) {
  CorrespondenceFile file = MakeCorrespondenceFile(ContextOf(ctx, item), match, ctx.options.write_flow);
  file.stats.seconds = r->seconds;
  r->measured_fraction = file.stats.measured_fraction;
  if (r->has_truth) file.evaluation = CorrespondenceEvaluation{r->mean_mm, r->p95_mm, r->truth_vertices};
  r->output_path = OutputName(item.path, ctx.out_dir);
  WriteCorrespondenceFile(file, r->output_path);
}

// OUT_DIR/previews/<scan>.corr.png: mesh lines on the scan, error heat map.
void WritePreview(const StageContext& ctx, const StageItem& item, const ScanMatch& match,
                  const std::vector<float>& vertex_errors) {
  fs::path png = fs::path(ctx.out_dir) / "previews" / fs::path(item.report.output_path).filename();
  png.replace_extension("");  // .corr.h5 -> .corr
  png.replace_extension(".png");
  fs::create_directories(png.parent_path());
  // A match read back from the cache drew its picture when it was computed (same match, same picture).
  if (!(item.report.from_cache && fs::exists(png))) {
    WritePngAtomically(png.string(), RenderCorrespondencePreview(item.scan, ctx.mesh, match, vertex_errors));
  }
}

// One line per finished scan (lines of scans finishing at the same time may come in either order).
void ReportProgress(StageContext* ctx, const StageItem& item) {
  if (!ctx->progress) return;
  std::lock_guard<std::mutex> lock(ctx->progress_mutex);
  ++ctx->done;
  std::string line = "[" + std::to_string(ctx->done) + "/" + std::to_string(ctx->total) + "] " + item.path +
                     ": batch " + std::to_string(item.batch) + ", " + item.report.method + ", " +
                     std::to_string(item.report.seconds).substr(0, 5) + " s";
  if (item.report.has_truth) {
    line += ", error mean " + std::to_string(item.report.mean_mm).substr(0, 5) + " mm, p95 " +
            std::to_string(item.report.p95_mm).substr(0, 5) + " mm";
  }
  ctx->progress(line);
}

// `match` becomes the scan's result: its report entry, its file, its preview, its progress line.
void FinishItem(StageContext* ctx, StageItem* item, const ScanMatch& match) {
  item->final_match = match;
  StageScanReport& r = item->report;
  r.from_cache = match.method == "bootstrap" ? item->boot_cached : item->direct_cached;
  const bool bootstrapped = item->batch > 1;  // a later batch always tries the bootstrapped match
  r.matches_reused = static_cast<int>(item->direct_cached) + static_cast<int>(bootstrapped && item->boot_cached);
  r.matches_computed = static_cast<int>(!item->direct_cached) + static_cast<int>(bootstrapped && !item->boot_cached);
  r.scan_path = item->path;
  r.label = item->scan.expression_label;
  r.batch = item->batch;
  r.method = match.method;
  r.seconds = match.seconds + (match.method == "bootstrap" ? item->direct.seconds : 0) +
              (item->bootstrap_rejected ? item->rejected.seconds : 0);
  r.measured_fraction = match.vectors.measured_fraction;
  const std::vector<float> vertex_errors = EvaluateAgainstTruth(*ctx, *item, match, &r);
  WriteResult(*ctx, *item, match, &r);
  if (ctx->options.write_previews) WritePreview(*ctx, *item, match, vertex_errors);
  ReportProgress(ctx, *item);
}

// A scan of a later batch: bootstrapped from `space` (its cache key names the matches the space was built
// from), kept unless it explains the reference's texture clearly worse than the direct flow does (colour
// residual at the vertices, no ground truth involved): a guard against an approximation that went wrong.
void MatchOneBootstrapped(StageContext* ctx, const LinearFaceSpace& space, const std::string& space_keys,
                          StageItem* item) {
  const CorrespondStageOptions& options = ctx->options;
  const std::string boot_key =
      Sha256Hex("bootstrap|" + ctx->salt + "|" + ctx->reference_sha + "|" + item->sha + space_keys);
  ScanMatch boot = CachedMatch(*ctx, *item, boot_key, &item->boot_cached, [&] {
    BootstrapOptions bootstrap = options.bootstrap;
    if (options.cross_subject_preset && item->scan.subject_id != ctx->reference.subject_id) {
      // Another person: the cross-subject flow, run from the rendered approximation
      // (BootstrapOptions::CrossSubject).
      bootstrap.flow = FlowOptionsFor(*ctx, item->scan);
      bootstrap.last_round_from_reference = BootstrapOptions::CrossSubject().last_round_from_reference;
    }
    return MatchBootstrapped(ctx->mesh, ctx->reference, space, item->scan, bootstrap);
  });
  const double direct_residual = ColorResidual(ctx->reference_vectors, item->direct.vectors);
  const double boot_residual = ColorResidual(ctx->reference_vectors, boot.vectors);
  item->report.direct_color_residual = direct_residual;
  item->report.bootstrap_color_residual = boot_residual;
  if (boot_residual < options.bootstrap_acceptance * direct_residual) {
    item->final_key = boot_key;
    FinishItem(ctx, item, boot);
  } else {
    item->bootstrap_rejected = true;
    item->rejected = std::move(boot);
    item->final_key = item->direct_key;
    FinishItem(ctx, item, item->direct);
  }
}

// Batch 1 directly; each later batch bootstraps from the space of all earlier batches (and the reference).
void MatchBatches(StageContext* ctx, std::vector<StageItem>* items) {
  std::vector<StageItem>& all = *items;
  const int last_batch = std::max_element(all.begin(), all.end(), [](const StageItem& a, const StageItem& b) {
                           return a.batch < b.batch;
                         })->batch;
  std::vector<const FaceVectors*> space_samples = {&ctx->reference_vectors};
  std::vector<std::string> space_keys_so_far;
  for (int batch = 1; batch <= last_batch; ++batch) {
    std::vector<size_t> in_batch;
    for (size_t i = 0; i < all.size(); ++i) {
      if (all[i].batch == batch) in_batch.push_back(i);
    }
    if (in_batch.empty()) continue;
    if (batch == 1 || space_samples.size() < 2) {
      ForEachItem(ctx->options.threads, in_batch, [&](size_t i) {
        all[i].final_key = all[i].direct_key;
        FinishItem(ctx, &all[i], all[i].direct);
      });
    } else {
      const LinearFaceSpace space = BuildLinearSpace(space_samples);
      std::string space_keys;
      for (const std::string& key : space_keys_so_far) space_keys += "|" + key;
      ForEachItem(ctx->options.threads, in_batch,
                  [&](size_t i) { MatchOneBootstrapped(ctx, space, space_keys, &all[i]); });
    }
    for (size_t i : in_batch) {
      space_samples.push_back(&all[i].final_match.vectors);
      space_keys_so_far.push_back(all[i].final_key);
    }
  }
}

void CreateDirectory(const std::string& dir, const char* what) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw FormatError(dir, what, "a directory that can be created", ec.message());
}

}  // namespace

StageReport RunCorrespondStage(const std::string& reference_path, const std::vector<std::string>& scan_paths,
                               const std::string& out_dir, const CorrespondStageOptions& options,
                               const std::function<void(const std::string&)>& progress) {
  const auto start = std::chrono::steady_clock::now();
  options.Check();
  if (scan_paths.empty()) throw OptionsError("correspond: no scans given");
  CreateDirectory(out_dir, "output directory");

  StageContext ctx{options};
  ctx.out_dir = out_dir;
  ctx.progress = progress;
  LoadReference(reference_path, &ctx);
  std::vector<StageItem> items(scan_paths.size());
  const std::map<std::string, int> manifest = ManifestBatches(scan_paths[0]);
  LoadItems(ctx, scan_paths, manifest, &items);
  ctx.total = static_cast<int>(items.size());

  std::vector<size_t> all(items.size());
  for (size_t i = 0; i < items.size(); ++i) all[i] = i;
  if (!options.cache_dir.empty()) CreateDirectory(options.cache_dir, "cache directory");
  ForEachItem(options.threads, all, [&](size_t i) { MatchOneDirect(ctx, &items[i]); });
  AssignBatches(options, !manifest.empty(), &items);
  MatchBatches(&ctx, &items);

  StageReport report;
  for (const StageItem& item : items) report.scans.push_back(item.report);
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  bool any_truth = false;
  for (const StageScanReport& s : report.scans) any_truth = any_truth || s.has_truth;
  if (any_truth) WriteFileAtomically((fs::path(out_dir) / "report.json").string(), report.ToJson());
  return report;
}

}  // namespace mm
