// Text to speech with timed phonemes (seed paper section 4.2: "visual speech synthesis from ... text"):
// libespeak-ng (Debian libespeak-ng-dev) speaks the text and reports each phoneme with its time in the audio,
// the sequence the visemes of the model are keyed to (runtime/speech/visemes.h).
#pragma once

#include <string>
#include <vector>

#include "formats/phonemes.h"
#include "formats/wav.h"

namespace mm {

struct TextToSpeechOptions {
  std::string voice = "en-us";  // an espeak-ng voice name ("en-us", "en" (British), "de", ...; espeak-ng --voices)
  int rate_wpm = 175;           // speaking rate, words per minute, 80..450 (espeak-ng's range)
  int pitch = 50;               // base pitch, 0..100 (espeak-ng's scale; 50 is the voice's normal)
  void Check() const;
};

struct SynthesizedSpeech {
  Audio audio;  // mono at espeak-ng's rate (22050 Hz)
  // espeak-ng's ASCII phoneme mnemonics ("h", "@", "oU", "_:" for a pause; docs/SPEECH.md), in order; start_ms
  // is espeak-ng's time of the phoneme, end_ms the next phoneme's start (the last: the audio's end).
  std::vector<TimedPhoneme> phonemes;
};

// Speaks `utf8_text`. Thread-safe: espeak-ng is one global synthesiser, initialised once and used under a
// mutex. It keeps some state between calls: a later call can make a pause ~20 ms longer (docs/SPEECH.md);
// the phonemes always match the audio of their own call. Throws OptionsError (one line) for invalid
// options, an unknown voice, empty or whitespace-only text, text that is not valid UTF-8, and text with
// nothing to speak (only punctuation, symbols or control characters); std::runtime_error when espeak-ng
// itself fails (its data missing).
SynthesizedSpeech SynthesizeText(const std::string& utf8_text, const TextToSpeechOptions& options = {});

// True for espeak-ng's pause mnemonics ("_", "_:", "_!", "_|", ...).
bool IsEspeakPause(const std::string& mnemonic);

}  // namespace mm
