// mm-build COMMAND ...: offline model construction. Subcommands come from a dispatch table; today:
//   ingest MESH -o SCAN.exr   resample a real scan mesh into a cylindrical scan.
//   correspond --reference REF.exr SCAN.exr... -o DIR   dense correspondence to the reference.
#include <cstring>
#include <map>
#include <iostream>
#include <string>
#include <vector>

#include "builder/correspond_stage.h"
#include "builder/ingest.h"
#include "builder/mesh_io.h"
#include "builder/synth_preview.h"
#include "formats/scan.h"
#include "tools/cli.h"

namespace {

constexpr const char* kUsage = R"(Usage: mm-build COMMAND [options]

Offline model construction (seed paper section 2).

Commands:
  ingest MESH -o SCAN.exr   resample a scan mesh (PLY or OBJ, optionally .gz) into a cylindrical scan
  correspond --reference REF.exr SCAN.exr... -o DIR
                            dense correspondence of scans to the reference (optical flow, bootstrapping)
  help [COMMAND]            show help

Run "mm-build COMMAND --help" for a command's options.
)";

constexpr const char* kIngestUsage = R"(Usage: mm-build ingest MESH -o SCAN.exr [options]

Resamples a real scan mesh (PLY or OBJ, vertex colours or a texture image; .gz accepted) into a
cylindrical scan of 512 x 512 steps in height and azimuth (formats/scan.h), casting each radial ray from a
vertical axis against the mesh and keeping the outermost hit. The axis is placed from the head's shape
(middle of its width, middle of the skull's depth) unless given. Reports coverage and missing data.

Options:
  -o, --output SCAN.exr   output scan (required)
  --units auto|mm|cm|m    unit of the mesh coordinates (default auto: from the mesh size)
  --up y|z                which mesh axis points up (default y; the face looks along +z)
  --axis-x MM, --axis-z MM  axis position in mm (after unit conversion)
  --origin-y MM           height of the scan centre row in mm
  --min-incidence COS     drop hits more grazing than this cosine (default 0.05)
  --subject ID            subject id stored in the scan
  --label LABEL           expression label stored in the scan (default neutral)
  --preview PNG           also write a preview (relief and colour)
  -h, --help              show this help
)";

int RunIngest(const std::vector<std::string>& args) {
  mm::IngestOptions options;
  std::string mesh_path, output, preview;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= args.size()) throw mm::cli::UsageError(a + " needs a value");
      return args[++i];
    };
    if (mm::cli::IsHelp(a)) {
      std::cout << kIngestUsage;
      return mm::cli::kExitOk;
    } else if (a == "-o" || a == "--output") {
      output = value();
    } else if (a == "--units") {
      options.units = value();
    } else if (a == "--up") {
      options.up = value();
    } else if (a == "--axis-x") {
      options.axis_x_mm = mm::cli::ParseNumber(a, value());
    } else if (a == "--axis-z") {
      options.axis_z_mm = mm::cli::ParseNumber(a, value());
    } else if (a == "--origin-y") {
      options.origin_y_mm = mm::cli::ParseNumber(a, value());
    } else if (a == "--min-incidence") {
      options.min_incidence_cos = mm::cli::ParseNumber(a, value());
    } else if (a == "--subject") {
      options.subject_id = value();
    } else if (a == "--label") {
      options.expression_label = value();
    } else if (a == "--preview") {
      preview = value();
    } else if (!a.empty() && a[0] == '-') {
      throw mm::cli::UsageError("ingest: unknown option " + a);
    } else if (mesh_path.empty()) {
      mesh_path = a;
    } else {
      throw mm::cli::UsageError("ingest: one MESH only, found also \"" + a + "\"");
    }
  }
  if (mesh_path.empty()) throw mm::cli::UsageError("ingest: no MESH given");
  if (output.empty()) throw mm::cli::UsageError("ingest: -o SCAN.exr is required");
  try {
    options.Check();
  } catch (const std::invalid_argument& e) {
    throw mm::cli::UsageError(e.what());
  }
  std::cerr << "mm-build: reading " << mesh_path << "\n";
  const mm::TriMesh mesh = mm::ReadMesh(mesh_path);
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

constexpr const char* kCorrespondUsage = R"(Usage: mm-build correspond --reference REF.exr SCAN.exr... -o DIR [options]

Finds, for every vertex of the reference surface (a mesh on the reference scan's grid, section 2.2), the
corresponding point on each scan (section 2.3): a multi-channel optical flow minimising eq. (4) over
radius and colour. Scans are split into batches by their similarity to the reference (from the dataset's
manifest.json when there is one, else by the direct flow's remaining cost); batch 1 is matched directly,
each later batch by bootstrapping: the closest linear combination of the scans matched so far (with a
rigid pose) is rendered as a cylindrical image and the flow from it to the scan completes the match.
Writes DIR/<scan>.corr.h5 per scan (schemas/correspondence.md); where the scans come with the synthetic
scanner's ground truth, also DIR/report.json with the error per scan (mean_mm, p95_mm, seconds).

Options:
  --reference REF.exr   the reference scan (required)
  -o, --output DIR      output directory (required)
  --batches N           automatic batching: number of batches (default 3)
  --no-bootstrap        match every scan directly
  --write-flow          store the dense flow in each file
  --no-previews         skip DIR/previews/*.png (mesh lines on the scan; error heat map)
  --threads N           scans matched at the same time (default 2)
  --mesh-step PX        reference mesh grid spacing in scan pixels (default 2)
  -h, --help            show this help
)";

int RunCorrespond(const std::vector<std::string>& args) {
  mm::CorrespondStageOptions options;
  std::string reference, output;
  std::vector<std::string> scans;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    auto value = [&]() -> const std::string& {
      if (i + 1 >= args.size()) throw mm::cli::UsageError("correspond: " + a + " needs a value");
      return args[++i];
    };
    if (mm::cli::IsHelp(a)) {
      std::cout << kCorrespondUsage;
      return mm::cli::kExitOk;
    } else if (a == "--reference") {
      reference = value();
    } else if (a == "-o" || a == "--output") {
      output = value();
    } else if (a == "--batches") {
      options.batches = static_cast<int>(mm::cli::ParseNumber(a, value()));
    } else if (a == "--threads") {
      options.threads = static_cast<int>(mm::cli::ParseNumber(a, value()));
    } else if (a == "--mesh-step") {
      options.mesh.step_px = static_cast<int>(mm::cli::ParseNumber(a, value()));
    } else if (a == "--no-bootstrap") {
      options.bootstrap_enabled = false;
    } else if (a == "--write-flow") {
      options.write_flow = true;
    } else if (a == "--no-previews") {
      options.write_previews = false;
    } else if (!a.empty() && a[0] == '-') {
      throw mm::cli::UsageError("correspond: unknown option " + a);
    } else {
      scans.push_back(a);
    }
  }
  if (reference.empty()) throw mm::cli::UsageError("correspond: --reference REF.exr is required");
  if (output.empty()) throw mm::cli::UsageError("correspond: -o DIR is required");
  if (scans.empty()) throw mm::cli::UsageError("correspond: no SCAN given");
  std::string error;
  if (!options.Check(&error)) throw mm::cli::UsageError("correspond: " + error);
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

struct Command {
  const char* name;
  const char* summary;
  int (*run)(const std::vector<std::string>& args);
};

const Command kCommands[] = {
    {"ingest", "resample a scan mesh into a cylindrical scan", &RunIngest},
    {"correspond", "dense correspondence of scans to a reference", &RunCorrespond},
};

}  // namespace

int main(int argc, char** argv) {
  return mm::cli::RunMain("mm-build", argc, argv, [](const std::vector<std::string>& args) {
    if (args.empty()) throw mm::cli::UsageError("no COMMAND given");
    const std::string& name = args[0];
    if (mm::cli::IsHelp(name) || name == "help") {
      if (args.size() > 1) {
        for (const Command& c : kCommands) {
          if (args[1] == c.name) return c.run({"--help"});
        }
      }
      std::cout << kUsage;
      return mm::cli::kExitOk;
    }
    for (const Command& c : kCommands) {
      if (name == c.name) return c.run(std::vector<std::string>(args.begin() + 1, args.end()));
    }
    throw mm::cli::UsageError("unknown command \"" + name + "\"");
  });
}
