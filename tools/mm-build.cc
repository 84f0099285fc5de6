// mm-build COMMAND ...: offline model construction. Subcommands come from a dispatch table:
//   SCANS/ -o model.h5 (or: build SCANS/ -o model.h5)   the whole pipeline, scans to model file.
//   ingest MESH -o SCAN.exr   resample a real scan mesh into a cylindrical scan.
//   correspond --reference REF.exr SCAN.exr... -o DIR   dense correspondence to the reference.
#include <sys/resource.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <iostream>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "builder/core/mesh_io.h"
#include "builder/core/scan_preview.h"
#include "builder/correspondence/correspond_stage.h"
#include "builder/ingest/ingest.h"
#include "builder/model/model_build.h"
#include "formats/atomic_file.h"
#include "formats/model_file.h"
#include "formats/scan.h"
#include "tools/cli.h"

namespace {

constexpr const char* kUsage = "Usage: mm-build COMMAND [options]";
constexpr const char* kDescription = R"(Offline model construction (seed paper section 2).

Commands:
  SCANS/ -o model.h5        build the model from a folder of scans (same as: build SCANS/ -o model.h5)
  ingest MESH -o SCAN.exr   resample a scan mesh (PLY or OBJ, optionally .gz) into a cylindrical scan
  correspond --reference REF.exr SCAN.exr... -o DIR
                            dense correspondence of scans to the reference (optical flow, bootstrapping)
  help [COMMAND]            show help)";
constexpr const char* kFooter = R"(Run "mm-build COMMAND --help" for a command's options.)";

constexpr const char* kIngestUsage = "Usage: mm-build ingest MESH -o SCAN.exr [options]";
constexpr const char* kIngestDescription =
    R"(Resamples a real scan mesh (PLY or OBJ, vertex colours or a texture image; .gz accepted) into a
cylindrical scan of 512 x 512 steps in height and azimuth (formats/scan.h), casting each radial ray from a
vertical axis against the mesh and keeping the outermost hit. The axis is placed from the head's shape
(middle of its width, middle of the skull's depth) unless given. Reports coverage and missing data.)";

struct IngestCommand {
  mm::IngestOptions options;
  std::vector<std::string> meshes;
  std::string mesh_path, output, preview;
};

// The command line of `ingest`, checked; nothing when the help was asked for.
std::optional<IngestCommand> ParseIngest(const std::vector<std::string>& args) {
  IngestCommand c;
  mm::IngestOptions& options = c.options;
  mm::cli::Parser parser("mm-build ingest", kIngestUsage, kIngestDescription, "", "ingest: ");
  parser.Text("-o,--output", &c.output, "SCAN.exr", "output scan (required)");
  parser.Text("--units", &options.units, "auto|mm|cm|m",
              "unit of the mesh coordinates (default auto: from the mesh size)");
  parser.Text("--up", &options.up, "y|z", "which mesh axis points up (default y; the face looks along +z)");
  parser.Number("--axis-x", &options.axis_x_mm, "MM", "axis position along x in mm (after unit conversion)");
  parser.Number("--axis-z", &options.axis_z_mm, "MM", "axis position along z in mm (after unit conversion)");
  parser.Number("--origin-y", &options.origin_y_mm, "MM", "height of the scan centre row in mm");
  parser.Number("--min-incidence", &options.min_incidence_cos, "COS",
                "drop hits more grazing than this cosine (default 0.05)");
  parser.Text("--subject", &options.subject_id, "ID", "subject id stored in the scan");
  parser.Text("--label", &options.expression_label, "LABEL", "expression label stored in the scan (default neutral)");
  parser.Text("--preview", &c.preview, "PNG", "also write a preview (relief and colour)");
  parser.Positionals("MESH", &c.meshes);
  if (!parser.Parse(args)) return std::nullopt;
  if (c.meshes.empty()) throw parser.Error("no MESH given");
  if (c.meshes.size() > 1) throw parser.Error("one MESH only, found also \"" + c.meshes[1] + "\"");
  c.mesh_path = c.meshes[0];
  if (c.output.empty()) throw parser.Error("-o SCAN.exr is required");
  options.Check();
  return c;
}

int RunIngest(const std::vector<std::string>& args) {
  std::optional<IngestCommand> command =
      mm::cli::CheckUsage([&] { return ParseIngest(args); }, "ingest: ", "mm-build ingest");
  if (!command) return mm::cli::kExitOk;
  mm::IngestOptions& options = command->options;
  const std::string& mesh_path = command->mesh_path;
  const std::string& output = command->output;
  const std::string& preview = command->preview;
  // Fail before the ray casting when an output cannot be written.
  mm::CheckOutputWritable(output);
  if (!preview.empty()) mm::CheckOutputWritable(preview);
  std::cerr << "mm-build: reading " << mesh_path << "\n";
  mm::MeshReadReport read_report;
  const mm::TriMesh mesh = mm::ReadMesh(mesh_path, &read_report);
  if (read_report.duplicate_faces + read_report.degenerate_faces > 0) {
    std::cerr << "mm-build: warning: " << mesh_path << ": dropped " << read_report.duplicate_faces << " repeated and "
              << read_report.degenerate_faces << " degenerate faces\n";
  }
  std::cerr << "mm-build: " << mesh.positions_mm.size() << " vertices, " << mesh.triangles.size()
            << " triangles; casting " << options.rows * options.columns << " rays\n";
  if (options.subject_id.empty()) options.subject_id = mesh_path;
  mm::IngestReport report;
  const mm::CylindricalScan scan = mm::IngestMesh(mesh, options, &report);
  mm::WriteScan(scan, output);
  if (!preview.empty()) mm::WritePngAtomically(preview, mm::RenderPreview(scan));
  std::cout << "mm-build ingest: wrote " << output << "\n" << report.Summary();
  return mm::cli::kExitOk;
}

constexpr const char* kCorrespondUsage = "Usage: mm-build correspond --reference REF.exr SCAN.exr... -o DIR [options]";
constexpr const char* kCorrespondDescription =
    R"(Finds, for every vertex of the reference surface (a mesh on the reference scan's grid, section 2.2), the
corresponding point on each scan (section 2.3): a multi-channel optical flow minimising eq. (4) over
radius and colour. Scans are split into batches by their similarity to the reference (from the dataset's
manifest.json when there is one, else by the direct flow's remaining cost); batch 1 is matched directly,
each later batch by bootstrapping: the closest linear combination of the scans matched so far (with a
rigid pose) is fitted to the scan image itself (the difference of eq. (4)), and a flow from the reference,
started where the combination puts each vertex, completes the match (for another person's scan, the flow
from the combination rendered as a cylindrical image).
Writes DIR/<scan>.corr.h5 per scan (schemas/correspondence.md); where the scans come with the synthetic
scanner's ground truth, also DIR/report.json with the error per scan (mean_mm, p95_mm, seconds).)";

struct CorrespondCommand {
  mm::CorrespondStageOptions options;
  std::string reference, output;
  std::vector<std::string> scans;
};

// The command line of `correspond`, checked; nothing when the help was asked for.
std::optional<CorrespondCommand> ParseCorrespond(const std::vector<std::string>& args) {
  CorrespondCommand c;
  mm::CorrespondStageOptions& options = c.options;
  const std::vector<std::string>& scans = c.scans;
  mm::cli::Parser parser("mm-build correspond", kCorrespondUsage, kCorrespondDescription, "", "correspond: ");
  parser.Text("--reference", &c.reference, "REF.exr", "the reference scan (required)");
  parser.Text("-o,--output", &c.output, "DIR", "output directory (required)");
  parser.Int("--batches", &options.batches, mm::cli::Integers(), "N",
             "automatic batching: number of batches (default 3)");
  parser.Flag(
      "--no-bootstrap", [&] { options.bootstrap_enabled = false; }, "match every scan directly");
  parser.Flag("--write-flow", &options.write_flow, "store the dense flow in each file");
  parser.Flag(
      "--no-previews", [&] { options.write_previews = false; },
      "skip DIR/previews/*.png (mesh lines on the scan; error heat map)");
  parser.Int("--threads", &options.threads, mm::cli::Integers(), "N", "scans matched at the same time (default 2)");
  parser.Int("--mesh-step", &options.mesh.step_px, mm::cli::Integers(), "PX",
             "reference mesh grid spacing in scan pixels (default 2)");
  parser.Positionals("SCAN.exr", &c.scans);
  if (!parser.Parse(args)) return std::nullopt;
  if (c.reference.empty()) throw parser.Error("--reference REF.exr is required");
  if (c.output.empty()) throw parser.Error("-o DIR is required");
  if (scans.empty()) throw parser.Error("no SCAN given");
  options.Check();  // an OptionsError is a usage error (CheckUsage)
  return c;
}

int RunCorrespond(const std::vector<std::string>& args) {
  const std::optional<CorrespondCommand> command =
      mm::cli::CheckUsage([&] { return ParseCorrespond(args); }, "correspond: ", "mm-build correspond");
  if (!command) return mm::cli::kExitOk;
  const mm::CorrespondStageOptions& options = command->options;
  const std::string& reference = command->reference;
  const std::string& output = command->output;
  const std::vector<std::string>& scans = command->scans;
  std::cerr << "mm-build correspond: " << scans.size() << " scans against " << reference << "\n";
  const mm::StageReport report = mm::RunCorrespondStage(reference, scans, output, options,
                                                        [](const std::string& line) { std::cerr << line << "\n"; });
  // Summary: per batch, the mean error where ground truth was present.
  std::map<int, std::pair<double, int>> per_batch;
  for (const mm::StageScanReport& s : report.scans) {
    if (!s.has_truth) continue;
    per_batch[s.batch].first += s.mean_mm;
    per_batch[s.batch].second += 1;
  }
  std::cout << "mm-build correspond: wrote " << report.scans.size() << " correspondence files to " << output << " in "
            << report.seconds << " s\n";
  for (const auto& [batch, sum] : per_batch) {
    std::cout << "  batch " << batch << ": " << sum.second << " scans with ground truth, mean error "
              << sum.first / sum.second << " mm\n";
  }
  if (!per_batch.empty()) std::cout << "  report: " << output << "/report.json\n";
  return mm::cli::kExitOk;
}

constexpr const char* kBuildUsage = R"(Usage: mm-build SCANS/ -o model.h5 [options]
       mm-build build SCANS/ -o model.h5 [options])";
constexpr const char* kBuildDescription =
    R"(Builds the morphable model of faces and mouth configurations (seed paper sections 2.3 to 2.5) from a
folder of scans: the synthetic scanner's dataset (mm-synth, with its manifest.json) or the layout
SCANS/expressions/ and SCANS/identities/ of *.exr scans or *.ply / *.obj meshes (ingested first). Stages:
correspondence of the expression scans to their reference (optical flow, bootstrapping in batches) and of
the identities to theirs; alignment on the upper face; teeth extracted from the two teeth scans; the inner
mouth; the identities resampled into the expression reference's format through the closed-mouth scan; PCA
of identities and of mouth configurations. Writes model.h5 (schemas/model.md), checked before it is
written.

Resumable: every per-scan match is cached in the work folder under the content hash of the scans and the
options; run the same command again after an interruption and finished scans are not redone.)";
constexpr const char* kBuildFooter = R"(Example with a Slurm job array (see README.md):
  N=$(mm-build scans/ -o model.h5 --list-jobs)
  JOB=$(sbatch --parsable --array=0-$((N-1)) --wrap 'mm-build scans/ -o model.h5 --job $SLURM_ARRAY_TASK_ID')
  sbatch --dependency=afterok:$JOB --wrap 'mm-build scans/ -o model.h5')";

std::string Clock(double seconds) {
  const int s = static_cast<int>(seconds + 0.5);
  char text[32];
  std::snprintf(text, sizeof(text), "%d:%02d", s / 60, s % 60);
  return text;
}

struct BuildCommand {
  mm::ModelBuildOptions options;
  std::vector<std::string> positionals;
  std::string scans, output, report_path;
  std::optional<int> job;  // --job K: one per-scan job
  bool list_jobs = false, quiet = false, previews = true;
};

// The command line of the build, checked; nothing when the help was asked for.
std::optional<BuildCommand> ParseBuild(const std::vector<std::string>& args) {
  BuildCommand c;
  mm::ModelBuildOptions& options = c.options;
  const std::string& output = c.output;
  mm::cli::Parser parser("mm-build", kBuildUsage, kBuildDescription, kBuildFooter, "build: ");
  parser.Text("-o,--output", &c.output, "model.h5", "output model file (required)");
  parser.Text("--work", &options.work_dir, "DIR", "work folder (default: model.h5.work)");
  parser.Text("--expression-reference", &options.expression_reference, "F",
              "expression reference scan, relative to SCANS/ (default: manifest, or open-2)");
  parser.Text("--identity-reference", &options.identity_reference, "F",
              "identity reference scan (default: the first identity)");
  parser.Text("--reference-landmarks", &options.reference_landmarks, "FILE",
              "the iBUG points annotated on the expression reference scan\n"
              "(schemas/landmarks.md; default: REFERENCE.landmarks.json beside it, if any)");
  parser.Flag("--skip-bad-scans", &options.skip_bad_scans,
              "leave out a scan that cannot be read, naming it (default: stop the build)");
  parser.Int("--threads", &options.correspond.threads, mm::cli::Integers(), "N",
             "scans matched at the same time (default 2)");
  parser.Int("--max-identities", &options.max_identities, mm::cli::Integers(), "N",
             "use only the first N identity scans (default 0: all)");
  parser.Int("--max-identity-components", &options.max_identity_components, mm::cli::Integers(), "N",
             "identity components kept (default 0: all)");
  parser.Int("--max-expression-components", &options.max_expression_components, mm::cli::Integers(), "N",
             "expression components kept (default 0: all)");
  parser.Text("--report", &c.report_path, "FILE.json", "also write the build report (default: WORK/report.json)");
  parser.Flag("--list-jobs", &c.list_jobs, "print the number of per-scan jobs and exit (for a batch system)");
  parser.Int("--job", &c.job, mm::cli::IntegersFrom(0), "K",
             "run only per-scan job K (0-based: the direct match of one scan, into the\n"
             "cache) and exit; afterwards the plain command assembles the model");
  parser.Flag(
      "--no-previews", [&] { c.previews = false; }, "skip the correspondence pictures (WORK/*/previews/*.png)");
  parser.Flag("--quiet", &c.quiet, "no progress bar");
  parser.Positionals("SCANS/", &c.positionals);
  if (!parser.Parse(args)) return std::nullopt;
  if (c.positionals.empty()) throw parser.Error("no SCANS folder given");
  if (c.positionals.size() > 1) throw parser.Error("one SCANS folder only, found also \"" + c.positionals[1] + "\"");
  c.scans = c.positionals[0];
  if (output.empty()) throw parser.Error("-o model.h5 is required");
  if (options.work_dir.empty()) options.work_dir = output + ".work";
  options.correspond.write_previews = c.previews;
  options.Check();  // an OptionsError is a usage error (CheckUsage)
  return c;
}

// The progress bar on a terminal, else one line per step.
std::function<void(const mm::BuildProgress&)> ProgressPrinter(bool quiet) {
  const auto progress = std::make_shared<mm::cli::Progress>(0.0);  // elsewhere than a terminal: every step
  const auto start = std::chrono::steady_clock::now();
  return [quiet, progress, start](const mm::BuildProgress& p) {
    if (quiet) return;
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const int width = 30;
    const int filled = p.total > 0 ? width * p.done / p.total : width;
    std::string bar = "[" + std::string(static_cast<size_t>(filled), '#') +
                      std::string(static_cast<size_t>(width - filled), '.') + "]";
    std::string line =
        bar + " " + std::to_string(p.done) + "/" + std::to_string(p.total) + " scans, " + Clock(elapsed) + " elapsed";
    if (p.done > 0 && p.done < p.total) line += ", ~" + Clock(elapsed / p.done * (p.total - p.done)) + " left";
    line += "  " + p.stage;
    progress->Update(progress->terminal() || p.message.empty() ? line : line + "  " + p.message);
    if (p.done >= p.total) progress->Done();
  };
}

int RunBuild(const std::vector<std::string>& args) {
  const std::optional<BuildCommand> command =
      mm::cli::CheckUsage([&] { return ParseBuild(args); }, "build: ", "mm-build");
  if (!command) return mm::cli::kExitOk;
  const mm::ModelBuildOptions& options = command->options;
  const std::string& scans = command->scans;
  const std::string& output = command->output;
  std::string report_path = command->report_path;
  const std::optional<int> job = command->job;
  // Fail before the build when the model (or its report) cannot be written.
  if (!command->list_jobs && !job) {
    // The work folder is made first, as the build makes it (the model's folder may lie inside it).
    std::error_code error;
    std::filesystem::create_directories(options.work_dir, error);
    mm::CheckOutputWritable(output);
    if (!report_path.empty()) mm::CheckOutputWritable(report_path);
  }
  const mm::BuildInputs inputs = mm::DiscoverInputs(scans, options);
  for (const std::string& s : inputs.skipped) std::cerr << "mm-build: skipped " << s << "\n";
  if (command->list_jobs) {
    std::cout << inputs.num_jobs() << "\n";
    return mm::cli::kExitOk;
  }
  if (job) {
    if (*job >= inputs.num_jobs()) {
      throw mm::cli::UsageError("build: --job: expected an integer in [0, " + std::to_string(inputs.num_jobs()) +
                                    ") (the jobs of " + scans + "), found " + std::to_string(*job),
                                "mm-build");
    }
    mm::RunScanJob(inputs, options, *job);
    std::cout << "mm-build: job " << *job << " of " << inputs.num_jobs() << " done (cached in " << options.work_dir
              << ")\n";
    return mm::cli::kExitOk;
  }
  std::cerr << "mm-build: " << inputs.expressions.size() << " expression scans, " << inputs.identities.size()
            << " identities; reference " << inputs.expression_reference << "; work folder " << options.work_dir << "\n";
  const auto progress = ProgressPrinter(command->quiet);
  mm::ModelBuildReport report;
  const mm::ModelFile model = mm::BuildModel(inputs, options, &report, progress);
  mm::WriteModelFile(model, output);
  if (report_path.empty()) report_path = (std::filesystem::path(options.work_dir) / "report.json").string();
  mm::WriteFileAtomically(report_path, report.ToJson().dump(2) + "\n");
  std::cout << "mm-build: wrote " << output << "\n" << report.Summary();
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  std::cout << "peak memory: " << usage.ru_maxrss / 1024 << " MB\n";
  std::cout << "report: " << report_path << "\n";
  return mm::cli::kExitOk;
}

struct Command {
  const char* name;
  const char* summary;
  int (*run)(const std::vector<std::string>& args);
};

const Command kCommands[] = {
    {"build", "build the model from a folder of scans", &RunBuild},
    {"ingest", "resample a scan mesh into a cylindrical scan", &RunIngest},
    {"correspond", "dense correspondence of scans to a reference", &RunCorrespond},
};

}  // namespace

int main(int argc, char** argv) {
  return mm::cli::RunMain("mm-build", argc, argv, [](const std::vector<std::string>& args) {
    if (args.empty()) throw mm::cli::UsageError("no COMMAND given");
    const std::string& name = args[0];
    if (name == "--completion" && args.size() == 2) {  // each command's function, then the dispatcher
      for (const Command& c : kCommands) c.run(args);
      std::cout << mm::cli::DispatchCompletion("mm-build", {"build", "ingest", "correspond", "help"}, "build");
      return mm::cli::kExitOk;
    }
    if (name == "--man" && args.size() == 1) {  // the sub-commands have their own: mm-build ingest --man
      std::cout << mm::cli::Parser("mm-build", kUsage, kDescription, kFooter).ManPage();
      return mm::cli::kExitOk;
    }
    if (mm::cli::IsHelp(name) || name == "help") {
      if (args.size() > 1) {
        for (const Command& c : kCommands) {
          if (args[1] == c.name) return c.run({"--help"});
        }
      }
      std::cout << mm::cli::Parser("mm-build", kUsage, kDescription, kFooter).Help();
      return mm::cli::kExitOk;
    }
    for (const Command& c : kCommands) {
      if (name == c.name) return c.run(std::vector<std::string>(args.begin() + 1, args.end()));
    }
    // `mm-build SCANS/ -o model.h5`: a folder where a command is expected is the build.
    if (std::filesystem::is_directory(name) || name.find('/') != std::string::npos) return RunBuild(args);
    throw mm::cli::UsageError("unknown command \"" + name + "\"");
  });
}
