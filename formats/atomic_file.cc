#include "formats/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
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

void FsyncPath(const std::string& path, bool directory) {
  const int fd = ::open(path.c_str(), directory ? (O_RDONLY | O_DIRECTORY) : O_RDONLY);
  if (fd < 0) throw FormatError(path, "fsync", "an openable path", std::strerror(errno));
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0 && !directory) throw FormatError(path, "fsync", "success", std::strerror(err));
}
}  // namespace

AtomicFile::AtomicFile(std::string target_path) : target_path_(std::move(target_path)) {
  if (target_path_.empty()) throw FormatError("(empty path)", "output", "a file name", "an empty string");
  struct stat st {};
  if (::stat(target_path_.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) {
    throw FormatError(target_path_, "output", "a file name", "a directory");
  }
  std::string pattern = target_path_ + ".tmp-XXXXXX";
  std::vector<char> buffer(pattern.begin(), pattern.end());
  buffer.push_back('\0');
  const int fd = ::mkstemp(buffer.data());
  if (fd < 0) {
    throw FormatError(target_path_, "output", "a writable directory " + DirectoryOf(target_path_),
                      std::strerror(errno));
  }
  ::fchmod(fd, 0644);
  ::close(fd);
  temp_path_ = buffer.data();
}

AtomicFile::~AtomicFile() {
  if (!committed_ && !temp_path_.empty()) ::unlink(temp_path_.c_str());
}

void AtomicFile::Commit() {
  FsyncPath(temp_path_, false);
  if (::rename(temp_path_.c_str(), target_path_.c_str()) != 0) {
    throw FormatError(target_path_, "output", "a successful rename from " + temp_path_, std::strerror(errno));
  }
  committed_ = true;
  FsyncPath(DirectoryOf(target_path_), true);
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

}  // namespace mm
