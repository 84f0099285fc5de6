// Atomic writes: no partly written file ever appears under the target name, also when the process is
// killed mid-write. Content goes to a temporary file in the target's directory (same file system), is
// flushed to disk, then renamed over the target (rename(2) is atomic).
//
// What may be replaced (docs/THREAT_MODEL.md): only a regular file. A symbolic link to a regular file is
// followed: the file it points to is replaced and the link stays. A FIFO, a device node, a socket, a
// directory or a dangling link is refused before anything is written. The target "-" is standard output:
// the content is written to a temporary file first and copied to stdout at Commit().
//
// Temporary names are "<target>.tmp-<host>-<pid>-XXXXXX" (unique, mkstemp). Those a killed process of this
// host left behind for the same target are removed the next time the target is written.
#pragma once

#include <string>

namespace mm {

class AtomicFile {
 public:
  // Checks the target (see above) and reserves a unique temporary file next to it. Throws FormatError when
  // the target may not be replaced or the directory is not writable.
  explicit AtomicFile(std::string target_path);
  ~AtomicFile();  // removes the temporary file unless Commit() succeeded
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  // The name as given (for messages); "-" for standard output.
  const std::string& target_path() const { return target_path_; }
  // Where the writer puts the content (it may truncate and rewrite it).
  const std::string& temp_path() const { return temp_path_; }

  // fsync()s the temporary file, renames it to the target and fsync()s the directory (for "-": copies it
  // to standard output).
  void Commit();

 private:
  std::string target_path_;
  std::string write_path_;  // the file replaced: the target, or the regular file a symbolic link names
  std::string temp_path_;
  bool committed_ = false;
};

// Writes `bytes` to `path` atomically ("-": standard output).
void WriteFileAtomically(const std::string& path, const std::string& bytes);

// Checks, before a long job starts, that `path` could be written by an AtomicFile (the rules above, a
// writable directory); throws FormatError otherwise. Leaves nothing behind.
void CheckOutputWritable(const std::string& path);

// True for the name of standard output ("-").
inline bool IsStandardOutput(const std::string& path) { return path == "-"; }

}  // namespace mm
