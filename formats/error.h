// Error policy (docs/ERRORS.md): assertions for bugs; FormatError at I/O boundaries; executables catch
// every exception in main() and print its one-line message.
#pragma once

#include <stdexcept>
#include <string>

namespace mm {

// A file that cannot be used. what() is one line: "FILE: ITEM: expected EXPECTED, found FOUND".
class FormatError : public std::runtime_error {
 public:
  FormatError(const std::string& file, const std::string& item, const std::string& expected, const std::string& found);

  const std::string& file() const { return file_; }
  const std::string& item() const { return item_; }
  const std::string& expected() const { return expected_; }
  const std::string& found() const { return found_; }

 private:
  std::string file_, item_, expected_, found_;
};

// Invalid options or arguments: one line naming the field, its value and the violated rule.
class OptionsError : public std::invalid_argument {
 public:
  explicit OptionsError(const std::string& message) : std::invalid_argument(message) {}
};

// Throws FormatError when `path` is not a readable, non-empty regular file; returns its size in bytes.
std::size_t CheckReadableFile(const std::string& path);

// A short, printable, quoted excerpt of untrusted text for error messages: at most max_chars characters,
// bytes outside printable ASCII as \xNN, "..." when cut.
std::string QuotedExcerpt(const std::string& text, std::size_t max_chars = 40);

// Reads the whole file (after CheckReadableFile).
std::string ReadFileBytes(const std::string& path);

}  // namespace mm
