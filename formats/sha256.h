// SHA-256 (FIPS 180-4) content hashes, used for provenance and to tie fit files to their model.
#pragma once

#include <cstdint>
#include <string>

namespace mm {

class Sha256 {
 public:
  Sha256();
  void Update(const void* data, std::size_t size);
  std::string HexDigest();  // finalises; call once

 private:
  void Block(const std::uint8_t* block);
  std::uint32_t state_[8];
  std::uint8_t buffer_[64];
  std::uint64_t total_bytes_ = 0;
  std::size_t buffered_ = 0;
};

std::string Sha256Hex(const std::string& bytes);
// Streams the file; throws FormatError when it cannot be read.
std::string Sha256FileHex(const std::string& path);

}  // namespace mm
