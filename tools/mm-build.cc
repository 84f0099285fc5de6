// mm-build COMMAND ...: offline model construction. Subcommands come from a dispatch table; today:
//   ingest MESH -o SCAN.exr   resample a real scan mesh into a cylindrical scan.
#include <cstring>
#include <iostream>
#include <string>
#include <vector>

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

double Number(const std::string& option, const std::string& text) {
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || text.empty()) throw mm::cli::UsageError(option + " expects a number, found \"" + text + "\"");
  return v;
}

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
      options.axis_x_mm = Number(a, value());
    } else if (a == "--axis-z") {
      options.axis_z_mm = Number(a, value());
    } else if (a == "--origin-y") {
      options.origin_y_mm = Number(a, value());
    } else if (a == "--min-incidence") {
      options.min_incidence_cos = Number(a, value());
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

struct Command {
  const char* name;
  const char* summary;
  int (*run)(const std::vector<std::string>& args);
};

const Command kCommands[] = {
    {"ingest", "resample a scan mesh into a cylindrical scan", &RunIngest},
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
