#include "runtime/video/wav_info.h"

#include <algorithm>
#include <array>
#include <fstream>

#include "formats/error.h"

namespace mm {

namespace {

std::uint32_t Le32(const unsigned char* p) {
  return static_cast<std::uint32_t>(p[0]) | static_cast<std::uint32_t>(p[1]) << 8 |
         static_cast<std::uint32_t>(p[2]) << 16 | static_cast<std::uint32_t>(p[3]) << 24;
}
int Le16(const unsigned char* p) { return static_cast<int>(p[0]) | static_cast<int>(p[1]) << 8; }

std::string Printable(const unsigned char* p, int n) {
  std::string s;
  for (int i = 0; i < n; ++i) s += (p[i] >= 32 && p[i] < 127) ? static_cast<char>(p[i]) : '?';
  return "\"" + s + "\"";
}

}  // namespace

WavInfo ReadWavInfo(const std::string& path) {
  const std::uint64_t file_bytes = CheckReadableFile(path);
  std::ifstream in(path, std::ios::binary);
  std::array<unsigned char, 12> riff{};
  if (!in.read(reinterpret_cast<char*>(riff.data()), riff.size())) {
    throw FormatError(path, "header", "a RIFF WAVE file (12-byte header)", std::to_string(file_bytes) + " bytes");
  }
  if (std::string(riff.begin(), riff.begin() + 4) != "RIFF" || std::string(riff.begin() + 8, riff.end()) != "WAVE") {
    throw FormatError(path, "header", "a RIFF WAVE file",
                      Printable(riff.data(), 4) + " " + Printable(riff.data() + 8, 4));
  }
  WavInfo info;
  bool have_format = false;
  int block_align = 0;
  std::uint64_t offset = 12;
  for (;;) {
    std::array<unsigned char, 8> chunk{};
    if (!in.read(reinterpret_cast<char*>(chunk.data()), chunk.size())) {
      throw FormatError(path, "chunks", have_format ? "a \"data\" chunk" : "a \"fmt \" chunk", "the end of the file");
    }
    offset += chunk.size();
    const std::string id(chunk.begin(), chunk.begin() + 4);
    const std::uint32_t size = Le32(chunk.data() + 4);
    if (id == "fmt ") {
      if (size < 16) throw FormatError(path, "\"fmt \" chunk", ">= 16 bytes", std::to_string(size) + " bytes");
      std::array<unsigned char, 40> fmt{};
      const std::uint32_t keep = std::min<std::uint32_t>(size, fmt.size());
      if (!in.read(reinterpret_cast<char*>(fmt.data()), keep)) {
        throw FormatError(path, "\"fmt \" chunk", std::to_string(size) + " bytes", "the end of the file");
      }
      info.format_tag = Le16(fmt.data());
      info.channels = Le16(fmt.data() + 2);
      info.sample_rate_hz = static_cast<int>(Le32(fmt.data() + 4));
      block_align = Le16(fmt.data() + 12);
      info.bits_per_sample = Le16(fmt.data() + 14);
      if (info.format_tag == 0xFFFE && keep >= 26) info.format_tag = Le16(fmt.data() + 24);  // the sub-format GUID
      if (info.channels <= 0 || info.sample_rate_hz <= 0 || block_align <= 0) {
        throw FormatError(path, "\"fmt \" chunk", "channels, sample rate and block size > 0",
                          std::to_string(info.channels) + ", " + std::to_string(info.sample_rate_hz) + " Hz, " +
                              std::to_string(block_align));
      }
      have_format = true;
      in.seekg(static_cast<std::streamoff>(std::uint64_t{size} - keep + (size & 1U)), std::ios::cur);
    } else if (id == "data") {
      if (!have_format) throw FormatError(path, "chunks", "\"fmt \" before \"data\"", "\"data\" first");
      const std::uint64_t rest = file_bytes > offset ? file_bytes - offset : 0;
      std::uint64_t bytes = size;
      if (size == 0 || size == 0xFFFFFFFFU || size > rest) bytes = rest;
      info.sample_frames = static_cast<std::int64_t>(bytes / static_cast<std::uint64_t>(block_align));
      return info;
    } else {
      in.seekg(static_cast<std::streamoff>(std::uint64_t{size} + (size & 1U)), std::ios::cur);
    }
    offset += size + (size & 1U);
  }
}

}  // namespace mm
