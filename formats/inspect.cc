#include "formats/inspect.h"

#include <cstring>
#include <fstream>
#include <sstream>

#include "formats/correspondence_file.h"
#include "formats/error.h"
#include "formats/fit_file.h"
#include "formats/ground_truth.h"
#include "formats/hdf5_io.h"
#include "formats/landmarks.h"
#include "formats/model_file.h"
#include "formats/phonemes.h"
#include "formats/scan.h"
#include "formats/track_file.h"

namespace mm {

namespace {

std::string Head(const std::string& path, std::size_t bytes) {
  std::ifstream in(path, std::ios::binary);
  std::string head(bytes, '\0');
  in.read(head.data(), static_cast<std::streamsize>(bytes));
  head.resize(static_cast<std::size_t>(in.gcount()));
  return head;
}

std::string TrimLeft(const std::string& s) {
  std::size_t i = 0;
  // Skip a UTF-8 byte order mark and white space.
  if (s.size() >= 3 && static_cast<unsigned char>(s[0]) == 0xEF && static_cast<unsigned char>(s[1]) == 0xBB &&
      static_cast<unsigned char>(s[2]) == 0xBF) {
    i = 3;
  }
  while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
  return s.substr(i);
}

std::string ScalarText(const nlohmann::json& value) {
  if (value.is_string()) return value.get<std::string>();
  return value.dump();
}

}  // namespace

std::string DetectFormat(const std::string& path) {
  const std::string head = Head(path, 4096);
  if (h5::HasHdf5Signature(path)) {
    try {
      const h5::File file = h5::File::OpenRead(path);
      if (file.Exists("/shape") || file.Exists("/catalog") || file.Exists("/reanimate")) return "model";
      if (IsCorrespondenceFile(file)) return "correspondence";
      if (file.IsDataset("/format") && file.Info("/format").dtype == h5::DType::kString &&
          file.ReadString("/format") == kTrackFormat) {
        return "track";
      }
    } catch (const FormatError&) {
      return "model";  // a damaged HDF5 file: the model reader gives the precise error
    }
    return "fit";
  }
  if (HasGroundTruthMagic(path)) return "ground-truth";
  static const unsigned char kExrMagic[4] = {0x76, 0x2f, 0x31, 0x01};
  if (head.size() >= 4 && std::memcmp(head.data(), kExrMagic, 4) == 0) return "scan";
  const std::string text = TrimLeft(head);
  if (text.rfind("version:", 0) == 0 || text.rfind("n_points", 0) == 0) return "landmarks";
  if (text.rfind("File type", 0) == 0 || text.find("ooTextFile") != std::string::npos) return "phonemes";
  if (text.rfind("start_ms", 0) == 0 || text.rfind("# mm-phonemes", 0) == 0) return "phonemes";
  if (!text.empty() && text[0] == '{') {
    if (text.find("mm-landmarks") != std::string::npos || text.find("\"points\"") != std::string::npos) {
      return "landmarks";
    }
  }
  return "unknown";
}

Inspection InspectFile(const std::string& path) {
  Inspection result;
  result.path = path;
  try {
    CheckReadableFile(path);
    result.format = DetectFormat(path);
    if (result.format == "model") {
      result.summary = SummarizeModel(ReadModelFile(path));
    } else if (result.format == "correspondence") {
      result.summary = SummarizeCorrespondence(ReadCorrespondenceFile(path));
    } else if (result.format == "fit") {
      result.summary = SummarizeFit(ReadFitFile(path));
    } else if (result.format == "track") {
      result.summary = SummarizeTrack(ReadTrackFile(path));
    } else if (result.format == "ground-truth") {
      result.summary = SummarizeGroundTruth(ReadGroundTruth(path));
    } else if (result.format == "scan") {
      result.summary = SummarizeScan(ReadScan(path));
    } else if (result.format == "landmarks") {
      result.summary = SummarizeLandmarks(ReadLandmarks(path));
    } else if (result.format == "phonemes") {
      result.summary = SummarizePhonemes(ReadPhonemes(path));
    } else {
      throw FormatError(
          path, "format",
          "a model, fit, track or correspondence file (HDF5), a scan (OpenEXR), a synthetic scan's ground truth "
          "(.mmgt), landmarks (.pts or JSON) or phonemes "
          "(TSV or TextGrid)",
          "content of no known format");
    }
    result.valid = true;
  } catch (const std::exception& e) {
    result.valid = false;
    result.error = e.what();
    result.summary = nlohmann::json::object();
  }
  if (result.format.empty()) result.format = "unknown";
  return result;
}

nlohmann::json Inspection::ToJson() const {
  nlohmann::json j;
  j["file"] = path;
  j["format"] = format;
  j["valid"] = valid;
  if (valid) {
    j["summary"] = summary;
  } else {
    j["error"] = error;
  }
  return j;
}

std::string Inspection::ToText() const {
  std::ostringstream out;
  if (!valid) {
    out << error << "\n";
    return out.str();
  }
  out << path << ": valid " << format << " file\n";
  for (const auto& [key, value] : summary.items()) {
    if (value.is_null()) continue;
    if (value.is_object()) {
      out << "  " << key << ":\n";
      for (const auto& [k2, v2] : value.items()) out << "    " << k2 << ": " << ScalarText(v2) << "\n";
    } else if (value.is_array() && value.size() > 12) {
      out << "  " << key << ": " << value.size() << " entries\n";
    } else {
      out << "  " << key << ": " << ScalarText(value) << "\n";
    }
  }
  return out.str();
}

}  // namespace mm
