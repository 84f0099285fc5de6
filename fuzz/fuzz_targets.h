// Fuzz harness bodies, one per reader of the toolkit (docs/FUZZING.md). Each takes untrusted bytes, hands
// them to the reader (through a per-process temporary file for readers that need a path) and returns 0.
// Expected rejections (FormatError, OptionsError: one line each) are fine; any other exception, an error
// message of several lines or a leaked HDF5 handle calls std::abort(), so that libFuzzer (fuzz/*_fuzzer)
// and the regression test (tests/fuzz/fuzz_regression_test.cc) both see it as a finding. Crashes, leaks
// and undefined behaviour are the sanitizers' to report.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace mm::fuzz {

int FuzzModelFile(const std::uint8_t* data, std::size_t size);       // formats/model_file.h (ours and Basel)
int FuzzFitFile(const std::uint8_t* data, std::size_t size);         // formats/fit_file.h
int FuzzTrackFile(const std::uint8_t* data, std::size_t size);       // formats/track_file.h
int FuzzCorrespondence(const std::uint8_t* data, std::size_t size);  // formats/correspondence_file.h
int FuzzScanExr(const std::uint8_t* data, std::size_t size);         // formats/scan.h (OpenEXR)
// Meshes (builder/core/mesh_io.h, what builder/ingest reads). The input is the mesh, then optionally the
// other files it names, each after a line "#mm-fuzz-file": OBJ = mesh.obj [mesh.mtl [texture.png]], PLY =
// mesh.ply [texture.png]; the seeds name those files.
int FuzzObj(const std::uint8_t* data, std::size_t size);
int FuzzPly(const std::uint8_t* data, std::size_t size);
int FuzzLandmarks(const std::uint8_t* data, std::size_t size);     // formats/landmarks.h (.pts and JSON)
int FuzzPhonemes(const std::uint8_t* data, std::size_t size);      // formats/phonemes.h (TSV and TextGrid)
int FuzzCoefficients(const std::uint8_t* data, std::size_t size);  // runtime/model/instance_io.h (JSON)
int FuzzWav(const std::uint8_t* data, std::size_t size);           // formats/wav.h
int FuzzImage(const std::uint8_t* data, std::size_t size);         // runtime's ReadImageFile (OpenCV)

// The separator line of the multi-file mesh inputs.
inline constexpr const char* kFileSeparator = "\n#mm-fuzz-file\n";

struct Harness {
  const char* name;  // the executable is fuzz/<name>_fuzzer, its seeds fuzz/corpus/<name>/
  int (*function)(const std::uint8_t*, std::size_t);
};
// Every harness, in a fixed order.
const std::vector<Harness>& Harnesses();

// Known faults, fixed since (issue 20), skipped only when MM_FUZZ_SKIP_KNOWN_FAULTS=1 is set (to fuzz a build
// from before the fixes): HDF5 integer or float datatypes whose precision or offset differ from the
// full size (SIGBUS in H5Dread), string types longer than the file, OpenEXR header attributes longer than the
// file. True when `path` has one of them (the input is then skipped).
bool HasKnownHdf5Fault(const std::string& path, std::size_t file_bytes);
bool HasKnownExrFault(const std::uint8_t* data, std::size_t size);

}  // namespace mm::fuzz
