// Shared by the thin executables: every exception becomes one line "TOOL: message" and a non-zero exit.
#pragma once

#include <cmath>
#include <exception>
#include <functional>
#include <iostream>
#include <string>
#include <vector>

namespace mm::cli {

// Exit codes: 0 success, 1 bad input or failed job, 2 bad usage.
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;

class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

inline int RunMain(const char* tool, int argc, char** argv,
                   const std::function<int(const std::vector<std::string>&)>& body) {
  try {
    return body(std::vector<std::string>(argv + 1, argv + argc));
  } catch (const UsageError& e) {
    std::cerr << tool << ": " << e.what() << " (see " << tool << " --help)\n";
    return kExitUsage;
  } catch (const std::exception& e) {
    std::cerr << tool << ": " << e.what() << "\n";
    return kExitFailure;
  } catch (...) {
    std::cerr << tool << ": unknown error\n";
    return kExitFailure;
  }
}

inline bool IsHelp(const std::string& arg) { return arg == "--help" || arg == "-h"; }

// The whole of `text` as a finite number; a UsageError naming `option` otherwise.
inline double ParseNumber(const std::string& option, const std::string& text) {
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (text.empty() || used != text.size() || !std::isfinite(v)) {
    throw UsageError(option + ": expected a finite number, found \"" + text + "\"");
  }
  return v;
}

}  // namespace mm::cli
