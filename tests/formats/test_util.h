// Helpers shared by the formats tests.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <string>

namespace mm::testing {

// A fresh, empty directory under the build tree's test scratch area, unique per test process.
inline std::string TempDir(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::path(MM_BINARY_DIR) / "test-scratch" /
                                    (name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

inline std::string TempPath(const std::string& file_name) { return TempDir("tmp") + "/" + file_name; }

// The project's sample data (data-samples/) and the shared data next to the checkout (may be absent).
inline std::string SamplePath(const std::string& relative) {
  return std::string(MM_SOURCE_ROOT) + "/data-samples/" + relative;
}
inline std::string SharedPath(const std::string& relative) {
  return std::string(MM_SOURCE_ROOT) + "/../shared/" + relative;
}

}  // namespace mm::testing
