// The fuzz harnesses (fuzz/fuzz_targets.h) over their seeds (fuzz/corpus/<harness>/) and every input a
// fuzzer found to break a reader (fuzz/regressions/<harness>/, one file per finding with its fix). A harness
// aborts on anything but a one-line FormatError or OptionsError; the sanitizer build also catches memory
// errors, leaks and undefined behaviour on these files.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <utility>
#include <vector>

#include "builder/core/mesh_io.h"
#include "formats/error.h"
#include "fuzz/fuzz_targets.h"

namespace mm {
namespace {

const std::filesystem::path kFuzzRoot = std::filesystem::path(MM_SOURCE_ROOT) / "fuzz";

std::vector<std::filesystem::path> FilesIn(const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> files;
  if (!std::filesystem::is_directory(dir)) return files;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.is_regular_file() && entry.path().filename() != "README.md") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

std::vector<std::uint8_t> Bytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<std::uint8_t>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

class FuzzRegressionTest : public ::testing::TestWithParam<fuzz::Harness> {};

TEST_P(FuzzRegressionTest, SeedsAndFindingsAreRejectedOrReadCleanly) {
  const fuzz::Harness& harness = GetParam();
  const std::vector<std::filesystem::path> seeds = FilesIn(kFuzzRoot / "corpus" / harness.name);
  // Every harness starts from at least one seed (else the fuzzer starts from nothing).
  EXPECT_FALSE(seeds.empty()) << "no seeds in fuzz/corpus/" << harness.name;
  std::vector<std::filesystem::path> files = seeds;
  for (const auto& f : FilesIn(kFuzzRoot / "regressions" / harness.name)) files.push_back(f);
  for (const auto& file : files) {
    // Printed first: an abort (a finding) ends the process, and this line names the file.
    std::printf("%s: %s\n", harness.name, file.lexically_relative(kFuzzRoot).string().c_str());
    std::fflush(stdout);
    const std::vector<std::uint8_t> bytes = Bytes(file);
    EXPECT_EQ(harness.function(bytes.data(), bytes.size()), 0) << file;
  }
}

std::string HarnessName(const ::testing::TestParamInfo<fuzz::Harness>& harness) { return harness.param.name; }

INSTANTIATE_TEST_SUITE_P(AllHarnesses, FuzzRegressionTest, ::testing::ValuesIn(fuzz::Harnesses()), HarnessName);

// The filter that keeps known faults (fixed by another change, issue 20) from stopping a fuzzing run finds
// them in the reported files and nothing in the valid samples.
TEST(FuzzKnownFaultsTest, Hdf5FilterFindsTheReportedFilesOnly) {
  for (const char* name :
       {"model/model-int-precision-0.h5", "model/model-string-size-2.7GB.h5", "fit/fit-int-precision-0.h5"}) {
    const std::filesystem::path path = kFuzzRoot / "regressions" / name;
    ASSERT_TRUE(std::filesystem::is_regular_file(path)) << path;
    EXPECT_TRUE(fuzz::HasKnownHdf5Fault(path.string(), std::filesystem::file_size(path))) << path;
  }
  for (const char* name : {"model/tiny-reanimate-1.0.h5", "model/random-momo.h5", "fit/tiny-fit-1.0.h5",
                           "track/track.h5", "correspondence/flow.h5"}) {
    const std::filesystem::path path = kFuzzRoot / "corpus" / name;
    ASSERT_TRUE(std::filesystem::is_regular_file(path)) << path;
    EXPECT_FALSE(fuzz::HasKnownHdf5Fault(path.string(), std::filesystem::file_size(path))) << path;
  }
}

TEST(FuzzKnownFaultsTest, ExrFilterFindsAnAttributeLongerThanTheFile) {
  const std::vector<std::uint8_t> good = Bytes(kFuzzRoot / "corpus" / "scan_exr" / "scan-4x8.exr");
  ASSERT_GT(good.size(), 64u);
  EXPECT_FALSE(fuzz::HasKnownExrFault(good.data(), good.size()));
  // A string attribute (the scan's subject id) whose size field claims 1.69 GB, as in issue 20: the size
  // field follows "name\0string\0".
  const std::string type = std::string("\0string\0", 8);
  const std::string text(good.begin(), good.end());
  const std::size_t at = text.find(type);
  ASSERT_NE(at, std::string::npos);
  std::vector<std::uint8_t> bad = good;
  const std::uint32_t huge = 1690000000u;
  for (int k = 0; k < 4; ++k) bad[at + type.size() + k] = static_cast<std::uint8_t>(huge >> (8 * k));
  EXPECT_TRUE(fuzz::HasKnownExrFault(bad.data(), bad.size()));
}

// Findings of the fuzzers, checked by what the reader reports (the regression files above check them under
// the sanitizers, where the unfixed code's undefined behaviour is seen).

// fuzz/regressions/ply/face-index-2e12.ply: a PLY vertex index or list count beyond int's range was cast
// to int (undefined behaviour); now a FormatError naming the item.
TEST(FuzzFindingsTest, PlyNumbersBeyondTheirRangeAreFormatErrors) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("mm-fuzz-test-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string header =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n";
  const std::vector<std::pair<std::string, std::string>> cases = {{"3 0 1 2e12\n", "face 0 vertex index"},
                                                                  {"3 0 1 -3e9\n", "face 0 vertex index"},
                                                                  {"4e12 0 1 2\n", "face 0 count"},
                                                                  {"3 0 1 1.5\n", "face 0 vertex index"}};
  for (const auto& [body, item] : cases) {
    const std::string path = (dir / "mesh.ply").string();
    {
      std::ofstream out(path, std::ios::binary | std::ios::trunc);
      out << header << body;
    }
    try {
      ReadMesh(path);
      ADD_FAILURE() << body << " was read";
    } catch (const FormatError& e) {
      EXPECT_EQ(e.item(), item) << body << ": " << e.what();
    }
  }
  // fuzz/regressions/ply/element-count-minus-1.ply: "element face -1" wrapped to 2^64 - 1 faces (a loop
  // without end when the element has no properties); counts beyond the file's size are now rejected.
  for (const char* count : {"-1", "99999999999", "1x"}) {
    const std::string path = (dir / "mesh.ply").string();
    {
      std::ofstream out(path, std::ios::binary | std::ios::trunc);
      out << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
          << "element face " << count << "\nend_header\n0 0 0\n1 0 0\n0 1 0\n";
    }
    try {
      ReadMesh(path);
      ADD_FAILURE() << count << " was read";
    } catch (const FormatError& e) {
      EXPECT_EQ(e.item(), "element face count") << count << ": " << e.what();
    }
  }
  // Whole numbers within range still read.
  {
    std::ofstream out((dir / "mesh.ply").string(), std::ios::binary | std::ios::trunc);
    out << header << "3 0 1 2\n";
  }
  EXPECT_EQ(ReadMesh((dir / "mesh.ply").string()).triangles.size(), 1u);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace mm
