// mm-synth --out DIR: generates the synthetic laser-scan dataset (docs/SYNTH.md) deterministically from a seed.
#include <chrono>
#include <iostream>
#include <sstream>

#include "builder/synth/synth.h"
#include "tools/cli.h"

namespace {
constexpr const char* kUsage = R"(Usage: mm-synth --out DIR [options]

Generates the synthetic laser-scan dataset that stands in for the scans of seed paper section 2.1
(docs/SYNTH.md): one subject with 35 labelled expression scans (17 visemes, a series opening the mouth, a
series varying its width, two teeth scans), P neutral identities, the teeth meshes, the test-only ground
truth of every scan, previews and a contact sheet. Same options, same bytes.

Options:
  --out DIR           output folder (created; existing files are replaced)
  --seed N            base seed (default 1)
  --identities P      number of neutral identities (default 10; the paper has 200)
  --noise MM          radius noise standard deviation in mm (default 0.1)
  --head-motion DEG   head rotation standard deviation between scans in degrees (default 0.8)
  --only NAME[,NAME]  make only these scans, e.g. expressions/aa,identities/id-003
  --no-ground-truth   skip the ground-truth files
  --no-previews       skip the preview PNGs and the contact sheet
  --quiet             no progress lines
  -h, --help          show this help

Layout: DIR/expressions/<label>.exr, DIR/identities/id-XXX.exr, DIR/teeth/teeth-{upper,lower}.obj,
DIR/ground-truth/... (tests only), DIR/previews/..., DIR/contact-sheet.png, DIR/manifest.json.
)";

}  // namespace

int main(int argc, char** argv) {
  return mm::cli::RunMain("mm-synth", argc, argv, [](const std::vector<std::string>& args) {
    mm::SynthOptions options;
    std::string out;
    bool quiet = false;
    for (std::size_t i = 0; i < args.size(); ++i) {
      const std::string& a = args[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= args.size()) throw mm::cli::UsageError(a + " needs a value");
        return args[++i];
      };
      if (mm::cli::IsHelp(a)) {
        std::cout << kUsage;
        return mm::cli::kExitOk;
      } else if (a == "--out") {
        out = value();
      } else if (a == "--seed") {
        const double s = mm::cli::ParseNumber(a, value());
        if (s < 0 || s != static_cast<double>(static_cast<long long>(s))) throw mm::cli::UsageError("--seed expects an integer >= 0");
        options.seed = static_cast<std::uint64_t>(s);
      } else if (a == "--identities") {
        const double p = mm::cli::ParseNumber(a, value());
        if (p != static_cast<double>(static_cast<int>(p))) throw mm::cli::UsageError("--identities expects an integer");
        options.identities = static_cast<int>(p);
      } else if (a == "--noise") {
        options.scanner.radius_noise_mm = mm::cli::ParseNumber(a, value());
      } else if (a == "--head-motion") {
        options.head_motion_deg = mm::cli::ParseNumber(a, value());
      } else if (a == "--only") {
        std::stringstream list(value());
        std::string name;
        while (std::getline(list, name, ',')) {
          if (!name.empty()) options.only.push_back(name);
        }
      } else if (a == "--no-ground-truth") {
        options.write_ground_truth = false;
      } else if (a == "--no-previews") {
        options.write_previews = false;
      } else if (a == "--quiet") {
        quiet = true;
      } else {
        throw mm::cli::UsageError("unknown option " + a);
      }
    }
    if (out.empty()) throw mm::cli::UsageError("--out DIR is required");
    options.Check();
    const auto start = std::chrono::steady_clock::now();
    const mm::SynthReport report = mm::GenerateDataset(options, out, [&](const std::string& line) {
      if (!quiet) std::cerr << "mm-synth: " << line << "\n";
    });
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::cout << "mm-synth: wrote " << report.scans << " scans (" << report.files.size() << " files) to " << out
              << " in " << seconds << " s";
    if (options.write_previews) std::cout << "; contact sheet: " << out << "/contact-sheet.png";
    std::cout << "\n";
    return mm::cli::kExitOk;
  });
}
