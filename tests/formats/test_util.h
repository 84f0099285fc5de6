// Helpers shared by the formats tests.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <functional>
#include <string>

#include "formats/error.h"

namespace mm::testing {

// A fresh, empty directory under the build tree's test scratch area, unique per test process.
inline std::string TempDir(const std::string& name) {
  const std::filesystem::path dir =
      std::filesystem::path(MM_BINARY_DIR) / "test-scratch" / (name + "-" + std::to_string(::getpid()));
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

// Expects fn() to throw one FormatError whose message is one line naming `file`, with `item` in its item
// and `found` in its found part, and a non-empty expectation.
inline void ExpectFormatError(const std::function<void()>& fn, const std::string& file, const std::string& item,
                              const std::string& found = "") {
  try {
    fn();
    ADD_FAILURE() << "no FormatError; expected one about " << item;
  } catch (const FormatError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
    EXPECT_EQ(e.file(), file) << what;
    EXPECT_NE(e.item().find(item), std::string::npos) << what;
    EXPECT_NE(e.found().find(found), std::string::npos) << what;
    EXPECT_FALSE(e.expected().empty()) << what;
  }
}

}  // namespace mm::testing
