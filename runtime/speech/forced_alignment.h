// Forced alignment of a transcript to its recording (seed paper section 4.2: "Phonetic alignment of speech
// and text has been provided by the CMU-SPHINX system"): pocketsphinx (Debian libpocketsphinx-dev,
// 0.8+5prealpha, the en-us model of pocketsphinx-en-us) times each phone of the transcript's pronunciation.
//
// Method (that version has no alignment API): every phone becomes a dictionary word of its own, the
// transcript a JSGF grammar of its words' pronunciations (CMUdict variants as alternatives, an optional
// silence between words), decoded over the whole utterance at 16 kHz with the model's silence removal off.
// The same audio is then decoded by a free phone loop (any phone after any phone); the confidence compares
// the two acoustic scores (below). docs/SPEECH.md has the measured accuracy.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

#include "formats/phonemes.h"
#include "formats/wav.h"

namespace mm {

inline constexpr const char* kDefaultPocketsphinxModelDir = "/usr/share/pocketsphinx/model/en-us/en-us";
inline constexpr const char* kDefaultPocketsphinxDictionary = "/usr/share/pocketsphinx/model/en-us/cmudict-en-us.dict";

struct AlignmentOptions {
  std::string model_dir = kDefaultPocketsphinxModelDir;          // acoustic model folder (with mdef)
  std::string dictionary_path = kDefaultPocketsphinxDictionary;  // CMUdict-format pronunciations
  // Below this confidence (0..1) the alignment's warning says the transcript may not match the audio.
  double min_confidence = 0.3;
  // Words missing from the dictionary: pronounced by espeak-ng's letter-to-sound rules (mapped to ARPAbet)
  // with a warning; false: AlignmentError naming the word.
  bool guess_unknown_words = true;
  double min_audio_ms = 200;  // shorter audio: AlignmentError (ms, >= 30)
  void Check() const;
};

struct Alignment {
  // ARPAbet phones without stress ("HH", "AH", ...), silence as "SIL"; contiguous from the first frame.
  std::vector<TimedPhoneme> phonemes;
  // The transcript's words (lower case, as in the dictionary) with their spans; pauses are not words.
  std::vector<TimedPhoneme> words;
  // Acoustic score of the forced alignment minus that of the free phone loop, per 10 ms frame of speech
  // (pauses left out), in nats: near 0 when the transcript's phones explain the audio as well as the best
  // unconstrained phone sequence, strongly negative when the audio holds other words.
  double score_per_frame_nats = 0;
  // score_per_frame_nats mapped linearly to 0..1: 0 at kZeroConfidenceScore, 1 at kFullConfidenceScore.
  // Measured on espeak-ng's voices (docs/SPEECH.md): matching transcripts 0.41..1 (median 0.79), whole
  // other sentences 0..0.15; a few words substituted fall in between and are not reliably told apart.
  double confidence = 0;
  std::vector<double> word_scores_nats;  // per word of `words`, as score_per_frame_nats over its frames
  std::string warning;                   // empty, or one line: low confidence, guessed pronunciations
};

// The ends of the confidence scale (nats per frame, see Alignment::score_per_frame_nats).
inline constexpr double kFullConfidenceScore = -1.0;
inline constexpr double kZeroConfidenceScore = -4.0;

// Problems with the audio or the transcript: one line.
class AlignmentError : public std::runtime_error {
 public:
  explicit AlignmentError(const std::string& message) : std::runtime_error(message) {}
};

// Aligns `transcript` (UTF-8 text; words are runs of letters, digits and inner apostrophes, case-insensitive)
// to `audio` (any rate; resampled to 16 kHz). Thread-safe (a decoder per call, pocketsphinx's global
// logging silenced under a mutex). Throws OptionsError for invalid options or a transcript without words,
// AlignmentError for audio too short or silent, a word not in the dictionary (when not guessing), and
// "the transcript does not match the audio" when no alignment through the whole transcript exists.
Alignment AlignTranscript(const Audio& audio, const std::string& transcript, const AlignmentOptions& options = {});

// The transcript's words as AlignTranscript reads them (lower case).
std::vector<std::string> TranscriptWords(const std::string& transcript);

}  // namespace mm
