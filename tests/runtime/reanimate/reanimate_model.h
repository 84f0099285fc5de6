// The model the speech tests animate: $MM_REANIMATE_TEST_MODEL when set (e.g. the main job's
// out/model.h5), else a small model built once per build folder under test-scratch/reanimate-model by the
// tools: the 15 viseme scans, what mm-build needs (reference, closed mouth, teeth scans) and two
// identities (mm-synth --only, then mm-build; a few minutes on 2 cores).
#pragma once

#include <fcntl.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace mm::testing {

inline std::string ReanimateTestModel() {
  if (const char* model = std::getenv("MM_REANIMATE_TEST_MODEL")) return model;
  namespace fs = std::filesystem;
  const std::string scratch = std::string(MM_BINARY_DIR) + "/test-scratch/reanimate-model";
  const std::string bin = std::string(MM_BINARY_DIR) + "/bin/";
  const std::string data = scratch + "/data";
  std::string built = scratch + "/model.h5";
  fs::create_directories(scratch);
  // One builder at a time (ctest runs test executables in parallel).
  const int fd = ::open((scratch + "/.lock").c_str(), O_CREAT | O_RDWR, 0644);
  if (fd >= 0) ::flock(fd, LOCK_EX);
  if (!fs::exists(scratch + "/.complete")) {
    fs::remove_all(data);
    fs::remove(built);
    std::string only =
        "expressions/open-2,expressions/closed,expressions/teeth-upper,expressions/teeth-lower,"
        "identities/id-000,identities/id-001";
    for (const char* v : {"sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS", "nn", "RR", "aa", "E", "ih", "oh", "ou"}) {
      only += std::string(",expressions/") + v;
    }
    const std::string synth = bin + "mm-synth --out " + data + " --no-previews --quiet --only " + only + " > /dev/null";
    const std::string build = bin + "mm-build " + data + " -o " + built + " --quiet --no-previews > /dev/null";
    if (std::system(synth.c_str()) == 0 && std::system(build.c_str()) == 0 && fs::exists(built)) {
      std::ofstream(scratch + "/.complete") << "ok\n";
    }
  }
  if (fd >= 0) ::close(fd);
  return built;
}

}  // namespace mm::testing
