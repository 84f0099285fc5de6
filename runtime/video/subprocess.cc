#include "runtime/video/subprocess.h"

#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <regex>
#include <stdexcept>

#include "formats/error.h"

extern char** environ;  // NOLINT(readability-redundant-declaration): POSIX declares it in no header

namespace mm {

namespace {

constexpr std::size_t kMaxErrorBytes = 64 * 1024;

std::string Errno(int err) { return std::strerror(err); }

// An already unlinked temporary file for a child's stderr: nothing is left behind whatever happens.
int AnonymousTempFile() {
  std::error_code ec;
  std::string dir = std::filesystem::temp_directory_path(ec).string();
  if (ec || dir.empty()) dir = "/tmp";
  std::string pattern = dir + "/mm-video-stderr-XXXXXX";
  std::vector<char> buffer(pattern.begin(), pattern.end());
  buffer.push_back('\0');
  const int fd = ::mkostemp(buffer.data(), O_CLOEXEC);
  if (fd < 0) throw FormatError(dir, "temporary file", "a writable folder", Errno(errno));
  ::unlink(buffer.data());
  return fd;
}

// The last kMaxErrorBytes of what the child wrote to the file.
std::string ReadErrors(int fd) {
  struct stat st {};
  if (fd < 0 || ::fstat(fd, &st) != 0 || st.st_size <= 0) return {};
  const auto size = static_cast<std::size_t>(st.st_size);
  const std::size_t count = std::min(size, kMaxErrorBytes);
  std::string text(count, '\0');
  std::size_t done = 0;
  while (done < count) {
    const ssize_t n = ::pread(fd, text.data() + done, count - done, static_cast<off_t>(size - count + done));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    done += static_cast<std::size_t>(n);
  }
  text.resize(done);
  return text;
}

class FileActions {
 public:
  FileActions() { ::posix_spawn_file_actions_init(&actions_); }
  ~FileActions() { ::posix_spawn_file_actions_destroy(&actions_); }
  FileActions(const FileActions&) = delete;
  FileActions& operator=(const FileActions&) = delete;
  posix_spawn_file_actions_t* get() { return &actions_; }

 private:
  posix_spawn_file_actions_t actions_{};
};

// Starts argv with fd 0, 1, 2 from `stdin_fd`, `stdout_fd` (-1: /dev/null) and `stderr_fd`.
pid_t Spawn(const std::vector<std::string>& argv, int stdin_fd, int stdout_fd, int stderr_fd,
            const std::string& option_name) {
  if (argv.empty() || argv[0].empty()) {
    throw OptionsError(option_name + " = \"\": must name a program (e.g. ffmpeg)");
  }
  FileActions actions;
  if (stdin_fd >= 0) {
    ::posix_spawn_file_actions_adddup2(actions.get(), stdin_fd, 0);
  } else {
    ::posix_spawn_file_actions_addopen(actions.get(), 0, "/dev/null", O_RDONLY, 0);
  }
  if (stdout_fd >= 0) {
    ::posix_spawn_file_actions_adddup2(actions.get(), stdout_fd, 1);
  } else {
    ::posix_spawn_file_actions_addopen(actions.get(), 1, "/dev/null", O_WRONLY, 0);
  }
  ::posix_spawn_file_actions_adddup2(actions.get(), stderr_fd, 2);
  std::vector<char*> args;
  args.reserve(argv.size() + 1);
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = -1;
  const int rc = ::posix_spawnp(&pid, args[0], actions.get(), nullptr, args.data(), environ);
  if (rc != 0) {
    const bool has_slash = argv[0].find('/') != std::string::npos;
    std::string why;
    if (rc == ENOENT) {
      why = has_slash ? "no such file" : "not found on PATH";
    } else if (rc == EACCES) {
      why = "not an executable program";
    } else {
      why = "cannot be started (" + Errno(rc) + ")";
    }
    throw OptionsError(option_name + " = " + argv[0] + ": " + why + " (install the Debian package ffmpeg, or set " +
                       option_name + " to the program's path)");
  }
  return pid;
}

void Reap(pid_t pid, ProcessResult* result) {
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) throw std::runtime_error("waitpid: " + Errno(errno));
  }
  if (WIFEXITED(status)) {
    result->exit_code = WEXITSTATUS(status);
  } else if (WIFSIGNALED(status)) {
    result->exit_code = -1;
    result->signal = WTERMSIG(status);
  }
}

void CloseFd(int* fd) {
  if (*fd >= 0) ::close(*fd);
  *fd = -1;
}

}  // namespace

std::string ProcessResult::Describe() const {
  if (exit_code < 0) return "killed by signal " + std::to_string(signal);
  std::string text = "exit status " + std::to_string(exit_code);
  const std::string line = LastMeaningfulLine(errors);
  if (!line.empty()) text += ": \"" + line + "\"";
  return text;
}

std::string LastMeaningfulLine(const std::string& text) {
  static const std::regex kAddress(" @ 0x[0-9a-fA-F]+");  // "[libx264 @ 0x55d0...]": the address is noise
  std::string last;
  std::size_t start = 0;
  while (start <= text.size()) {
    std::size_t end = text.find_first_of("\r\n", start);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(start, end - start);
    const std::size_t first = line.find_first_not_of(" \t");
    const std::size_t last_char = line.find_last_not_of(" \t");
    line = first == std::string::npos ? std::string() : line.substr(first, last_char - first + 1);
    if (!line.empty() && line != "Conversion failed!") last = std::regex_replace(line, kAddress, "");
    start = end + 1;
  }
  return last;
}

ProcessResult RunProcess(const std::vector<std::string>& argv, const std::string& option_name) {
  int errors_fd = AnonymousTempFile();
  int out[2] = {-1, -1};
  if (::pipe2(out, O_CLOEXEC) != 0) {
    CloseFd(&errors_fd);
    throw std::runtime_error("pipe: " + Errno(errno));
  }
  pid_t pid = -1;
  try {
    pid = Spawn(argv, -1, out[1], errors_fd, option_name);
  } catch (...) {
    CloseFd(&out[0]);
    CloseFd(&out[1]);
    CloseFd(&errors_fd);
    throw;
  }
  CloseFd(&out[1]);  // the child's copy keeps the pipe open until it exits
  ProcessResult result;
  char buffer[65536];
  for (;;) {
    const ssize_t n = ::read(out[0], buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    result.output.append(buffer, static_cast<std::size_t>(n));
  }
  CloseFd(&out[0]);
  Reap(pid, &result);
  result.errors = ReadErrors(errors_fd);
  CloseFd(&errors_fd);
  return result;
}

PipedProcess::PipedProcess(const std::vector<std::string>& argv, const std::string& option_name) {
  stderr_fd_ = AnonymousTempFile();
  int in[2] = {-1, -1};
  if (::pipe2(in, O_CLOEXEC) != 0) {
    CloseFd(&stderr_fd_);
    throw std::runtime_error("pipe: " + Errno(errno));
  }
#ifdef F_SETPIPE_SZ
  ::fcntl(in[1], F_SETPIPE_SZ, 1 << 20);  // fewer wake-ups per frame; the default (64 KiB) also works
#endif
  try {
    pid_ = Spawn(argv, in[0], -1, stderr_fd_, option_name);
  } catch (...) {
    CloseFd(&in[0]);
    CloseFd(&in[1]);
    CloseFd(&stderr_fd_);
    throw;
  }
  CloseFd(&in[0]);
  stdin_fd_ = in[1];
}

PipedProcess::~PipedProcess() {
  try {
    Kill();
  } catch (...) {  // NOLINT(bugprone-empty-catch): a destructor must not throw; the child is gone anyway
  }
  CloseFd(&stdin_fd_);
  CloseFd(&stderr_fd_);
}

bool PipedProcess::Write(const void* data, std::size_t bytes) {
  if (stdin_fd_ < 0) return false;
  // A child that has exited would raise SIGPIPE, whose default kills us: block it for this thread while
  // writing and consume the one our write raised (unless one was pending before).
  sigset_t pipe_set;
  sigset_t old_set;
  sigemptyset(&pipe_set);
  sigaddset(&pipe_set, SIGPIPE);
  pthread_sigmask(SIG_BLOCK, &pipe_set, &old_set);
  sigset_t pending;
  sigpending(&pending);
  const bool was_pending = sigismember(&pending, SIGPIPE) == 1;
  const char* p = static_cast<const char*>(data);
  bool ok = true;
  while (bytes > 0) {
    const ssize_t n = ::write(stdin_fd_, p, bytes);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      ok = false;
      break;
    }
    p += n;
    bytes -= static_cast<std::size_t>(n);
  }
  if (!ok && errno == EPIPE && !was_pending) {
    const timespec no_wait{0, 0};
    sigtimedwait(&pipe_set, nullptr, &no_wait);
  }
  pthread_sigmask(SIG_SETMASK, &old_set, nullptr);
  return ok;
}

ProcessResult PipedProcess::Wait() {
  ProcessResult result;
  CloseFd(&stdin_fd_);
  if (pid_ < 0) return result;
  const pid_t pid = pid_;
  pid_ = -1;
  Reap(pid, &result);
  result.errors = ReadErrors(stderr_fd_);
  return result;
}

void PipedProcess::Kill() {
  if (pid_ < 0) return;
  ::kill(pid_, SIGKILL);
  CloseFd(&stdin_fd_);
  ProcessResult ignored;
  const pid_t pid = pid_;
  pid_ = -1;
  Reap(pid, &ignored);
}

}  // namespace mm
