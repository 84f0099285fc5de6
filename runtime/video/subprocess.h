// Child processes for the ffmpeg and ffprobe command lines: started with posix_spawnp (no shell, so no
// quoting), stderr always captured (never printed on our terminal), failures reported in one line.
#pragma once

#include <sys/types.h>

#include <cstddef>
#include <string>
#include <vector>

namespace mm {

// What a finished child did.
struct ProcessResult {
  int exit_code = -1;  // its exit status, or -1 when a signal ended it
  int signal = 0;      // the signal that ended it, 0 when it exited
  std::string output;  // its stdout (RunProcess only)
  std::string errors;  // its stderr (the last 64 KiB)

  bool ok() const { return exit_code == 0; }
  // "exit status 1: \"LINE\"" or "killed by signal 9", LINE being LastMeaningfulLine(errors).
  std::string Describe() const;
};

// The last line of a program's stderr that says something: blank lines and ffmpeg's generic closing
// lines ("Conversion failed!") are skipped; "" when there is none.
std::string LastMeaningfulLine(const std::string& text);

// Runs argv (argv[0] searched on PATH when it has no '/'), stdin from /dev/null, stdout and stderr
// captured, and waits for it. When argv[0] cannot be started throws OptionsError
// "OPTION_NAME = PROGRAM: not found on PATH (install the Debian package ffmpeg, or set OPTION_NAME to the
// program's path)"; a failing program is not an exception (see ProcessResult).
ProcessResult RunProcess(const std::vector<std::string>& argv, const std::string& option_name);

// A running child whose stdin is a pipe written by us; stdout goes to /dev/null, stderr is captured.
class PipedProcess {
 public:
  // Starts argv; throws OptionsError as RunProcess does when it cannot be started.
  PipedProcess(const std::vector<std::string>& argv, const std::string& option_name);
  ~PipedProcess();  // kills (SIGKILL) and reaps a child still running
  PipedProcess(const PipedProcess&) = delete;
  PipedProcess& operator=(const PipedProcess&) = delete;

  // Writes all `bytes`; false when the child no longer reads (it exited: see Wait()). Our process gets
  // no SIGPIPE for it.
  bool Write(const void* data, std::size_t bytes);
  // Closes the child's stdin and waits for it to exit.
  ProcessResult Wait();
  // Kills and reaps the child (nothing when it has already been waited for).
  void Kill();

 private:
  pid_t pid_ = -1;
  int stdin_fd_ = -1;
  int stderr_fd_ = -1;  // an unlinked temporary file
};

}  // namespace mm
