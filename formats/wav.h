// Audio files: RIFF/WAVE, the exchange format of the speech stage (seed paper section 4.2: the audio a face
// speaks and the recording an aligner times). Not a format of ours, so no schema: the reader accepts what
// common tools write (integer PCM of 8, 16, 24 or 32 bits, IEEE float of 32 or 64 bits, WAVE_FORMAT_EXTENSIBLE
// wrapping either, any number of channels) and the writer writes the most widely read form (16-bit PCM mono).
#pragma once

#include <string>
#include <vector>

namespace mm {

// Mono audio in memory.
struct Audio {
  int sample_rate_hz = 0;      // samples per second, > 0
  std::vector<float> samples;  // mono, full scale -1..1 (values beyond are clipped when written)

  double duration_ms() const { return sample_rate_hz > 0 ? 1000.0 * samples.size() / sample_rate_hz : 0.0; }
};

// Reads a WAV file; several channels are averaged to mono. Every size the header claims (the RIFF size, each
// chunk's size, the data size) is checked against the file's real size before anything is allocated.
// Throws FormatError (one line naming the file, the item, what was expected and what was found) for a file
// that is not RIFF/WAVE, is truncated, or holds an encoding other than the ones above.
Audio ReadWav(const std::string& path);

// Writes 16-bit PCM mono, atomically (formats/atomic_file.h); samples beyond -1..1 are clipped. Throws
// FormatError naming the file for a sample rate <= 0 or a non-finite sample.
void WriteWav(const Audio& audio, const std::string& path);

}  // namespace mm
