// Running a tool of build/bin as a user would, for the tools' tests: its exit code, stdout and stderr.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace mm::testing {

struct ToolRun {
  int exit_code = -1;
  std::string out, err;
};

inline std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Runs the shell command line `command_line` with stdout and stderr captured in `scratch_dir` (created when
// absent).
inline ToolRun RunShell(const std::string& command_line, const std::string& scratch_dir) {
  std::filesystem::create_directories(scratch_dir);
  const std::string out = scratch_dir + "/stdout", err = scratch_dir + "/stderr";
  const int status = std::system((command_line + " >" + out + " 2>" + err).c_str());
  ToolRun r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = Slurp(out);
  r.err = Slurp(err);
  return r;
}

// Runs "build/bin/" + command_line, as RunShell.
inline ToolRun RunTool(const std::string& command_line, const std::string& scratch_dir) {
  return RunShell(std::string(MM_BINARY_DIR) + "/bin/" + command_line, scratch_dir);
}

inline int Lines(const std::string& s) { return static_cast<int>(std::count(s.begin(), s.end(), '\n')); }

}  // namespace mm::testing
