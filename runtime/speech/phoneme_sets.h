// The phoneme sets the speech stage reads (seed paper section 4.2: "a temporal sequence of phonemes that can
// be mapped to the visemes of our dataset") and what each phoneme does to the mouth:
//   - espeak-ng's ASCII mnemonics of en-us (what SynthesizeText reports: "h", "@", "oU", "_:", ...);
//   - ARPAbet (CMUdict, pocketsphinx, Montreal Forced Aligner's English models): any case, with or without
//     stress digits ("AH0", "ah", "HH");
//   - IPA (espeak-ng's IPA names, aligners' IPA dictionaries), best effort: length, stress and tie marks are
//     ignored and a label of several sounds ("aɪ", "ɑːɹ") is read as its first and last sound.
// The visemes are the 15 of MPEG-4 / Oculus OVR (docs/SPEECH.md has the table).
#pragma once

#include <string>
#include <vector>

#include "formats/phonemes.h"

namespace mm {

inline constexpr int kNumVisemes = 15;

// "sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS", "nn", "RR", "aa", "E", "ih", "oh", "ou" for ids 0..14: the
// labels under which the model stores its expression examples. Throws OptionsError for an id out of range.
const std::string& VisemeName(int viseme_id);
// The id of a viseme name (exact spelling), or -1.
int VisemeId(const std::string& name);

enum class PhonemeSet { kAuto, kEspeak, kArpabet, kIpa };

// "auto", "espeak", "arpabet", "ipa".
std::string PhonemeSetName(PhonemeSet set);
// The inverse of PhonemeSetName; OptionsError naming the text otherwise.
PhonemeSet ParsePhonemeSet(const std::string& name);

// What one phoneme does to the mouth.
struct PhonemeVisemes {
  std::vector<int> targets;     // viseme ids: one, or two for a diphthong (or a vowel with r); empty when takes_next
  bool plosive = false;         // p b t d k g (and espeak-ng's flap variants): a closure before the release
  bool bilabial_nasal = false;  // m: a closure from its start
  bool takes_next = false;      // h: shaped like the phoneme after it
  bool silence = false;         // a pause
};

// Throws OptionsError naming the phoneme when `set` (not kAuto) does not know it.
PhonemeVisemes ClassifyPhoneme(const std::string& phoneme, PhonemeSet set);

// True when `set` (not kAuto) knows the phoneme.
bool KnowsPhoneme(const std::string& phoneme, PhonemeSet set);

// The set of a sequence: the one that knows every label; when several do, ARPAbet if every label is upper
// case (or digits), else espeak-ng, then ARPAbet, then IPA. Throws OptionsError naming the first label (and
// its time) that the set knowing most labels does not know.
PhonemeSet DetectPhonemeSet(const std::vector<TimedPhoneme>& phonemes);

// ARPAbet (CMUdict's 39 phones, upper case, no stress) for an espeak-ng en-us mnemonic: none for a pause or
// a transition ("_:", ";"), one for most, two for a vowel with r ("A@" -> AA R) or a syllabic consonant
// ("@L" -> AH L). Throws OptionsError naming an unknown mnemonic.
std::vector<std::string> EspeakToArpabet(const std::string& mnemonic);

// An ARPAbet label in CMUdict's form: upper case, stress digits removed ("ah0" -> "AH").
std::string NormalizeArpabet(const std::string& phoneme);

}  // namespace mm
