#include "formats/atomic_file.h"

#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "formats/error.h"

namespace mm {

namespace {
std::string DirectoryOf(const std::string& path) {
  const auto slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

std::string FileNameOf(const std::string& path) {
  const auto slash = path.find_last_of('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

void FsyncPath(const std::string& path, bool directory) {
  const int fd = ::open(path.c_str(), directory ? (O_RDONLY | O_DIRECTORY) : O_RDONLY);
  if (fd < 0) throw FormatError(path, "fsync", "an openable path", std::strerror(errno));
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0 && !directory) throw FormatError(path, "fsync", "success", std::strerror(err));
}

// This host's name as it goes into temporary names (letters, digits, '-' and '.' only).
const std::string& HostTag() {
  static const std::string tag = [] {
    char name[HOST_NAME_MAX + 1] = {};
    if (::gethostname(name, sizeof(name) - 1) != 0) return std::string("host");
    std::string t;
    for (const char* p = name; *p != '\0'; ++p) {
      const char c = *p;
      const bool keep = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.';
      t.push_back(keep ? c : '_');
    }
    return t.empty() ? std::string("host") : t;
  }();
  return tag;
}

// The prefix of this host's temporary names for `write_path`: "<file>.tmp-<host>-".
std::string TempPrefix(const std::string& write_path) { return FileNameOf(write_path) + ".tmp-" + HostTag() + "-"; }

// What kind of file `mode` is, for "refusing to replace ...".
const char* KindOf(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a FIFO (named pipe)";
  if (S_ISCHR(mode) || S_ISBLK(mode)) return "a device node";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

// The file an AtomicFile replaces for `target`: the target itself when it is a regular file or does not
// exist, the regular file a symbolic link points to; a FormatError for anything else.
std::string ResolveTarget(const std::string& target) {
  struct stat st {};
  if (::lstat(target.c_str(), &st) != 0) return target;  // absent (or unreachable: creating the temp says why)
  if (S_ISREG(st.st_mode)) return target;
  if (!S_ISLNK(st.st_mode)) {
    throw FormatError(target, "output", "a regular file to replace (or a new name)", KindOf(st.st_mode));
  }
  struct stat pointed {};
  if (::stat(target.c_str(), &pointed) != 0) {
    throw FormatError(target, "output", "a symbolic link to an existing regular file", "a dangling symbolic link");
  }
  if (!S_ISREG(pointed.st_mode)) {
    throw FormatError(target, "output", "a symbolic link to a regular file",
                      std::string("a link to ") + KindOf(pointed.st_mode));
  }
  char resolved[PATH_MAX] = {};
  if (::realpath(target.c_str(), resolved) == nullptr) {
    throw FormatError(target, "output", "a symbolic link that resolves", std::strerror(errno));
  }
  return resolved;
}

// Removes the temporary files a killed process of this host left for `write_path`: names with our prefix
// whose process id is no longer running. Files of running processes and of other hosts (a shared file
// system) stay.
void RemoveStaleTemporaries(const std::string& write_path) {
  const std::string dir = DirectoryOf(write_path);
  const std::string prefix = TempPrefix(write_path);
  DIR* d = ::opendir(dir.c_str());
  if (d == nullptr) return;
  std::vector<std::string> stale;
  while (const dirent* entry = ::readdir(d)) {
    const std::string name = entry->d_name;
    if (name.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string rest = name.substr(prefix.size());
    const auto dash = rest.find('-');
    if (dash == std::string::npos || dash == 0 || dash > 9) continue;
    if (rest.find_first_not_of("0123456789") != dash) continue;
    const long pid = std::strtol(rest.substr(0, dash).c_str(), nullptr, 10);
    if (pid <= 0 || pid == static_cast<long>(::getpid())) continue;
    if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;
    stale.push_back(dir + "/" + name);
  }
  ::closedir(d);
  for (const std::string& path : stale) {
    struct stat st {};
    if (::lstat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode)) ::unlink(path.c_str());
  }
}

std::string MakeTemp(const std::string& pattern_path, const std::string& target) {
  std::vector<char> buffer(pattern_path.begin(), pattern_path.end());
  buffer.push_back('\0');
  const int fd = ::mkstemp(buffer.data());
  if (fd < 0) {
    throw FormatError(target, "output", "a writable directory " + DirectoryOf(pattern_path), std::strerror(errno));
  }
  ::fchmod(fd, 0644);
  ::close(fd);
  return buffer.data();
}

// Copies the file at `path` to standard output.
void CopyToStandardOutput(const std::string& path) {
  std::fflush(stdout);
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) throw FormatError("-", "output", "a readable temporary file " + path, std::strerror(errno));
  std::vector<char> buffer(1 << 16);
  for (;;) {
    const ssize_t n = ::read(fd, buffer.data(), buffer.size());
    if (n == 0) break;
    if (n < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      throw FormatError("-", "output", "a readable temporary file " + path, std::strerror(err));
    }
    for (ssize_t done = 0; done < n;) {
      const ssize_t w = ::write(STDOUT_FILENO, buffer.data() + done, static_cast<size_t>(n - done));
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) {
        const int err = errno;
        ::close(fd);
        throw FormatError("-", "output", "standard output to take every byte", std::strerror(err));
      }
      done += w;
    }
  }
  ::close(fd);
}
}  // namespace

AtomicFile::AtomicFile(std::string target_path) : target_path_(std::move(target_path)) {
  if (target_path_.empty()) throw FormatError("(empty path)", "output", "a file name", "an empty string");
  const std::string unique = HostTag() + "-" + std::to_string(static_cast<long>(::getpid())) + "-XXXXXX";
  if (IsStandardOutput(target_path_)) {
    const char* tmpdir = std::getenv("TMPDIR");
    const std::string dir = tmpdir != nullptr && tmpdir[0] != '\0' ? tmpdir : "/tmp";
    write_path_ = target_path_;
    temp_path_ = MakeTemp(dir + "/mm-stdout.tmp-" + unique, target_path_);
    return;
  }
  write_path_ = ResolveTarget(target_path_);
  RemoveStaleTemporaries(write_path_);
  temp_path_ = MakeTemp(write_path_ + ".tmp-" + unique, target_path_);
}

AtomicFile::~AtomicFile() {
  if (!committed_ && !temp_path_.empty()) ::unlink(temp_path_.c_str());
}

void AtomicFile::Commit() {
  if (IsStandardOutput(write_path_)) {
    CopyToStandardOutput(temp_path_);
    ::unlink(temp_path_.c_str());
    committed_ = true;
    return;
  }
  FsyncPath(temp_path_, false);
  // The target may have been replaced by something else while we wrote.
  struct stat st {};
  if (::lstat(write_path_.c_str(), &st) == 0 && !S_ISREG(st.st_mode)) {
    throw FormatError(target_path_, "output", "a regular file to replace (or a new name)", KindOf(st.st_mode));
  }
  if (::rename(temp_path_.c_str(), write_path_.c_str()) != 0) {
    throw FormatError(target_path_, "output", "a successful rename from " + temp_path_, std::strerror(errno));
  }
  committed_ = true;
  FsyncPath(DirectoryOf(write_path_), true);
}

void WriteFileAtomically(const std::string& path, const std::string& bytes) {
  AtomicFile file(path);
  std::FILE* f = std::fopen(file.temp_path().c_str(), "wb");
  if (f == nullptr) throw FormatError(file.temp_path(), "output", "a writable file", std::strerror(errno));
  const std::size_t written = std::fwrite(bytes.data(), 1, bytes.size(), f);
  const bool ok = written == bytes.size() && std::fflush(f) == 0;
  const int err = errno;
  std::fclose(f);
  if (!ok) throw FormatError(file.temp_path(), "output", "all bytes written", std::strerror(err));
  file.Commit();
}

void CheckOutputWritable(const std::string& path) {
  const AtomicFile probe(path);
  (void)probe;
}

}  // namespace mm
