#include "formats/wav.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <optional>

#include "formats/atomic_file.h"
#include "formats/error.h"

namespace mm {

namespace {

constexpr std::uint16_t kFormatPcm = 1;
constexpr std::uint16_t kFormatFloat = 3;
constexpr std::uint16_t kFormatExtensible = 0xFFFE;
constexpr std::uint32_t kMaxSampleRateHz = 10'000'000;
constexpr int kMaxChannels = 1024;

std::uint16_t U16(const std::string& b, std::size_t at) {
  return static_cast<std::uint16_t>(static_cast<unsigned char>(b[at]) | (static_cast<unsigned char>(b[at + 1]) << 8));
}

std::uint32_t U32(const std::string& b, std::size_t at) {
  return static_cast<std::uint32_t>(U16(b, at)) | (static_cast<std::uint32_t>(U16(b, at + 2)) << 16);
}

// Four bytes as printable text for messages ("RIFF", or "\x00..." for binary).
std::string FourCc(const std::string& b, std::size_t at) {
  return QuotedExcerpt(at < b.size() ? b.substr(at, 4) : std::string(), 4);
}

struct Format {
  std::uint16_t encoding = 0;  // kFormatPcm or kFormatFloat (the extensible wrapper resolved)
  int channels = 0;
  std::uint32_t sample_rate_hz = 0;
  int bits = 0;
  int block_align = 0;
};

Format ParseFormat(const std::string& b, std::size_t at, std::uint32_t size, const std::string& path) {
  if (size < 16) throw FormatError(path, "fmt chunk", "at least 16 bytes", std::to_string(size) + " bytes");
  Format f;
  f.encoding = U16(b, at);
  f.channels = U16(b, at + 2);
  f.sample_rate_hz = U32(b, at + 4);
  f.block_align = U16(b, at + 12);
  f.bits = U16(b, at + 14);
  if (f.encoding == kFormatExtensible) {
    if (size < 40) {
      throw FormatError(path, "fmt chunk", "40 bytes for WAVE_FORMAT_EXTENSIBLE", std::to_string(size) + " bytes");
    }
    f.encoding = U16(b, at + 24);  // the first two bytes of the sub-format GUID are the format tag
  }
  if (f.encoding != kFormatPcm && f.encoding != kFormatFloat) {
    throw FormatError(path, "fmt chunk format", "1 (integer PCM) or 3 (IEEE float)", std::to_string(f.encoding));
  }
  if (f.channels < 1 || f.channels > kMaxChannels) {
    throw FormatError(path, "fmt chunk channels", "1.." + std::to_string(kMaxChannels), std::to_string(f.channels));
  }
  if (f.sample_rate_hz < 1 || f.sample_rate_hz > kMaxSampleRateHz) {
    throw FormatError(path, "fmt chunk sample rate", "1.." + std::to_string(kMaxSampleRateHz) + " Hz",
                      std::to_string(f.sample_rate_hz));
  }
  const bool pcm_ok = f.encoding == kFormatPcm && (f.bits == 8 || f.bits == 16 || f.bits == 24 || f.bits == 32);
  const bool float_ok = f.encoding == kFormatFloat && (f.bits == 32 || f.bits == 64);
  if (!pcm_ok && !float_ok) {
    throw FormatError(path, "fmt chunk bits per sample",
                      f.encoding == kFormatPcm ? "8, 16, 24 or 32 for integer PCM" : "32 or 64 for IEEE float",
                      std::to_string(f.bits));
  }
  if (f.block_align != f.channels * f.bits / 8) {
    throw FormatError(path, "fmt chunk block align", std::to_string(f.channels * f.bits / 8) + " (channels x bytes)",
                      std::to_string(f.block_align));
  }
  return f;
}

// One sample at `at`, full scale -1..1.
double Sample(const std::string& b, std::size_t at, const Format& f) {
  if (f.encoding == kFormatFloat) {
    if (f.bits == 32) {
      const std::uint32_t bits = U32(b, at);
      float v = 0;
      std::memcpy(&v, &bits, sizeof v);
      return v;
    }
    const std::uint64_t bits =
        static_cast<std::uint64_t>(U32(b, at)) | (static_cast<std::uint64_t>(U32(b, at + 4)) << 32);
    double v = 0;
    std::memcpy(&v, &bits, sizeof v);
    return v;
  }
  switch (f.bits) {
    case 8:  // unsigned, 128 is zero
      return (static_cast<unsigned char>(b[at]) - 128.0) / 128.0;
    case 16:
      return static_cast<std::int16_t>(U16(b, at)) / 32768.0;
    case 24: {
      std::int32_t v = static_cast<std::int32_t>(U16(b, at)) | (static_cast<unsigned char>(b[at + 2]) << 16);
      if (v & 0x800000) v -= 0x1000000;
      return v / 8388608.0;
    }
    default:
      return static_cast<std::int32_t>(U32(b, at)) / 2147483648.0;
  }
}

void PutU16(std::string* b, std::uint16_t v) {
  b->push_back(static_cast<char>(v & 0xff));
  b->push_back(static_cast<char>(v >> 8));
}

void PutU32(std::string* b, std::uint32_t v) {
  PutU16(b, static_cast<std::uint16_t>(v & 0xffff));
  PutU16(b, static_cast<std::uint16_t>(v >> 16));
}

}  // namespace

Audio ReadWav(const std::string& path) {
  const std::string b = ReadFileBytes(path);
  const std::size_t file_size = b.size();
  if (file_size < 12 || b.compare(0, 4, "RIFF") != 0 || b.compare(8, 4, "WAVE") != 0) {
    throw FormatError(path, "header", "a RIFF/WAVE audio file (\"RIFF\" size \"WAVE\")",
                      file_size < 12 ? std::to_string(file_size) + " bytes" : FourCc(b, 0) + " ... " + FourCc(b, 8));
  }
  const std::uint64_t riff_end = 8 + static_cast<std::uint64_t>(U32(b, 4));
  if (riff_end > file_size) {
    throw FormatError(path, "RIFF size", "at most the file's " + std::to_string(file_size - 8) + " bytes after it",
                      std::to_string(riff_end - 8) + " (truncated file?)");
  }
  std::optional<Format> format;
  std::size_t data_at = 0;
  std::uint32_t data_size = 0;
  bool have_data = false;
  std::size_t at = 12;
  while (at + 8 <= riff_end) {
    const std::uint32_t size = U32(b, at + 4);
    const std::size_t body = at + 8;
    if (size > riff_end - body) {
      throw FormatError(path, "chunk " + FourCc(b, at) + " at byte " + std::to_string(at),
                        "a size of at most the " + std::to_string(riff_end - body) + " bytes left",
                        std::to_string(size) + " (truncated file?)");
    }
    if (b.compare(at, 4, "fmt ") == 0) {
      format = ParseFormat(b, body, size, path);
    } else if (b.compare(at, 4, "data") == 0 && !have_data) {
      data_at = body;
      data_size = size;
      have_data = true;
    }
    at = body + size + (size & 1u);  // chunks are padded to an even size
  }
  if (!format) throw FormatError(path, "fmt chunk", "a fmt chunk", "none");
  if (!have_data) throw FormatError(path, "data chunk", "a data chunk", "none");
  if (data_size % static_cast<std::uint32_t>(format->block_align) != 0) {
    throw FormatError(path, "data chunk size", "a multiple of the block align " + std::to_string(format->block_align),
                      std::to_string(data_size));
  }
  Audio audio;
  audio.sample_rate_hz = static_cast<int>(format->sample_rate_hz);
  const std::size_t frames = data_size / static_cast<std::uint32_t>(format->block_align);
  const std::size_t bytes = static_cast<std::size_t>(format->bits / 8);
  audio.samples.resize(frames);
  for (std::size_t i = 0; i < frames; ++i) {
    double sum = 0;
    const std::size_t frame_at = data_at + i * static_cast<std::size_t>(format->block_align);
    for (int c = 0; c < format->channels; ++c) sum += Sample(b, frame_at + c * bytes, *format);
    if (!std::isfinite(sum)) {
      throw FormatError(path, "sample " + std::to_string(i), "a finite number", "NaN or infinity");
    }
    audio.samples[i] = static_cast<float>(sum / format->channels);
  }
  return audio;
}

void WriteWav(const Audio& audio, const std::string& path) {
  if (audio.sample_rate_hz <= 0 || static_cast<std::uint32_t>(audio.sample_rate_hz) > kMaxSampleRateHz) {
    throw FormatError(path, "sample rate", "1.." + std::to_string(kMaxSampleRateHz) + " Hz",
                      std::to_string(audio.sample_rate_hz));
  }
  const std::uint64_t data_size = 2 * static_cast<std::uint64_t>(audio.samples.size());
  if (data_size > 0xFFFFFFFFull - 44) {
    throw FormatError(path, "samples", "at most 2^31 - 23 (the RIFF size limit)", std::to_string(audio.samples.size()));
  }
  std::string b;
  b.reserve(44 + data_size);
  b += "RIFF";
  PutU32(&b, static_cast<std::uint32_t>(36 + data_size));
  b += "WAVEfmt ";
  PutU32(&b, 16);
  PutU16(&b, kFormatPcm);
  PutU16(&b, 1);  // mono
  PutU32(&b, static_cast<std::uint32_t>(audio.sample_rate_hz));
  PutU32(&b, static_cast<std::uint32_t>(audio.sample_rate_hz) * 2);  // bytes per second
  PutU16(&b, 2);                                                     // block align
  PutU16(&b, 16);
  b += "data";
  PutU32(&b, static_cast<std::uint32_t>(data_size));
  for (std::size_t i = 0; i < audio.samples.size(); ++i) {
    const float v = audio.samples[i];
    if (!std::isfinite(v)) throw FormatError(path, "sample " + std::to_string(i), "a finite number", "NaN or infinity");
    // The reader's scale (q / 32768), so that 16-bit values read back exactly; +1 clips to 32767.
    const double scaled = std::clamp(std::round(static_cast<double>(v) * 32768.0), -32768.0, 32767.0);
    PutU16(&b, static_cast<std::uint16_t>(static_cast<std::int16_t>(scaled)));
  }
  WriteFileAtomically(path, b);
}

}  // namespace mm
