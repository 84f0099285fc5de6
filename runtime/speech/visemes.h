// Timed phonemes to viseme keys (seed paper section 4.2: the phoneme sequence "mapped to the visemes of our
// dataset", then "keyframe interpolation with cosine-shaped acceleration and deceleration"). Each key is the
// moment the mouth reaches a viseme's shape; the animation interpolates between keys.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "formats/phonemes.h"
#include "runtime/speech/phoneme_sets.h"

namespace mm {

struct VisemeOptions {
  PhonemeSet phoneme_set = PhonemeSet::kAuto;  // kAuto: DetectPhonemeSet
  // Plosives (p b t d k g): espeak-ng stamps them at the release, the closure is reached about this long
  // earlier (ms, 0..200). Aligners (pocketsphinx, MFA) start a plosive at its closure: give 0 for their output.
  double stop_lead_ms = 40;
  double diphthong_first_target = 0.25;  // where in a diphthong its first target is reached (fraction, 0..1)
  double diphthong_second_target = 0.6;  // ... and its second (> the first, <= 1)
  // A pause longer than twice this (ms, >= 0) gets two silence keys, this long after its start and before
  // its end, so that the mouth stays closed through it; a shorter pause one key at its centre.
  double silence_ramp_ms = 60;
  void Check() const;
};

struct VisemeKey {
  double key_ms = 0;    // when the viseme's shape is reached; non-decreasing over a sequence
  double start_ms = 0;  // the phoneme's interval
  double end_ms = 0;
  int viseme = 0;       // 0..kNumVisemes-1 (VisemeName)
  std::string phoneme;  // the phoneme's label as given
};

// The keys of a phoneme sequence (validated with ValidatePhonemes: FormatError "(memory)" for a bad one):
//   - plosives: at start - stop_lead_ms; m: at its start (the lips close as it begins);
//   - diphthongs (aU aI eI oU OI, ARPAbet AW AY EY OW OY) and vowels with r: two keys, at
//     diphthong_first_target and diphthong_second_target of the duration;
//   - h / HH: the next phoneme's (first) viseme at the centre (silence when nothing follows);
//   - pauses: sil (see silence_ramp_ms); zero-length pauses (espeak-ng's word joins) give no key;
//   - everything else: its viseme at the centre.
// A key never goes before the previous key: a plosive whose lead would pass it is keyed halfway between the
// previous key and the plosive's start. An unknown phoneme throws OptionsError naming it (no guessing: the
// model's mouth would silently take a wrong shape).
std::vector<VisemeKey> PhonemesToVisemes(const std::vector<TimedPhoneme>& phonemes, const VisemeOptions& options = {});

// TSV with the header "key_ms<TAB>start_ms<TAB>end_ms<TAB>viseme<TAB>phoneme", one row per key, times in ms
// (shortest decimal form that reads back exactly), the viseme by name: the kind of file lip-sync tools
// (Rhubarb Lip Sync) write. Atomic.
void WriteVisemesTsv(const std::vector<VisemeKey>& keys, const std::string& path);

// {"format": "mm-visemes", "version": "1.0", "visemes": [the 15 names], "keys": [{"key_ms", "start_ms",
// "end_ms", "viseme" (name), "viseme_id", "phoneme"}, ...]}.
nlohmann::json VisemesToJson(const std::vector<VisemeKey>& keys);
// VisemesToJson, indented, atomically.
void WriteVisemesJson(const std::vector<VisemeKey>& keys, const std::string& path);

}  // namespace mm
