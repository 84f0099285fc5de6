#include "runtime/speech/visemes.h"

#include <algorithm>
#include <charconv>
#include <limits>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/options.h"

namespace mm {

namespace {

std::string Number(double v) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, v);
  return std::string(buffer, result.ptr);
}

}  // namespace

void VisemeOptions::Check() const {
  const OptionChecker check("VisemeOptions");
  check.Require(stop_lead_ms >= 0 && stop_lead_ms <= 200, "stop_lead_ms", stop_lead_ms, "must be in [0, 200] ms");
  check.Require(diphthong_first_target >= 0 && diphthong_first_target <= 1, "diphthong_first_target",
                diphthong_first_target, "must be in [0, 1]");
  check.Require(diphthong_second_target > diphthong_first_target && diphthong_second_target <= 1,
                "diphthong_second_target", diphthong_second_target,
                "must be in (diphthong_first_target, 1] = (" + Number(diphthong_first_target) + ", 1]");
  check.Require(silence_ramp_ms >= 0 && silence_ramp_ms <= 10000, "silence_ramp_ms", silence_ramp_ms,
                "must be in [0, 10000] ms");
}

std::vector<VisemeKey> PhonemesToVisemes(const std::vector<TimedPhoneme>& phonemes, const VisemeOptions& options) {
  options.Check();
  if (phonemes.empty()) return {};
  ValidatePhonemes(phonemes, "(memory)");
  const PhonemeSet set = options.phoneme_set == PhonemeSet::kAuto ? DetectPhonemeSet(phonemes) : options.phoneme_set;
  std::vector<PhonemeVisemes> classes;
  classes.reserve(phonemes.size());
  for (const TimedPhoneme& p : phonemes) classes.push_back(ClassifyPhoneme(p.phoneme, set));

  std::vector<VisemeKey> keys;
  double previous_key_ms = 0;  // keys never go before the utterance's start either
  auto add = [&](const TimedPhoneme& p, double key_ms, int viseme) {
    keys.push_back({std::max(key_ms, previous_key_ms), p.start_ms, p.end_ms, viseme, p.phoneme});
    previous_key_ms = keys.back().key_ms;
  };
  for (std::size_t i = 0; i < phonemes.size(); ++i) {
    const TimedPhoneme& p = phonemes[i];
    const PhonemeVisemes& c = classes[i];
    const double duration_ms = p.end_ms - p.start_ms;
    const double centre_ms = p.start_ms + duration_ms / 2;
    if (c.silence) {
      if (duration_ms <= 0) continue;  // espeak-ng's zero-length word joins: no pause at all
      if (duration_ms > 2 * options.silence_ramp_ms) {
        add(p, p.start_ms + options.silence_ramp_ms, 0);
        add(p, p.end_ms - options.silence_ramp_ms, 0);
      } else {
        add(p, centre_ms, 0);
      }
    } else if (c.takes_next) {
      int viseme = 0;  // silence when nothing follows
      for (std::size_t j = i + 1; j < phonemes.size(); ++j) {
        if (classes[j].takes_next) continue;
        viseme = classes[j].targets.front();
        break;
      }
      add(p, centre_ms, viseme);
    } else if (c.targets.size() == 2) {
      add(p, p.start_ms + options.diphthong_first_target * duration_ms, c.targets[0]);
      add(p, p.start_ms + options.diphthong_second_target * duration_ms, c.targets[1]);
    } else if (c.plosive || c.bilabial_nasal) {
      double key_ms = c.plosive ? p.start_ms - options.stop_lead_ms : p.start_ms;
      // The lead must not pass the previous key: then halfway between it and the start.
      if (key_ms < previous_key_ms) key_ms = previous_key_ms + std::max(0.0, p.start_ms - previous_key_ms) / 2;
      add(p, key_ms, c.targets.front());
    } else {
      add(p, centre_ms, c.targets.front());
    }
  }
  return keys;
}

void WriteVisemesTsv(const std::vector<VisemeKey>& keys, const std::string& path) {
  std::string text = "key_ms\tstart_ms\tend_ms\tviseme\tphoneme\n";
  for (const VisemeKey& k : keys) {
    text += Number(k.key_ms) + "\t" + Number(k.start_ms) + "\t" + Number(k.end_ms) + "\t" + VisemeName(k.viseme) +
            "\t" + k.phoneme + "\n";
  }
  WriteFileAtomically(path, text);
}

nlohmann::json VisemesToJson(const std::vector<VisemeKey>& keys) {
  nlohmann::json j;
  j["format"] = "mm-visemes";
  j["version"] = "1.0";
  j["visemes"] = nlohmann::json::array();
  for (int v = 0; v < kNumVisemes; ++v) j["visemes"].push_back(VisemeName(v));
  j["keys"] = nlohmann::json::array();
  for (const VisemeKey& k : keys) {
    j["keys"].push_back({{"key_ms", k.key_ms},
                         {"start_ms", k.start_ms},
                         {"end_ms", k.end_ms},
                         {"viseme", VisemeName(k.viseme)},
                         {"viseme_id", k.viseme},
                         {"phoneme", k.phoneme}});
  }
  return j;
}

void WriteVisemesJson(const std::vector<VisemeKey>& keys, const std::string& path) {
  WriteFileAtomically(path, VisemesToJson(keys).dump(2) + "\n");
}

}  // namespace mm
