// Recognises any file format of the toolkit by its content (not its name), validates it and summarises it.
// Used by `mm-inspect`.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace mm {

struct Inspection {
  std::string path;
  std::string format;  // "model", "fit", "track", "correspondence", "scan", "ground-truth", "landmarks", "phonemes", or
                       // "unknown"
  bool valid = false;
  std::string error;       // the one-line FormatError when !valid
  nlohmann::json summary;  // format-specific figures (empty when !valid)

  nlohmann::json ToJson() const;
  std::string ToText() const;  // a few human-readable lines
};

// The format the content looks like ("unknown" when none); cheap: reads the first bytes (and, for HDF5,
// the root groups).
std::string DetectFormat(const std::string& path);

// Never throws for bad input: problems are reported in the result.
Inspection InspectFile(const std::string& path);

}  // namespace mm
