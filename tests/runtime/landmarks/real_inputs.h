// The real inputs that tools/fetch-real-inputs.sh extracts from Debian packages (shared/docs/real-inputs.md):
// found in $MM_REAL_INPUTS, else out/real-inputs under the repository root. Tests that need one skip with a
// message when it is absent.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <string>

namespace mm::testing {

inline std::string RealInputsDir() {
  const char* env = std::getenv("MM_REAL_INPUTS");
  if (env != nullptr && *env != '\0') return env;
  return std::string(MM_SOURCE_ROOT) + "/out/real-inputs";
}

// The path of a real input, or "" when it is absent.
inline std::string RealInputPath(const std::string& name) {
  const std::string path = RealInputsDir() + "/" + name;
  return std::filesystem::exists(path) ? path : std::string();
}

inline std::string RealInputMissing(const std::string& name) {
  return RealInputsDir() + "/" + name + " is absent: run tools/fetch-real-inputs.sh (or set MM_REAL_INPUTS)";
}

}  // namespace mm::testing

// Loads the real input NAME into cv::Mat VAR as stored (grey stays grey), or skips the test.
// NOLINTBEGIN(bugprone-macro-parentheses): `var` names the variables it declares.
#define MM_LOAD_REAL_INPUT_OR_SKIP(var, name)                                    \
  const std::string var##_path = ::mm::testing::RealInputPath(name);             \
  if (var##_path.empty()) GTEST_SKIP() << ::mm::testing::RealInputMissing(name); \
  const cv::Mat var = cv::imread(var##_path, cv::IMREAD_UNCHANGED);              \
  ASSERT_FALSE(var.empty()) << var##_path << ": OpenCV cannot read it"
// NOLINTEND(bugprone-macro-parentheses)
