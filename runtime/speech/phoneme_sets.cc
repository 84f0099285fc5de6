#include "runtime/speech/phoneme_sets.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <map>
#include <sstream>

#include "formats/error.h"

namespace mm {

namespace {

enum Viseme { sil, PP, FF, TH, DD, kk, CH, SS, nn, RR, aa, E, ih, oh, ou, none = -1 };

const std::array<std::string, kNumVisemes> kVisemeNames = {"sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS",
                                                           "nn",  "RR", "aa", "E",  "ih", "oh", "ou"};

enum Kind { kPlain, kPlosive, kNasalClosure, kTakesNext, kSilence };

struct Entry {
  int first = none, second = none;
  Kind kind = kPlain;
  const char* arpabet = "";  // espeak-ng only: the ARPAbet phones, space-separated
};

PhonemeVisemes ToVisemes(const Entry& e) {
  PhonemeVisemes v;
  if (e.first != none) v.targets.push_back(e.first);
  if (e.second != none) v.targets.push_back(e.second);
  v.plosive = e.kind == kPlosive;
  v.bilabial_nasal = e.kind == kNasalClosure;
  v.takes_next = e.kind == kTakesNext;
  v.silence = e.kind == kSilence;
  if (v.silence) v.targets = {sil};
  return v;
}

// espeak-ng en-us mnemonics: the table of docs/shared speech notes, extended with the variants espeak-ng 1.51
// reports for English text (collected by synthesising a long English text).
const std::map<std::string, Entry>& EspeakTable() {
  static const std::map<std::string, Entry> t = {
      {"p", {PP, none, kPlosive, "P"}},
      {"b", {PP, none, kPlosive, "B"}},
      {"m", {PP, none, kNasalClosure, "M"}},
      {"m-", {PP, none, kNasalClosure, "AH M"}},
      {"f", {FF, none, kPlain, "F"}},
      {"v", {FF, none, kPlain, "V"}},
      {"T", {TH, none, kPlain, "TH"}},
      {"D", {TH, none, kPlain, "DH"}},
      {"t", {DD, none, kPlosive, "T"}},
      {"d", {DD, none, kPlosive, "D"}},
      {"t#", {DD, none, kPlosive, "T"}},  // flap
      {"d#", {DD, none, kPlosive, "D"}},
      {"t2", {DD, none, kPlosive, "T"}},
      {"d2", {DD, none, kPlosive, "D"}},
      {"?", {DD, none, kPlain, "T"}},  // glottal stop
      {"k", {kk, none, kPlosive, "K"}},
      {"g", {kk, none, kPlosive, "G"}},
      {"N", {kk, none, kPlain, "NG"}},
      {"x", {kk, none, kPlain, "K"}},
      {"tS", {CH, none, kPlain, "CH"}},
      {"dZ", {CH, none, kPlain, "JH"}},
      {"S", {CH, none, kPlain, "SH"}},
      {"Z", {CH, none, kPlain, "ZH"}},
      {"s", {SS, none, kPlain, "S"}},
      {"z", {SS, none, kPlain, "Z"}},
      {"n", {nn, none, kPlain, "N"}},
      {"n-", {nn, none, kPlain, "AH N"}},
      {"l", {nn, none, kPlain, "L"}},
      {"l-", {nn, none, kPlain, "AH L"}},
      {"@L", {nn, none, kPlain, "AH L"}},  // syllabic l
      {"r", {RR, none, kPlain, "R"}},
      {"r-", {RR, none, kPlain, "R"}},
      {"3", {RR, none, kPlain, "ER"}},
      {"3:", {RR, none, kPlain, "ER"}},
      {"a", {aa, none, kPlain, "AE"}},
      {"aa", {aa, none, kPlain, "AE"}},
      {"A:", {aa, none, kPlain, "AA"}},
      {"A", {aa, none, kPlain, "AA"}},
      {"0", {aa, none, kPlain, "AA"}},
      {"V", {aa, none, kPlain, "AH"}},
      {"E", {E, none, kPlain, "EH"}},
      {"E2", {E, none, kPlain, "EH"}},
      {"e", {E, none, kPlain, "EH"}},
      {"@", {E, none, kPlain, "AH"}},
      {"@2", {E, none, kPlain, "AH"}},
      {"@-", {E, none, kPlain, "AH"}},
      {"@5", {E, none, kPlain, "AH"}},
      {"a#", {E, none, kPlain, "AH"}},
      {"I", {ih, none, kPlain, "IH"}},
      {"I#", {ih, none, kPlain, "IH"}},
      {"I2", {ih, none, kPlain, "IH"}},
      {"i", {ih, none, kPlain, "IY"}},
      {"i:", {ih, none, kPlain, "IY"}},
      {"j", {ih, none, kPlain, "Y"}},
      {";", {ih, none, kPlain, ""}},  // the glide espeak-ng inserts after i: before a vowel ("reanimate")
      {"O:", {oh, none, kPlain, "AO"}},
      {"O", {oh, none, kPlain, "AO"}},
      {"O2", {oh, none, kPlain, "AO"}},
      {"o", {oh, none, kPlain, "OW"}},
      {"U", {ou, none, kPlain, "UH"}},
      {"u:", {ou, none, kPlain, "UW"}},
      {"u", {ou, none, kPlain, "UW"}},
      {"w", {ou, none, kPlain, "W"}},
      {"h", {none, none, kTakesNext, "HH"}},
      // diphthongs: two targets
      {"aU", {aa, ou, kPlain, "AW"}},
      {"aI", {aa, ih, kPlain, "AY"}},
      {"eI", {E, ih, kPlain, "EY"}},
      {"oU", {oh, ou, kPlain, "OW"}},
      {"OI", {oh, ih, kPlain, "OY"}},
      {"aI@", {aa, ih, kPlain, "AY ER"}},
      {"aI3", {aa, RR, kPlain, "AY ER"}},
      {"aU@", {aa, ou, kPlain, "AW ER"}},
      // vowels with r: the vowel, then r
      {"A@", {aa, RR, kPlain, "AA R"}},
      {"e@", {E, RR, kPlain, "EH R"}},
      {"i@", {ih, RR, kPlain, "IH R"}},
      {"i@3", {ih, RR, kPlain, "IH R"}},
      {"U@", {ou, RR, kPlain, "UH R"}},
      {"O@", {oh, RR, kPlain, "AO R"}},
      {"o@", {oh, RR, kPlain, "AO R"}},
  };
  return t;
}

// ARPAbet: CMUdict's 39 phones, TIMIT's extra symbols, aligners' silence labels (upper case, no stress).
const std::map<std::string, Entry>& ArpabetTable() {
  static const std::map<std::string, Entry> t = {
      {"SIL", {sil, none, kSilence}},
      {"SP", {sil, none, kSilence}},
      {"SPN", {sil, none, kSilence}},
      {"<SIL>", {sil, none, kSilence}},
      {"H#", {sil, none, kSilence}},
      {"PAU", {sil, none, kSilence}},
      {"P", {PP, none, kPlosive}},
      {"B", {PP, none, kPlosive}},
      {"M", {PP, none, kNasalClosure}},
      {"EM", {PP, none, kNasalClosure}},
      {"F", {FF}},
      {"V", {FF}},
      {"TH", {TH}},
      {"DH", {TH}},
      {"T", {DD, none, kPlosive}},
      {"D", {DD, none, kPlosive}},
      {"DX", {DD}},
      {"Q", {DD}},
      {"K", {kk, none, kPlosive}},
      {"G", {kk, none, kPlosive}},
      {"NG", {kk}},
      {"ENG", {kk}},
      {"CH", {CH}},
      {"JH", {CH}},
      {"SH", {CH}},
      {"ZH", {CH}},
      {"S", {SS}},
      {"Z", {SS}},
      {"N", {nn}},
      {"EN", {nn}},
      {"NX", {nn}},
      {"L", {nn}},
      {"EL", {nn}},
      {"R", {RR}},
      {"ER", {RR}},
      {"AXR", {RR}},
      {"AA", {aa}},
      {"AE", {aa}},
      {"AH", {aa}},
      {"AX", {E}},
      {"EH", {E}},
      {"IH", {ih}},
      {"IX", {ih}},
      {"IY", {ih}},
      {"Y", {ih}},
      {"AO", {oh}},
      {"UH", {ou}},
      {"UW", {ou}},
      {"UX", {ou}},
      {"W", {ou}},
      {"HH", {none, none, kTakesNext}},
      {"HV", {none, none, kTakesNext}},
      {"AW", {aa, ou}},
      {"AY", {aa, ih}},
      {"EY", {E, ih}},
      {"OW", {oh, ou}},
      {"OY", {oh, ih}},
  };
  return t;
}

// IPA sounds (after removing length, stress, syllabicity and tie marks), consonants and vowels.
const std::map<std::string, Entry>& IpaTable() {
  static const std::map<std::string, Entry> t = {
      {"p", {PP, none, kPlosive}},
      {"b", {PP, none, kPlosive}},
      {"m", {PP, none, kNasalClosure}},
      {"ɱ", {FF}},
      {"f", {FF}},
      {"v", {FF}},
      {"θ", {TH}},
      {"ð", {TH}},
      {"t", {DD, none, kPlosive}},
      {"d", {DD, none, kPlosive}},
      {"ɾ", {DD}},
      {"ʔ", {DD}},
      {"k", {kk, none, kPlosive}},
      {"g", {kk, none, kPlosive}},
      {"ɡ", {kk, none, kPlosive}},
      {"ŋ", {kk}},
      {"x", {kk}},
      {"ɣ", {kk}},
      {"tʃ", {CH}},
      {"dʒ", {CH}},
      {"ʧ", {CH}},
      {"ʤ", {CH}},
      {"ʃ", {CH}},
      {"ʒ", {CH}},
      {"s", {SS}},
      {"z", {SS}},
      {"n", {nn}},
      {"ɲ", {nn}},
      {"l", {nn}},
      {"ɫ", {nn}},
      {"ɬ", {nn}},
      {"r", {RR}},
      {"ɹ", {RR}},
      {"ɻ", {RR}},
      {"ʁ", {RR}},
      {"ɚ", {RR}},
      {"ɝ", {RR}},
      {"ɜ", {RR}},
      {"a", {aa}},
      {"ɑ", {aa}},
      {"æ", {aa}},
      {"ʌ", {aa}},
      {"ɒ", {aa}},
      {"ɐ", {E}},
      {"e", {E}},
      {"ɛ", {E}},
      {"ə", {E}},
      {"ɪ", {ih}},
      {"i", {ih}},
      {"ᵻ", {ih}},
      {"ɨ", {ih}},
      {"y", {ih}},
      {"j", {ih}},
      {"ɔ", {oh}},
      {"o", {oh}},
      {"ʊ", {ou}},
      {"u", {ou}},
      {"ʉ", {ou}},
      {"ɯ", {ou}},
      {"w", {ou}},
      {"h", {none, none, kTakesNext}},
      {"ɦ", {none, none, kTakesNext}},
  };
  return t;
}

// Marks that do not change the mouth shape: length, stress, syllabicity, non-syllabic, tie bars, linking,
// aspiration, labialisation, palatalisation, nasalisation, velarisation.
const std::vector<std::string>& IpaMarks() {
  static const std::vector<std::string> marks = {"ː", "ˑ", "ˈ", "ˌ",      "\u0329", "\u032F", "\u0361", "\u035C", "‿",
                                                 "ʰ", "ʷ", "ʲ", "\u0303", "ˠ",      "'",      ",",      ".",      ":"};
  return marks;
}

bool IsIpaSilence(const std::string& s) { return s == "_" || s == "sil" || s == "sp" || s == "spn" || s == "<sil>"; }

// The IPA label as table sounds, longest match first; false when a part is unknown.
bool SplitIpa(const std::string& label, std::vector<const Entry*>* sounds) {
  std::string s = label;
  for (const std::string& mark : IpaMarks()) {
    for (std::size_t at = s.find(mark); at != std::string::npos; at = s.find(mark)) s.erase(at, mark.size());
  }
  if (s.empty()) return false;
  const auto& t = IpaTable();
  std::size_t i = 0;
  while (i < s.size()) {
    const Entry* found = nullptr;
    std::size_t length = 0;
    for (std::size_t n = std::min<std::size_t>(6, s.size() - i); n > 0; --n) {
      const auto it = t.find(s.substr(i, n));
      if (it != t.end()) {
        found = &it->second;
        length = n;
        break;
      }
    }
    if (!found) return false;
    sounds->push_back(found);
    i += length;
  }
  return true;
}

bool ArpabetLooking(const std::string& s) {
  return std::all_of(s.begin(), s.end(), [](char c) { return (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9'); });
}

std::string SetTitle(PhonemeSet set) {
  switch (set) {
    case PhonemeSet::kEspeak:
      return "an espeak-ng en-us mnemonic";
    case PhonemeSet::kArpabet:
      return "an ARPAbet phone";
    case PhonemeSet::kIpa:
      return "an IPA sound of English";
    default:
      return "a phoneme";
  }
}

bool Lookup(const std::string& phoneme, PhonemeSet set, PhonemeVisemes* out) {
  switch (set) {
    case PhonemeSet::kEspeak: {
      if (!phoneme.empty() && phoneme[0] == '_') {  // every pause: "_", "_:", "_!", "_|", "_^_"
        if (out) *out = ToVisemes({sil, none, kSilence});
        return true;
      }
      const auto it = EspeakTable().find(phoneme);
      if (it == EspeakTable().end()) return false;
      if (out) *out = ToVisemes(it->second);
      return true;
    }
    case PhonemeSet::kArpabet: {
      const auto it = ArpabetTable().find(NormalizeArpabet(phoneme));
      if (it == ArpabetTable().end()) return false;
      if (out) *out = ToVisemes(it->second);
      return true;
    }
    case PhonemeSet::kIpa: {
      if (IsIpaSilence(phoneme)) {
        if (out) *out = ToVisemes({sil, none, kSilence});
        return true;
      }
      std::vector<const Entry*> sounds;
      if (!SplitIpa(phoneme, &sounds)) return false;
      if (out) {
        if (sounds.size() == 1) {
          *out = ToVisemes(*sounds.front());
        } else {
          // Several sounds in one label: the mouth goes from the first to the last ("aɪ", "ɑːɹ").
          const Entry* first = sounds.front();
          const Entry* last = sounds.back();
          const int a = first->kind == kTakesNext ? last->first : first->first;
          *out = ToVisemes({a, last->first == a ? none : last->first, kPlain});
        }
      }
      return true;
    }
    default:
      return false;
  }
}

}  // namespace

const std::string& VisemeName(int viseme_id) {
  if (viseme_id < 0 || viseme_id >= kNumVisemes) {
    throw OptionsError("viseme id " + std::to_string(viseme_id) + ": must be in [0, " +
                       std::to_string(kNumVisemes - 1) + "]");
  }
  return kVisemeNames[static_cast<std::size_t>(viseme_id)];
}

int VisemeId(const std::string& name) {
  const auto it = std::find(kVisemeNames.begin(), kVisemeNames.end(), name);
  return it == kVisemeNames.end() ? -1 : static_cast<int>(it - kVisemeNames.begin());
}

std::string PhonemeSetName(PhonemeSet set) {
  switch (set) {
    case PhonemeSet::kAuto:
      return "auto";
    case PhonemeSet::kEspeak:
      return "espeak";
    case PhonemeSet::kArpabet:
      return "arpabet";
    case PhonemeSet::kIpa:
      return "ipa";
  }
  return "?";
}

PhonemeSet ParsePhonemeSet(const std::string& name) {
  for (PhonemeSet s : {PhonemeSet::kAuto, PhonemeSet::kEspeak, PhonemeSet::kArpabet, PhonemeSet::kIpa}) {
    if (name == PhonemeSetName(s)) return s;
  }
  throw OptionsError("phoneme set \"" + name + "\": must be auto, espeak, arpabet or ipa");
}

std::string NormalizeArpabet(const std::string& phoneme) {
  std::string s;
  for (const char c : phoneme) s += static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  while (s.size() > 1 && s.back() >= '0' && s.back() <= '9') s.pop_back();  // stress 0, 1, 2
  return s;
}

bool KnowsPhoneme(const std::string& phoneme, PhonemeSet set) { return Lookup(phoneme, set, nullptr); }

PhonemeVisemes ClassifyPhoneme(const std::string& phoneme, PhonemeSet set) {
  if (set == PhonemeSet::kAuto) throw OptionsError("ClassifyPhoneme: give a phoneme set, not auto");
  PhonemeVisemes v;
  if (!Lookup(phoneme, set, &v)) {
    throw OptionsError("phoneme \"" + phoneme + "\": not " + SetTitle(set) + " (phoneme set " + PhonemeSetName(set) +
                       ")");
  }
  return v;
}

PhonemeSet DetectPhonemeSet(const std::vector<TimedPhoneme>& phonemes) {
  const std::array<PhonemeSet, 3> order = {PhonemeSet::kEspeak, PhonemeSet::kArpabet, PhonemeSet::kIpa};
  std::array<std::size_t, 3> known{};
  bool all_upper = true;
  for (const TimedPhoneme& p : phonemes) {
    for (std::size_t s = 0; s < order.size(); ++s) known[s] += KnowsPhoneme(p.phoneme, order[s]);
    all_upper = all_upper && ArpabetLooking(p.phoneme);
  }
  const std::size_t n = phonemes.size();
  if (known[1] == n && all_upper) return PhonemeSet::kArpabet;
  for (std::size_t s = 0; s < order.size(); ++s) {
    if (known[s] == n) return order[s];
  }
  const std::size_t best = static_cast<std::size_t>(std::max_element(known.begin(), known.end()) - known.begin());
  for (const TimedPhoneme& p : phonemes) {
    if (!KnowsPhoneme(p.phoneme, order[best])) {
      std::ostringstream message;
      message << "phoneme \"" << p.phoneme << "\" at " << p.start_ms << " ms: not " << SetTitle(order[best])
              << " (the set most labels are in; no set knows them all)";
      throw OptionsError(message.str());
    }
  }
  return order[best];  // not reached
}

std::vector<std::string> EspeakToArpabet(const std::string& mnemonic) {
  if (!mnemonic.empty() && mnemonic[0] == '_') return {};
  const auto it = EspeakTable().find(mnemonic);
  if (it == EspeakTable().end()) {
    throw OptionsError("phoneme \"" + mnemonic + "\": not " + SetTitle(PhonemeSet::kEspeak));
  }
  std::vector<std::string> out;
  std::istringstream in(it->second.arpabet);
  for (std::string p; in >> p;) out.push_back(p);
  return out;
}

}  // namespace mm
