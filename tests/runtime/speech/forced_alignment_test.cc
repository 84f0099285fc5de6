// Forced alignment (pocketsphinx) against known truth: espeak-ng's audio comes with espeak-ng's own phoneme
// times, so aligning it to its text must find those times again (seed paper section 4.2 drives the mouth
// from such an alignment). Also: wrong transcripts, unknown words, bad audio.
#include "runtime/speech/forced_alignment.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>

#include "formats/error.h"
#include "formats/options.h"
#include "runtime/speech/phoneme_sets.h"
#include "runtime/speech/text_to_speech.h"

namespace mm {
namespace {

struct Labelled {
  std::string arpabet;
  double start_ms;
  std::string espeak;  // the mnemonic it came from (reference side)
};

// espeak-ng's phonemes as ARPAbet with espeak-ng's start times (a two-phone mnemonic: its first phone only
// has a reference time, the second is skipped); pauses dropped.
std::vector<Labelled> Reference(const std::vector<TimedPhoneme>& espeak) {
  std::vector<Labelled> out;
  for (const TimedPhoneme& p : espeak) {
    const std::vector<std::string> a = EspeakToArpabet(p.phoneme);
    if (!a.empty()) out.push_back({a.front(), p.start_ms, p.phoneme});
  }
  return out;
}

std::vector<Labelled> Aligned(const std::vector<TimedPhoneme>& phones) {
  std::vector<Labelled> out;
  for (const TimedPhoneme& p : phones) {
    if (p.phoneme != "SIL") out.push_back({p.phoneme, p.start_ms, ""});
  }
  return out;
}

// The longest common subsequence of the two label sequences: the pairs of phones that are the same sound.
std::vector<std::pair<std::size_t, std::size_t>> Match(const std::vector<Labelled>& a, const std::vector<Labelled>& b) {
  std::vector<std::vector<int>> l(a.size() + 1, std::vector<int>(b.size() + 1, 0));
  for (std::size_t i = a.size(); i-- > 0;) {
    for (std::size_t j = b.size(); j-- > 0;) {
      l[i][j] = a[i].arpabet == b[j].arpabet ? l[i + 1][j + 1] + 1 : std::max(l[i + 1][j], l[i][j + 1]);
    }
  }
  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  for (std::size_t i = 0, j = 0; i < a.size() && j < b.size();) {
    if (a[i].arpabet == b[j].arpabet) {
      pairs.emplace_back(i++, j++);
    } else if (l[i + 1][j] >= l[i][j + 1]) {
      ++i;
    } else {
      ++j;
    }
  }
  return pairs;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : (v[v.size() / 2 - 1] + v[v.size() / 2]) / 2;
}

bool IsPlosive(const std::string& arpabet) {
  return arpabet == "P" || arpabet == "B" || arpabet == "T" || arpabet == "D" || arpabet == "K" || arpabet == "G";
}

const std::vector<std::string>& Sentences() {
  static const std::vector<std::string> s = {"Hello world, this is a test.",
                                             "The quick brown fox jumps over the lazy dog.",
                                             "Please call Stella and ask her to bring these things with her."};
  return s;
}

TEST(ForcedAlignment, FindsEspeaksOwnPhonemeTimes) {
  std::vector<double> errors_ms, plosive_offsets_ms;
  std::size_t reference_count = 0;
  for (const std::string& sentence : Sentences()) {
    const SynthesizedSpeech speech = SynthesizeText(sentence);
    const Alignment a = AlignTranscript(speech.audio, sentence);
    ValidatePhonemes(a.phonemes, "(alignment)");
    ValidatePhonemes(a.words, "(alignment words)");
    EXPECT_EQ(a.words.size(), TranscriptWords(sentence).size()) << sentence;
    EXPECT_LE(a.phonemes.back().end_ms, speech.audio.duration_ms());
    EXPECT_GE(a.confidence, AlignmentOptions().min_confidence) << sentence;
    EXPECT_EQ(a.warning, "") << sentence;
    const std::vector<Labelled> ref = Reference(speech.phonemes), got = Aligned(a.phonemes);
    const auto pairs = Match(ref, got);
    reference_count += ref.size();
    for (const auto& [i, j] : pairs) {
      // Boundaries: every phone's start but the first (the start of speech after leading silence).
      if (i == 0) continue;
      errors_ms.push_back(std::abs(got[j].start_ms - ref[i].start_ms));
      if (IsPlosive(ref[i].arpabet)) plosive_offsets_ms.push_back(ref[i].start_ms - got[j].start_ms);
    }
  }
  // Most of espeak-ng's phones are found as the same ARPAbet phone (the rest differ between espeak-ng's and
  // CMUdict's pronunciations, e.g. espeak's reduced vowels).
  EXPECT_GE(errors_ms.size(), 0.75 * reference_count);
  const double median_ms = Median(errors_ms);
  const double within_50 =
      static_cast<double>(std::count_if(errors_ms.begin(), errors_ms.end(), [](double e) { return e <= 50; })) /
      static_cast<double>(errors_ms.size());
  std::cout << "[ figures  ] " << errors_ms.size() << " boundaries matched of " << reference_count
            << " reference phones; median error " << median_ms << " ms; " << 100 * within_50
            << " % within 50 ms; plosives: espeak-ng's time minus the aligner's, median " << Median(plosive_offsets_ms)
            << " ms over " << plosive_offsets_ms.size() << "\n";
  EXPECT_LE(median_ms, 20);
  EXPECT_GE(within_50, 0.8);
}

TEST(ForcedAlignment, WrongTranscriptsWarnOrFail) {
  struct Case {
    std::string spoken, transcript;
  };
  // Whole other sentences (a few words substituted are not reliably detected: docs/SPEECH.md).
  const Case cases[] = {
      {"Please call Stella and ask her to bring these things.", "I would like a cup of coffee with milk."},
      {"My name is Mona Lisa and I live in Paris.", "Can you hear me now?"},
      {"The quick brown fox jumps over the lazy dog.", "She sells sea shells by the sea shore."},
      {"Mathematics is the language of nature.", "Nobody knows where the old road used to go."},
  };
  for (const Case& c : cases) {
    const SynthesizedSpeech speech = SynthesizeText(c.spoken);
    try {
      const Alignment a = AlignTranscript(speech.audio, c.transcript);
      EXPECT_LT(a.confidence, AlignmentOptions().min_confidence) << c.transcript;
      EXPECT_NE(a.warning.find("may not match"), std::string::npos) << c.transcript << ": " << a.warning;
      const Alignment right = AlignTranscript(speech.audio, c.spoken);
      EXPECT_GT(right.confidence, a.confidence + 0.2) << c.spoken;
    } catch (const AlignmentError& e) {
      EXPECT_EQ(std::string(e.what()).rfind("the transcript does not match the audio", 0), 0u) << e.what();
    }
  }
}

// The confidence scale over two voices (American at the default rate, British slower): every matching
// transcript above min_confidence, every other sentence rejected or below it.
TEST(ForcedAlignment, ConfidenceSeparatesMatchingFromOtherSentences) {
  const std::vector<std::string> sentences = {"Hello world, this is a test.",
                                              "I would like a cup of coffee with milk.",
                                              "My name is Mona Lisa and I live in Paris.",
                                              "Can you hear me now?",
                                              "Mathematics is the language of nature.",
                                              "Turn left at the second traffic light."};
  TextToSpeechOptions american, british;
  british.voice = "en";
  british.rate_wpm = 150;
  const double min_confidence = AlignmentOptions().min_confidence;
  double lowest_matching = 1, highest_other = 0;
  int others = 0, rejected = 0;
  for (const TextToSpeechOptions& voice : {american, british}) {
    for (std::size_t i = 0; i < sentences.size(); ++i) {
      const Audio audio = SynthesizeText(sentences[i], voice).audio;
      const Alignment right = AlignTranscript(audio, sentences[i]);
      EXPECT_GE(right.confidence, min_confidence) << voice.voice << ": " << sentences[i];
      lowest_matching = std::min(lowest_matching, right.confidence);
      for (const std::size_t k : {(i + 1) % sentences.size(), (i + 3) % sentences.size()}) {
        ++others;
        try {
          const Alignment wrong = AlignTranscript(audio, sentences[k]);
          EXPECT_LT(wrong.confidence, min_confidence) << voice.voice << ": " << sentences[i] << " as " << sentences[k];
          highest_other = std::max(highest_other, wrong.confidence);
        } catch (const AlignmentError&) {
          ++rejected;
        }
      }
    }
  }
  std::cout << "[ figures  ] matching transcripts: lowest confidence " << lowest_matching
            << "; other sentences: " << rejected << " of " << others << " rejected, highest confidence of the rest "
            << highest_other << "\n";
}

// The figures of docs/SPEECH.md (about a minute; run with --gtest_also_run_disabled_tests): 15 sentences in
// three voices, each aligned to itself, to itself with a few words substituted, and to two other sentences.
TEST(ForcedAlignment, DISABLED_ConfidenceCalibration) {
  const std::vector<std::pair<std::string, std::string>> sentences = {
      {"Hello world, this is a test.", "Hello world, this is a cat."},
      {"The quick brown fox jumps over the lazy dog.", "The quick brown cat jumps over the lazy dog."},
      {"She sells sea shells by the sea shore.", "He tells three stories by the old door."},
      {"Please call Stella and ask her to bring these things.", "Please call Bella and ask him to bring those things."},
      {"I would like a cup of coffee with milk.", "I would like a glass of water with ice."},
      {"We will meet at the station at noon tomorrow.", "We will eat at the stadium at noon today."},
      {"My name is Mona Lisa and I live in Paris.", "My name is Anna Smith and I live in London."},
      {"Can you hear me now?", "Can you see me now?"},
      {"It is raining again this morning.", "It was snowing again this evening."},
      {"Mathematics is the language of nature.", "Physics is the language of nature."},
      {"Every picture tells a story, but some tell it better.",
       "Every painting sells a story, but most sell it worse."},
      {"The painting smiled at the visitors from across the room.",
       "The pointing smiled at the visit from across the road."},
      {"Turn left at the second traffic light.", "Turn right at the second traffic jam."},
      {"Nobody knows where the old road used to go.", "Somebody knows where the new road used to be."},
      {"Bring me the blue box from the kitchen table.", "Bring me the red fox from the kitchen cable."}};
  std::vector<TextToSpeechOptions> voices(3);
  voices[1].voice = "en";  // British English, slower
  voices[1].rate_wpm = 150;
  voices[2].pitch = 30;  // lower and faster
  voices[2].rate_wpm = 210;
  const double min_confidence = AlignmentOptions().min_confidence;
  const char* kinds[] = {"matching", "a few words substituted", "other sentences"};
  std::vector<double> confidence[3];
  int rejected[3] = {0, 0, 0}, total[3] = {0, 0, 0};
  for (const TextToSpeechOptions& voice : voices) {
    for (std::size_t i = 0; i < sentences.size(); ++i) {
      const Audio audio = SynthesizeText(sentences[i].first, voice).audio;
      const std::pair<int, std::string> transcripts[] = {{0, sentences[i].first},
                                                         {1, sentences[i].second},
                                                         {2, sentences[(i + 1) % sentences.size()].first},
                                                         {2, sentences[(i + 3) % sentences.size()].first}};
      for (const auto& [kind, transcript] : transcripts) {
        ++total[kind];
        try {
          confidence[kind].push_back(AlignTranscript(audio, transcript).confidence);
        } catch (const AlignmentError&) {
          ++rejected[kind];
        }
      }
    }
  }
  for (int kind = 0; kind < 3; ++kind) {
    std::vector<double>& c = confidence[kind];
    std::sort(c.begin(), c.end());
    std::cout << "[ figures  ] " << kinds[kind] << ": " << total[kind] << " alignments, " << rejected[kind]
              << " rejected";
    if (!c.empty()) {
      std::cout << "; confidence of the rest " << c.front() << " .. " << c.back() << ", median " << Median(c) << ", "
                << std::count_if(c.begin(), c.end(), [&](double x) { return x < min_confidence; })
                << " below min_confidence";
    }
    std::cout << "\n";
  }
  EXPECT_EQ(rejected[0], 0);
  EXPECT_GE(confidence[0].front(), min_confidence);
  if (!confidence[2].empty()) {
    EXPECT_LT(confidence[2].back(), min_confidence);
  }
}

void ExpectError(const std::function<void()>& fn, const std::string& part, bool alignment_error) {
  try {
    fn();
    ADD_FAILURE() << "no error; expected one with " << part;
  } catch (const AlignmentError& e) {
    EXPECT_TRUE(alignment_error) << e.what();
    EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
    EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
  } catch (const OptionsError& e) {
    EXPECT_FALSE(alignment_error) << e.what();
    EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
    EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
  }
}

TEST(ForcedAlignment, UnknownWordsAreGuessedOrNamed) {
  const std::string text = "The zorblaxian ship landed.";
  const SynthesizedSpeech speech = SynthesizeText(text);
  const Alignment a = AlignTranscript(speech.audio, text);
  EXPECT_NE(a.warning.find("not in the dictionary, pronounced by espeak-ng's rules: zorblaxian"), std::string::npos)
      << a.warning;
  ASSERT_EQ(a.words.size(), 4u);
  EXPECT_EQ(a.words[1].phoneme, "zorblaxian");
  EXPECT_GT(a.words[1].end_ms - a.words[1].start_ms, 300);  // a long word
  AlignmentOptions strict;
  strict.guess_unknown_words = false;
  ExpectError([&] { AlignTranscript(speech.audio, text, strict); }, "word \"zorblaxian\" is not in the dictionary",
              true);
}

TEST(ForcedAlignment, BadAudioTranscriptAndOptions) {
  const SynthesizedSpeech speech = SynthesizeText("Hello world.");
  ExpectError([&] { AlignTranscript(speech.audio, "  ,.; "); }, "transcript: no words", false);
  ExpectError([&] { AlignTranscript(Audio{16000, std::vector<float>(1600, 0.0f)}, "hello"); }, "too short", true);
  ExpectError([&] { AlignTranscript(Audio{16000, std::vector<float>(16000, 1e-5f)}, "hello"); }, "audio: silent", true);
  ExpectError([&] { AlignTranscript(Audio{0, {0.5f}}, "hello"); }, "sample_rate_hz = 0", false);
  // A transcript far longer than the audio can hold.
  std::string long_text;
  for (int i = 0; i < 30; ++i) long_text += "extraordinary ";
  ExpectError([&] { AlignTranscript(speech.audio, long_text); }, "the transcript does not match the audio", true);
  AlignmentOptions o;
  o.model_dir = "/nonexistent";
  EXPECT_EQ(OptionsProblem(o).rfind("AlignmentOptions.model_dir = /nonexistent: must be", 0), 0u);
  o = {};
  o.min_confidence = 2;
  EXPECT_EQ(OptionsProblem(o), "AlignmentOptions.min_confidence = 2: must be in [0, 1]");
  EXPECT_EQ(TranscriptWords("Don't STOP -- 'quoted' rock-n-roll, 42!"),
            (std::vector<std::string>{"don't", "stop", "quoted", "rock", "n", "roll", "42"}));
}

}  // namespace
}  // namespace mm
