// One scratch folder per test process under the build folder (ctest runs a test executable's tests in
// parallel processes, each making its own scenes and outputs), removed when the process's tests end.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>

namespace mm::testing {

// BUILD/test-scratch/NAME/PID; the folder is removed at the end of the tests (a global environment).
inline std::string ProcessScratchDir(const std::string& name) {
  class Remove : public ::testing::Environment {
   public:
    explicit Remove(std::string dir) : dir_(std::move(dir)) {}
    void TearDown() override {
      std::error_code ignored;
      std::filesystem::remove_all(dir_, ignored);
    }

   private:
    std::string dir_;
  };
  const std::string dir =
      std::string(MM_BINARY_DIR) + "/test-scratch/" + name + "/" + std::to_string(static_cast<long>(::getpid()));
  ::testing::AddGlobalTestEnvironment(new Remove(dir));
  return dir;
}

}  // namespace mm::testing
