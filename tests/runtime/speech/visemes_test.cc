// Phonemes to viseme keys: the 15-viseme table in each phoneme set, the timing rules (plosive lead, m at its
// start, two targets for diphthongs, h shaped like what follows, pauses), set detection, a TextGrid from an
// aligner, the writers, and unknown phonemes.
#include "runtime/speech/visemes.h"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "formats/error.h"
#include "formats/options.h"
#include "runtime/speech/text_to_speech.h"

namespace mm {
namespace {

std::vector<TimedPhoneme> Sequence(const std::vector<std::pair<std::string, double>>& labels_and_ms) {
  std::vector<TimedPhoneme> out;
  double t = 0;
  for (const auto& [label, duration_ms] : labels_and_ms) {
    out.push_back({t, t + duration_ms, label});
    t += duration_ms;
  }
  return out;
}

std::vector<std::string> Names(const std::vector<VisemeKey>& keys) {
  std::vector<std::string> out;
  out.reserve(keys.size());
  for (const VisemeKey& k : keys) out.push_back(VisemeName(k.viseme));
  return out;
}

TEST(Visemes, TheFifteenNames) {
  const std::vector<std::string> names = {"sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS",
                                          "nn",  "RR", "aa", "E",  "ih", "oh", "ou"};
  ASSERT_EQ(kNumVisemes, 15);
  for (int i = 0; i < kNumVisemes; ++i) {
    EXPECT_EQ(VisemeName(i), names[static_cast<std::size_t>(i)]);
    EXPECT_EQ(VisemeId(names[static_cast<std::size_t>(i)]), i);
  }
  EXPECT_EQ(VisemeId("pp"), -1);
  EXPECT_THROW(VisemeName(15), OptionsError);
}

TEST(Visemes, TheTableInEachSet) {
  // One row of the table per viseme, in espeak-ng, ARPAbet (stress digits, any case) and IPA.
  struct Row {
    const char* viseme;
    std::vector<std::string> espeak, arpabet, ipa;
  };
  const Row rows[] = {
      {"sil", {"_", "_:", "_!"}, {"SIL", "sil", "sp"}, {"_"}},
      {"PP", {"p", "b", "m"}, {"P", "b", "M"}, {"p", "b", "m"}},
      {"FF", {"f", "v"}, {"F", "V"}, {"f", "v"}},
      {"TH", {"T", "D"}, {"TH", "dh"}, {"θ", "ð"}},
      {"DD", {"t", "d", "t#", "d#", "?"}, {"T", "D"}, {"t", "d", "ɾ"}},
      {"kk", {"k", "g", "N", "x"}, {"K", "G", "NG"}, {"k", "ɡ", "ŋ"}},
      {"CH", {"tS", "dZ", "S", "Z"}, {"CH", "JH", "SH", "ZH"}, {"tʃ", "dʒ", "ʃ", "ʒ"}},
      {"SS", {"s", "z"}, {"S", "Z"}, {"s", "z"}},
      {"nn", {"n", "l"}, {"N", "L"}, {"n", "l"}},
      {"RR", {"r", "3", "3:"}, {"R", "ER0", "er1"}, {"ɹ", "ɚ", "ɜː"}},
      {"aa", {"a", "aa", "A:", "V"}, {"AA1", "AE2", "AH0"}, {"æ", "ɑː", "ʌ"}},
      {"E", {"E", "@", "@2", "a#"}, {"EH1"}, {"ɛ", "ə"}},
      {"ih", {"I", "i", "i:", "j"}, {"IH0", "IY1", "Y"}, {"ɪ", "iː", "j"}},
      {"oh", {"O:"}, {"AO1"}, {"ɔː"}},
      {"ou", {"U", "u:", "w"}, {"UH1", "UW0", "W"}, {"ʊ", "uː", "w"}},
  };
  for (const Row& r : rows) {
    const int id = VisemeId(r.viseme);
    for (const auto& [set, labels] : {std::pair{PhonemeSet::kEspeak, r.espeak},
                                      std::pair{PhonemeSet::kArpabet, r.arpabet}, std::pair{PhonemeSet::kIpa, r.ipa}}) {
      for (const std::string& label : labels) {
        const PhonemeVisemes v = ClassifyPhoneme(label, set);
        ASSERT_EQ(v.targets.size(), 1u) << label;
        EXPECT_EQ(v.targets[0], id) << PhonemeSetName(set) << " " << label << " should be " << r.viseme;
      }
    }
  }
  // Diphthongs: two targets.
  for (const auto& [set, label, first, second] :
       {std::tuple{PhonemeSet::kEspeak, "aU", "aa", "ou"}, std::tuple{PhonemeSet::kEspeak, "aI", "aa", "ih"},
        std::tuple{PhonemeSet::kEspeak, "eI", "E", "ih"}, std::tuple{PhonemeSet::kEspeak, "oU", "oh", "ou"},
        std::tuple{PhonemeSet::kEspeak, "OI", "oh", "ih"}, std::tuple{PhonemeSet::kArpabet, "AW1", "aa", "ou"},
        std::tuple{PhonemeSet::kArpabet, "ay", "aa", "ih"}, std::tuple{PhonemeSet::kArpabet, "EY0", "E", "ih"},
        std::tuple{PhonemeSet::kArpabet, "OW", "oh", "ou"}, std::tuple{PhonemeSet::kArpabet, "OY2", "oh", "ih"},
        std::tuple{PhonemeSet::kIpa, "aɪ", "aa", "ih"}, std::tuple{PhonemeSet::kIpa, "oʊ", "oh", "ou"},
        std::tuple{PhonemeSet::kIpa, "ˈeɪ", "E", "ih"}}) {
    const PhonemeVisemes v = ClassifyPhoneme(label, set);
    ASSERT_EQ(v.targets.size(), 2u) << label;
    EXPECT_EQ(VisemeName(v.targets[0]), first) << label;
    EXPECT_EQ(VisemeName(v.targets[1]), second) << label;
  }
  EXPECT_TRUE(ClassifyPhoneme("h", PhonemeSet::kEspeak).takes_next);
  EXPECT_TRUE(ClassifyPhoneme("HH", PhonemeSet::kArpabet).takes_next);
  EXPECT_TRUE(ClassifyPhoneme("p", PhonemeSet::kEspeak).plosive);
  EXPECT_TRUE(ClassifyPhoneme("m", PhonemeSet::kEspeak).bilabial_nasal);
  EXPECT_FALSE(ClassifyPhoneme("m", PhonemeSet::kEspeak).plosive);
}

TEST(Visemes, EveryPhonemeEspeakSpeaksIsKnown) {
  // A text with every English sound: espeak-ng's en-us mnemonics must all map (to visemes and to ARPAbet).
  const SynthesizedSpeech s = SynthesizeText(
      "Zebras yawn while thousands of hours pass. Oh, the choir's genre: a quiz about the rhythm of sixth-grade "
      "pure ferry journeys, bathing thighs, singers, loch, uh-oh! Reanimating faces in images and video; their "
      "hair is poor, our fire is here, the mouth of the boy and the oil of the sure tour, little button, "
      "mathematics, measure, vision, judge, church, thing, think, water, butter, bottle.");
  for (const TimedPhoneme& p : s.phonemes) {
    EXPECT_TRUE(KnowsPhoneme(p.phoneme, PhonemeSet::kEspeak)) << p.phoneme;
    EXPECT_NO_THROW(EspeakToArpabet(p.phoneme)) << p.phoneme;
  }
  EXPECT_EQ(DetectPhonemeSet(s.phonemes), PhonemeSet::kEspeak);
  EXPECT_EQ(EspeakToArpabet("A@"), (std::vector<std::string>{"AA", "R"}));
  EXPECT_EQ(EspeakToArpabet("oU"), (std::vector<std::string>{"OW"}));
  EXPECT_TRUE(EspeakToArpabet("_:").empty());
}

TEST(Visemes, BilabialsCloseEarlyForPlosivesAndAtTheStartForM) {
  // "a p a b a m a", 100 ms each.
  const auto phonemes = Sequence({{"a", 100}, {"p", 100}, {"a", 100}, {"b", 100}, {"a", 100}, {"m", 100}, {"a", 100}});
  const std::vector<VisemeKey> keys = PhonemesToVisemes(phonemes);
  ASSERT_EQ(keys.size(), 7u);
  EXPECT_EQ(Names(keys), (std::vector<std::string>{"aa", "PP", "aa", "PP", "aa", "PP", "aa"}));
  EXPECT_DOUBLE_EQ(keys[1].key_ms, 100 - 40);  // p: 40 ms before its (burst) time stamp
  EXPECT_DOUBLE_EQ(keys[3].key_ms, 300 - 40);  // b
  EXPECT_DOUBLE_EQ(keys[5].key_ms, 500);       // m: at its start
  EXPECT_DOUBLE_EQ(keys[0].key_ms, 50);        // vowels at their centre
  EXPECT_EQ(keys[1].phoneme, "p");
  EXPECT_EQ(keys[1].start_ms, 100);
  EXPECT_EQ(keys[1].end_ms, 200);
  // The same in ARPAbet with stress digits; the lead is an option.
  VisemeOptions o;
  o.stop_lead_ms = 25;
  const auto arpabet = PhonemesToVisemes(
      Sequence({{"AA1", 100}, {"P", 100}, {"AA0", 100}, {"B", 100}, {"AA1", 100}, {"M", 100}, {"AA0", 100}}), o);
  EXPECT_EQ(Names(arpabet), Names(keys));
  EXPECT_DOUBLE_EQ(arpabet[1].key_ms, 75);
  EXPECT_DOUBLE_EQ(arpabet[5].key_ms, 500);
  // A lead that would pass the previous key: halfway between it and the plosive's start.
  const auto short_vowel = PhonemesToVisemes(Sequence({{"a", 40}, {"p", 100}}));
  EXPECT_DOUBLE_EQ(short_vowel[0].key_ms, 20);
  EXPECT_DOUBLE_EQ(short_vowel[1].key_ms, 30);
  const auto at_start = PhonemesToVisemes(Sequence({{"p", 100}, {"a", 100}}));
  EXPECT_DOUBLE_EQ(at_start[0].key_ms, 0);  // never before the utterance
}

TEST(Visemes, DiphthongsGiveTwoKeysAndHTakesTheNext) {
  // "h aI" (espeak-ng: "hi"), then "h oU", and h before a pause.
  const auto keys =
      PhonemesToVisemes(Sequence({{"h", 60}, {"aI", 200}, {"h", 40}, {"oU", 100}, {"h", 20}, {"_", 100}}));
  EXPECT_EQ(Names(keys), (std::vector<std::string>{"aa", "aa", "ih", "oh", "oh", "ou", "sil", "sil"}));
  EXPECT_DOUBLE_EQ(keys[0].key_ms, 30);               // h at its centre, shaped as the diphthong's first target
  EXPECT_DOUBLE_EQ(keys[1].key_ms, 60 + 0.25 * 200);  // first target at 25 %
  EXPECT_DOUBLE_EQ(keys[2].key_ms, 60 + 0.6 * 200);   // second at 60 %
  EXPECT_EQ(keys[1].phoneme, "aI");
  EXPECT_DOUBLE_EQ(keys[6].key_ms, 410);  // h before a pause: silent
  VisemeOptions o;
  o.diphthong_second_target = 0.8;
  EXPECT_DOUBLE_EQ(PhonemesToVisemes(Sequence({{"AY1", 100}}), o)[1].key_ms, 80);
  o.diphthong_second_target = 0.2;  // before the first
  EXPECT_NE(OptionsProblem(o).find("VisemeOptions.diphthong_second_target = 0.2"), std::string::npos);
}

TEST(Visemes, PausesHoldTheMouthClosed) {
  const auto keys = PhonemesToVisemes(Sequence({{"a", 100}, {"_:", 500}, {"_", 0}, {"a", 100}, {"_", 80}}));
  EXPECT_EQ(Names(keys), (std::vector<std::string>{"aa", "sil", "sil", "aa", "sil"}));
  EXPECT_DOUBLE_EQ(keys[1].key_ms, 100 + 60);  // closed 60 ms into a long pause
  EXPECT_DOUBLE_EQ(keys[2].key_ms, 600 - 60);  // and until 60 ms before its end
  EXPECT_DOUBLE_EQ(keys[4].key_ms, 740);       // a short pause: one key at its centre
}

TEST(Visemes, SpeechOfEspeakGivesOrderedKeys) {
  const SynthesizedSpeech s = SynthesizeText("Hello world, this is a test.");
  const auto keys = PhonemesToVisemes(s.phonemes);
  ASSERT_GT(keys.size(), 15u);
  for (std::size_t i = 1; i < keys.size(); ++i) EXPECT_GE(keys[i].key_ms, keys[i - 1].key_ms) << i;
  // "Hello": h takes the schwa's E, then E, nn, and the diphthong oU as oh, ou.
  const std::vector<std::string> names = Names(keys);
  EXPECT_EQ(std::vector<std::string>(names.begin(), names.begin() + 5),
            (std::vector<std::string>{"E", "E", "nn", "oh", "ou"}));
}

TEST(Visemes, TextGridFromAnAlignerMaps) {
  const std::vector<TimedPhoneme> phonemes =
      ReadPhonemes(std::string(MM_SOURCE_ROOT) + "/data-samples/phonemes/hello.TextGrid");
  EXPECT_EQ(DetectPhonemeSet(phonemes), PhonemeSet::kEspeak);
  const auto keys = PhonemesToVisemes(phonemes);
  // h@loU w3:ld _: _ DIs Iz a# tEst _:
  EXPECT_EQ(Names(keys),
            (std::vector<std::string>{"E",  "E",  "nn", "oh", "ou", "ou", "RR", "nn", "DD", "sil", "sil", "sil",
                                      "TH", "ih", "SS", "ih", "SS", "E",  "DD", "E",  "SS", "DD",  "sil"}));
  // The t of "test" (1304 ms): 40 ms early; the d of "world" (700 ms) would pass the l's key (688): halfway.
  EXPECT_DOUBLE_EQ(keys[18].key_ms, 1264);
  EXPECT_DOUBLE_EQ(keys[8].key_ms, 688 + (700 - 688) / 2.0);
}

TEST(Visemes, SetDetectionAndUnknownPhonemes) {
  EXPECT_EQ(DetectPhonemeSet(Sequence({{"HH", 1}, {"AH0", 1}, {"L", 1}, {"OW1", 1}})), PhonemeSet::kArpabet);
  EXPECT_EQ(DetectPhonemeSet(Sequence({{"hh", 1}, {"ah", 1}, {"l", 1}, {"ow", 1}})), PhonemeSet::kArpabet);
  EXPECT_EQ(DetectPhonemeSet(Sequence({{"h", 1}, {"@", 1}, {"l", 1}, {"oU", 1}})), PhonemeSet::kEspeak);
  EXPECT_EQ(DetectPhonemeSet(Sequence({{"h", 1}, {"ə", 1}, {"l", 1}, {"oʊ", 1}})), PhonemeSet::kIpa);
  // "T" is espeak-ng's theta but ARPAbet's t: all upper case reads as ARPAbet.
  EXPECT_EQ(DetectPhonemeSet(Sequence({{"T", 1}, {"S", 1}})), PhonemeSet::kArpabet);
  EXPECT_EQ(Names(PhonemesToVisemes(Sequence({{"T", 100}, {"S", 100}}))), (std::vector<std::string>{"DD", "SS"}));
  VisemeOptions espeak;
  espeak.phoneme_set = PhonemeSet::kEspeak;
  EXPECT_EQ(Names(PhonemesToVisemes(Sequence({{"T", 100}, {"S", 100}}), espeak)),
            (std::vector<std::string>{"TH", "CH"}));
  try {
    PhonemesToVisemes(Sequence({{"h", 100}, {"@", 100}, {"Q!", 100}, {"oU", 100}}));
    ADD_FAILURE() << "no error";
  } catch (const OptionsError& e) {
    EXPECT_EQ(std::string(e.what()),
              "phoneme \"Q!\" at 200 ms: not an espeak-ng en-us mnemonic (the set most labels are in; no set knows "
              "them all)");
  }
  EXPECT_THROW(ClassifyPhoneme("XX", PhonemeSet::kArpabet), OptionsError);
  EXPECT_EQ(ParsePhonemeSet("ipa"), PhonemeSet::kIpa);
  EXPECT_THROW(ParsePhonemeSet("sampa"), OptionsError);
  EXPECT_TRUE(PhonemesToVisemes({}).empty());
  // Overlapping phonemes are not a sequence.
  EXPECT_THROW(PhonemesToVisemes({{0, 100, "a"}, {50, 150, "p"}}), FormatError);
}

TEST(Visemes, TsvAndJsonWriters) {
  const auto keys = PhonemesToVisemes(Sequence({{"a", 100}, {"p", 100.5}}));
  const std::string dir = std::string(MM_BINARY_DIR) + "/test-scratch";
  std::filesystem::create_directories(dir);
  const std::string tsv = dir + "/visemes-test.tsv", json = dir + "/visemes-test.json";
  WriteVisemesTsv(keys, tsv);
  std::ifstream in(tsv);
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_EQ(ss.str(), "key_ms\tstart_ms\tend_ms\tviseme\tphoneme\n50\t0\t100\taa\ta\n60\t100\t200.5\tPP\tp\n");
  WriteVisemesJson(keys, json);
  std::ifstream jin(json);
  const nlohmann::json j = nlohmann::json::parse(jin);
  EXPECT_EQ(j["format"], "mm-visemes");
  EXPECT_EQ(j["visemes"].size(), 15u);
  EXPECT_EQ(j["keys"][1]["viseme"], "PP");
  EXPECT_EQ(j["keys"][1]["viseme_id"], 1);
  EXPECT_EQ(j["keys"][1]["end_ms"], 200.5);
  EXPECT_EQ(j["keys"][1]["phoneme"], "p");
}

}  // namespace
}  // namespace mm
