// Timed phonemes: what the speech side (text-to-speech events or a forced aligner) hands to the animation
// of seed paper section 4.2. Two forms are read, recognised by content:
//   - our TSV ("start_ms<TAB>end_ms<TAB>phoneme" header, one row per phoneme, times in ms), read and written;
//   - Praat TextGrid (the long "ooTextFile" text form and the short form), read only: the usual output of
//     forced aligners (Montreal Forced Aligner, Praat).
// Layout: schemas/phonemes.md; machine-readable: schemas/phonemes.schema.json (the validator reads the
// column names, number syntax, row rules and TextGrid keys from there).
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace mm {

inline constexpr const char* kPhonemesFormat = "mm-phonemes";
inline constexpr int kPhonemesMajor = 1;
inline constexpr int kPhonemesMinor = 0;

struct TimedPhoneme {
  double start_ms = 0;  // from the start of the utterance's audio, >= 0
  double end_ms = 0;    // >= start_ms
  std::string phoneme;  // non-empty, no tab or line break (espeak mnemonic, ARPAbet, IPA, ...)
};

// Reads a TSV or TextGrid file (recognised by content, not by name) and checks it (ValidatePhonemes).
// From a TextGrid: the interval tier named "phones" or "phonemes" (case-insensitive) if present, else the
// first interval tier; empty intervals (silence between labels) are skipped; seconds become ms.
// Throws FormatError naming the file, the item (line, column or key), what was expected and what was found.
std::vector<TimedPhoneme> ReadPhonemes(const std::string& path);

// Throws FormatError when the file is not a valid phoneme file (same checks as ReadPhonemes).
void ValidatePhonemes(const std::string& path);

// Checks a sequence against the row rules of schemas/phonemes.schema.json (non-negative finite times,
// end >= start, each row starting at or after the previous row's end, non-empty labels without tabs).
// `source` names the file (or "(memory)") in the FormatError.
void ValidatePhonemes(const std::vector<TimedPhoneme>& phonemes, const std::string& source);

// Writes the TSV form atomically: the header, one row per phoneme, times in the shortest decimal form that
// reads back to the same double. Validates first. Version 1 files carry no version line (plain TSV for
// spreadsheets and pandas); the reader accepts "# mm-phonemes 1.x" and rejects any other major version, so
// a future major version announces itself in a first line.
void WritePhonemesTsv(const std::vector<TimedPhoneme>& phonemes, const std::string& path);

// For mm-inspect: count, duration, first/last times, the distinct phoneme labels.
nlohmann::json SummarizePhonemes(const std::vector<TimedPhoneme>& phonemes);

}  // namespace mm
