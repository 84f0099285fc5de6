// mm-inspect FILE...: recognise, validate and summarise any file of the toolkit.
#include <iostream>

#include "formats/inspect.h"
#include "tools/cli.h"

namespace {
constexpr const char* kUsage = "Usage: mm-inspect [--json] FILE...";
constexpr const char* kDescription =
    R"(Recognises each FILE by its content (model, fit or video track file in HDF5, Basel Face Model files included;
cylindrical scan in OpenEXR; a synthetic scan's ground truth (.mmgt); correspondence of a scan to the reference in HDF5; landmarks as iBUG
.pts or JSON; timed phonemes as TSV or Praat TextGrid),
validates it against its schema (schemas/) and prints a short summary.)";
constexpr const char* kFooter = "Exit status: 0 when every file is valid, 1 when any is not, 2 on bad usage.";
}  // namespace

int main(int argc, char** argv) {
  return mm::cli::RunMain("mm-inspect", argc, argv, [](const std::vector<std::string>& args) {
    bool json = false;
    bool brief = false;
    std::vector<std::string> files;
    mm::cli::Parser parser("mm-inspect", kUsage, kDescription, kFooter);
    parser.Flag("--json", &json, "print one JSON object per file (an array when several files are given)");
    parser.Flag("--brief", &brief, "print one line per valid file instead of its summary");
    parser.Positionals("FILE", &files);
    if (!parser.Parse(args)) return mm::cli::kExitOk;
    if (files.empty()) throw parser.Error("no FILE given");
    bool all_valid = true;
    nlohmann::json array = nlohmann::json::array();
    for (const std::string& file : files) {
      const mm::Inspection inspection = mm::InspectFile(file);
      all_valid = all_valid && inspection.valid;
      if (json) {
        array.push_back(inspection.ToJson());
      } else if (inspection.valid && brief) {
        std::cout << file << ": valid " << inspection.format << " file\n";
      } else if (inspection.valid) {
        std::cout << inspection.ToText();
      } else {
        std::cerr << "mm-inspect: " << inspection.ToText();
      }
    }
    if (json) std::cout << (files.size() == 1 ? array[0] : array).dump(2) << "\n";
    return all_valid ? mm::cli::kExitOk : mm::cli::kExitFailure;
  });
}
