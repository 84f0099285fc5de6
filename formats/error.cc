#include "formats/error.h"

#include <sys/stat.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

namespace mm {

namespace {
std::string OneLine(std::string s) {
  for (char& c : s) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  return s;
}
}  // namespace

FormatError::FormatError(const std::string& file, const std::string& item, const std::string& expected,
                         const std::string& found)
    : std::runtime_error(OneLine(file + ": " + item + ": expected " + expected + ", found " + found)),
      file_(file),
      item_(item),
      expected_(expected),
      found_(found) {}

std::string QuotedExcerpt(const std::string& text, std::size_t max_chars) {
  std::string out = "\"";
  for (std::size_t i = 0; i < text.size() && i < max_chars; ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      static const char* kHex = "0123456789abcdef";
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  if (text.size() > max_chars) out += "...";
  return out + "\"";
}

std::size_t CheckReadableFile(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    throw FormatError(path, "file", "an existing file", std::strerror(errno));
  }
  if (S_ISDIR(st.st_mode)) throw FormatError(path, "file", "a regular file", "a directory");
  if (!S_ISREG(st.st_mode)) throw FormatError(path, "file", "a regular file", "a special file");
  if (st.st_size == 0) throw FormatError(path, "file", "a non-empty file", "an empty file (0 bytes)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FormatError(path, "file", "a readable file", std::strerror(errno));
  return static_cast<std::size_t>(st.st_size);
}

std::string ReadFileBytes(const std::string& path) {
  CheckReadableFile(path);
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw FormatError(path, "file", "a readable file", "a read error");
  return ss.str();
}

}  // namespace mm
