// Atomic writes: no partly written file ever appears under the target name, also when the process is
// killed mid-write. Content goes to a temporary file in the target's directory (same file system), is
// flushed to disk, then renamed over the target (rename(2) is atomic).
#pragma once

#include <string>

namespace mm {

class AtomicFile {
 public:
  // Reserves a unique temporary file "<target>.tmp-XXXXXX" next to `target_path`.
  // Throws FormatError when the directory is not writable.
  explicit AtomicFile(std::string target_path);
  ~AtomicFile();  // removes the temporary file unless Commit() succeeded
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  const std::string& target_path() const { return target_path_; }
  // Where the writer puts the content (it may truncate and rewrite it).
  const std::string& temp_path() const { return temp_path_; }

  // fsync()s the temporary file, renames it to the target and fsync()s the directory.
  void Commit();

 private:
  std::string target_path_;
  std::string temp_path_;
  bool committed_ = false;
};

// Writes `bytes` to `path` atomically.
void WriteFileAtomically(const std::string& path, const std::string& bytes);

}  // namespace mm
