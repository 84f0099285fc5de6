#include "fuzz/fuzz_targets.h"

#include <hdf5.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <map>
#include <stdexcept>
#include <typeinfo>

#include "builder/core/mesh_io.h"
#include "formats/correspondence_file.h"
#include "formats/error.h"
#include "formats/fit_file.h"
#include "formats/landmarks.h"
#include "formats/model_file.h"
#include "formats/phonemes.h"
#include "formats/scan.h"
#include "formats/track_file.h"
#include "formats/wav.h"
#include "runtime/model/instance_io.h"
#include "runtime/model/morphable_model.h"

namespace mm::fuzz {

namespace {

// The per-process scratch folder (MM_FUZZ_TMPDIR, else /dev/shm, else /tmp), removed at exit.
const std::filesystem::path& ScratchDir() {
  static const std::filesystem::path dir = [] {
    const char* base = std::getenv("MM_FUZZ_TMPDIR");
    std::filesystem::path root = base != nullptr && *base != '\0'            ? std::filesystem::path(base)
                                 : std::filesystem::is_directory("/dev/shm") ? std::filesystem::path("/dev/shm")
                                                                             : std::filesystem::temp_directory_path();
    std::filesystem::path d = root / ("mm-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(ScratchDir(), ec);
    });
    return d;
  }();
  return dir;
}

// Writes `size` bytes to <scratch>/<name> and returns its path.
std::string WriteInput(const std::string& name, const std::uint8_t* data, std::size_t size) {
  std::string path = (ScratchDir() / name).string();
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  out.close();
  if (!out) {
    std::fprintf(stderr, "mm-fuzz: cannot write %s\n", path.c_str());
    std::abort();
  }
  return path;
}

// The known faults are fixed (hdf5_io.cc, scan_exr.cc): every input reaches the readers, unless
// MM_FUZZ_SKIP_KNOWN_FAULTS=1 asks for the filter (to fuzz a build from before the fixes).
bool KnownFaultsEnabled() {
  const char* v = std::getenv("MM_FUZZ_SKIP_KNOWN_FAULTS");
  return v == nullptr || std::strcmp(v, "1") != 0;
}

[[noreturn]] void Finding(const char* what, const std::string& detail) {
  std::fprintf(stderr, "mm-fuzz finding: %s: %s\n", what, detail.c_str());
  std::abort();
}

// Runs `read`; FormatError and OptionsError of one line are expected rejections, anything else a finding.
template <typename Read>
void Expect(Read read) {
  try {
    read();
  } catch (const FormatError& e) {
    if (std::strchr(e.what(), '\n') != nullptr) Finding("FormatError of several lines", e.what());
  } catch (const OptionsError& e) {
    if (std::strchr(e.what(), '\n') != nullptr) Finding("OptionsError of several lines", e.what());
  } catch (const std::exception& e) {
    Finding(typeid(e).name(), e.what());
  } catch (...) {
    Finding("exception", "not derived from std::exception");
  }
}

// Every reader closes what it opened, also when it throws.
void ExpectNoOpenHdf5Objects() {
  const ssize_t open = H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL);
  if (open > 0) Finding("HDF5 handles left open", std::to_string(open));
}

// ---- known faults (issue 20, fixed elsewhere) ----

bool TypeHasKnownFault(hid_t type, std::size_t file_bytes, int depth = 0) {
  if (type < 0 || depth > 8) return false;
  const H5T_class_t cls = H5Tget_class(type);
  const std::size_t size = H5Tget_size(type);
  if (cls == H5T_INTEGER || cls == H5T_FLOAT) {
    return H5Tget_precision(type) != 8 * size || H5Tget_offset(type) != 0;
  }
  if (cls == H5T_STRING) return H5Tis_variable_str(type) <= 0 && size > file_bytes;
  if (cls == H5T_COMPOUND) {
    const int n = H5Tget_nmembers(type);
    for (int i = 0; i < n; ++i) {
      const hid_t member = H5Tget_member_type(type, static_cast<unsigned>(i));
      const bool bad = TypeHasKnownFault(member, file_bytes, depth + 1);
      H5Tclose(member);
      if (bad) return true;
    }
  }
  if (cls == H5T_ARRAY || cls == H5T_VLEN || cls == H5T_ENUM) {
    const hid_t super = H5Tget_super(type);
    const bool bad = TypeHasKnownFault(super, file_bytes, depth + 1);
    if (super >= 0) H5Tclose(super);
    return bad;
  }
  return false;
}

struct Hdf5Scan {
  std::size_t file_bytes = 0;
  bool fault = false;
  int depth = 0;  // of the group being listed (links may form cycles)
};

herr_t VisitAttribute(hid_t location, const char* name, const H5A_info_t*, void* op_data) {
  auto* scan = static_cast<Hdf5Scan*>(op_data);
  const hid_t attribute = H5Aopen(location, name, H5P_DEFAULT);
  if (attribute < 0) return 0;
  const hid_t type = H5Aget_type(attribute);
  scan->fault = scan->fault || TypeHasKnownFault(type, scan->file_bytes);
  if (type >= 0) H5Tclose(type);
  H5Aclose(attribute);
  return scan->fault ? 1 : 0;
}

// A dataset whose type has a known fault, or whose elements claim far more bytes than the file holds (the
// readers allocate them before reading: hdf5_io.cc's ReadNumeric and ReadStringValues).
bool DatasetHasKnownFault(hid_t dataset, std::size_t file_bytes) {
  const hid_t type = H5Dget_type(dataset);
  const hid_t space = H5Dget_space(dataset);
  bool fault = TypeHasKnownFault(type, file_bytes);
  if (!fault && type >= 0 && space >= 0) {
    const hssize_t points = H5Sget_simple_extent_npoints(space);
    const double claimed_bytes = static_cast<double>(points) * static_cast<double>(H5Tget_size(type));
    fault = points < 0 || claimed_bytes > 64.0 * static_cast<double>(file_bytes) + (1 << 20);
  }
  if (space >= 0) H5Sclose(space);
  if (type >= 0) H5Tclose(type);
  return fault;
}

void ScanGroup(hid_t group, Hdf5Scan* scan);

herr_t VisitLink(hid_t group, const char* name, const H5L_info_t*, void* op_data) {
  auto* scan = static_cast<Hdf5Scan*>(op_data);
  const hid_t object = H5Oopen(group, name, H5P_DEFAULT);
  if (object < 0) return 0;  // a damaged link: the reader rejects it, go on with the others
  if (H5Iget_type(object) == H5I_DATASET) scan->fault = scan->fault || DatasetHasKnownFault(object, scan->file_bytes);
  if (!scan->fault) H5Aiterate2(object, H5_INDEX_NAME, H5_ITER_NATIVE, nullptr, VisitAttribute, scan);
  if (!scan->fault && H5Iget_type(object) == H5I_GROUP) ScanGroup(object, scan);
  H5Oclose(object);
  return scan->fault ? 1 : 0;
}

void ScanGroup(hid_t group, Hdf5Scan* scan) {
  if (scan->depth > 16) return;
  ++scan->depth;
  H5Literate(group, H5_INDEX_NAME, H5_ITER_NATIVE, nullptr, VisitLink, scan);
  --scan->depth;
}

// ---- HDF5 readers ----

template <typename Read>
int FuzzHdf5(const std::uint8_t* data, std::size_t size, Read read) {
  const std::string path = WriteInput("input.h5", data, size);
  if (!KnownFaultsEnabled() && HasKnownHdf5Fault(path, size)) return 0;
  Expect([&] { read(path); });
  ExpectNoOpenHdf5Objects();
  return 0;
}

// Splits a multi-file input at kFileSeparator lines: part 0 is the main file.
std::vector<std::string> SplitParts(const std::uint8_t* data, std::size_t size) {
  const std::string all(reinterpret_cast<const char*>(data), size);
  const std::string separator = kFileSeparator;
  std::vector<std::string> parts;
  std::size_t begin = 0;
  while (true) {
    const std::size_t at = all.find(separator, begin);
    if (at == std::string::npos) break;
    parts.push_back(all.substr(begin, at - begin));
    begin = at + separator.size();
  }
  parts.push_back(all.substr(begin));
  return parts;
}

int FuzzMesh(const std::uint8_t* data, std::size_t size, const std::vector<std::string>& names) {
  const std::vector<std::string> parts = SplitParts(data, size);
  std::string mesh_path;
  for (std::size_t i = 0; i < names.size(); ++i) {
    const std::string path = (ScratchDir() / names[i]).string();
    if (i < parts.size()) {
      const std::string path_written =
          WriteInput(names[i], reinterpret_cast<const std::uint8_t*>(parts[i].data()), parts[i].size());
      if (i == 0) mesh_path = path_written;
    } else {
      std::error_code ec;
      std::filesystem::remove(path, ec);  // no stale file from a previous input
    }
  }
  Expect([&] { ReadMesh(mesh_path); });
  return 0;
}

}  // namespace

bool HasKnownHdf5Fault(const std::string& path, std::size_t file_bytes) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  if (H5Fis_hdf5(path.c_str()) <= 0) return false;
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (file < 0) return false;
  Hdf5Scan scan;
  scan.file_bytes = file_bytes;
  H5Aiterate2(file, H5_INDEX_NAME, H5_ITER_NATIVE, nullptr, VisitAttribute, &scan);
  if (!scan.fault) ScanGroup(file, &scan);
  H5Fclose(file);
  return scan.fault;
}

bool HasKnownExrFault(const std::uint8_t* data, std::size_t size) {
  // OpenEXR header: magic (4), version (4; bit 12 = multi-part), then attributes "name\0type\0" int32 size,
  // value; an empty name ends a header (multi-part: several headers, then one more empty name). Like
  // OpenEXR 3.1, the value of a type of fixed layout is read at its own length and a channel list up to its
  // empty name, whatever the size field says; other types (string, opaque, ...) allocate the size field.
  static const std::map<std::string, std::size_t> kFixedBytes = {
      {"box2i", 16},          {"box2f", 16}, {"v2i", 8},    {"v2f", 8},         {"v3i", 12},      {"v3f", 12},
      {"float", 4},           {"int", 4},    {"double", 8}, {"compression", 1}, {"lineOrder", 1}, {"envmap", 1},
      {"chromaticities", 32}, {"m33f", 36},  {"m44f", 64},  {"keycode", 28},    {"timecode", 8},  {"rational", 8},
      {"tiledesc", 9},        {"v2d", 16},   {"v3d", 24},   {"m33d", 72},       {"m44d", 128},    {"box2d", 32}};
  if (size < 8) return false;
  const bool multi_part = (data[5] & 0x10) != 0;
  const auto read_name = [&](std::size_t* p) {
    std::string name;
    while (*p < size && data[*p] != 0) name.push_back(static_cast<char>(data[(*p)++]));
    ++*p;
    return name;
  };
  std::size_t p = 8;
  while (p < size) {
    if (data[p] == 0) {
      ++p;
      if (!multi_part || (p < size && data[p] == 0)) break;
      continue;
    }
    read_name(&p);
    const std::string type = read_name(&p);
    if (p + 4 > size) return false;
    std::int32_t attribute_bytes = 0;
    std::memcpy(&attribute_bytes, data + p, 4);
    p += 4;
    const auto fixed = kFixedBytes.find(type);
    if (fixed != kFixedBytes.end()) {
      p += fixed->second;
    } else if (type == "chlist") {
      while (p < size && data[p] != 0) {
        read_name(&p);
        p += 16;  // pixel type, pLinear and reserved, x and y sampling
      }
      ++p;
    } else {
      if (attribute_bytes < 0 || static_cast<std::size_t>(attribute_bytes) > size - std::min(p, size)) return true;
      p += static_cast<std::size_t>(attribute_bytes);
    }
  }
  return false;
}

int FuzzModelFile(const std::uint8_t* data, std::size_t size) {
  // The runtime's load (MorphableModel) after the format's reader: eq. 5's matrices from a checked file.
  return FuzzHdf5(data, size, [](const std::string& path) { MorphableModel model(ReadModelFile(path), path); });
}

int FuzzFitFile(const std::uint8_t* data, std::size_t size) {
  return FuzzHdf5(data, size, [](const std::string& path) { ReadFitFile(path); });
}

int FuzzTrackFile(const std::uint8_t* data, std::size_t size) {
  return FuzzHdf5(data, size, [](const std::string& path) { SummarizeTrack(ReadTrackFile(path)); });
}

int FuzzCorrespondence(const std::uint8_t* data, std::size_t size) {
  return FuzzHdf5(data, size, [](const std::string& path) { ReadCorrespondenceFile(path); });
}

int FuzzScanExr(const std::uint8_t* data, std::size_t size) {
  if (!KnownFaultsEnabled() && HasKnownExrFault(data, size)) return 0;
  const std::string path = WriteInput("input.exr", data, size);
  Expect([&] { SummarizeScan(ReadScan(path)); });
  return 0;
}

int FuzzObj(const std::uint8_t* data, std::size_t size) {
  return FuzzMesh(data, size, {"mesh.obj", "mesh.mtl", "texture.png"});
}

int FuzzPly(const std::uint8_t* data, std::size_t size) { return FuzzMesh(data, size, {"mesh.ply", "texture.png"}); }

int FuzzLandmarks(const std::uint8_t* data, std::size_t size) {
  const std::string path = WriteInput("input.landmarks", data, size);
  Expect([&] { ReadLandmarks(path); });
  return 0;
}

int FuzzPhonemes(const std::uint8_t* data, std::size_t size) {
  const std::string path = WriteInput("input.phonemes", data, size);
  Expect([&] { ReadPhonemes(path); });
  return 0;
}

int FuzzCoefficients(const std::uint8_t* data, std::size_t size) {
  const std::string path = WriteInput("input.json", data, size);
  Expect([&] { ReadCoefficientsJson(path); });
  return 0;
}

int FuzzWav(const std::uint8_t* data, std::size_t size) {
  const std::string path = WriteInput("input.wav", data, size);
  Expect([&] { ReadWav(path); });
  return 0;
}

int FuzzImage(const std::uint8_t* data, std::size_t size) {
  const std::string path = WriteInput("input.img", data, size);
  Expect([&] { ReadImageFile(path); });
  return 0;
}

const std::vector<Harness>& Harnesses() {
  static const std::vector<Harness> all = {
      {"model", FuzzModelFile},   {"fit", FuzzFitFile},
      {"track", FuzzTrackFile},   {"correspondence", FuzzCorrespondence},
      {"scan_exr", FuzzScanExr},  {"obj", FuzzObj},
      {"ply", FuzzPly},           {"landmarks", FuzzLandmarks},
      {"phonemes", FuzzPhonemes}, {"coefficients", FuzzCoefficients},
      {"wav", FuzzWav},           {"image", FuzzImage},
  };
  return all;
}

}  // namespace mm::fuzz
