// Text to speech (espeak-ng): the phonemes of a known sentence in order with monotonic times matching
// the audio, rate and voice options, and bad text as one-line OptionsErrors.
#include "runtime/speech/text_to_speech.h"

#include <gtest/gtest.h>

#include <cmath>
#include <thread>

#include "formats/error.h"
#include "formats/options.h"

namespace mm {
namespace {

std::vector<std::string> Labels(const SynthesizedSpeech& s, bool with_pauses = false) {
  std::vector<std::string> out;
  for (const TimedPhoneme& p : s.phonemes) {
    if (with_pauses || !IsEspeakPause(p.phoneme)) out.push_back(p.phoneme);
  }
  return out;
}

// RMS of the samples in [start_ms, end_ms).
double Rms(const Audio& a, double start_ms, double end_ms) {
  const auto first = static_cast<std::size_t>(start_ms * a.sample_rate_hz / 1000);
  const auto last = std::min(a.samples.size(), static_cast<std::size_t>(end_ms * a.sample_rate_hz / 1000));
  double sum = 0;
  for (std::size_t i = first; i < last; ++i) sum += a.samples[i] * a.samples[i];
  return last > first ? std::sqrt(sum / (last - first)) : 0;
}

TEST(TextToSpeech, HelloWorldPhonemesInOrderWithTheAudio) {
  const SynthesizedSpeech s = SynthesizeText("Hello world, this is a test.");
  EXPECT_EQ(s.audio.sample_rate_hz, 22050);
  // en-us: "h@loU w3:ld, DIs Iz a# tEst" (speech notes).
  EXPECT_EQ(Labels(s), (std::vector<std::string>{"h", "@", "l", "oU", "w", "3:", "l", "d", "D", "I", "s", "I", "z",
                                                 "a#", "t", "E", "s", "t"}));
  ValidatePhonemes(s.phonemes, "(synthesized)");  // starts >= 0, ends >= starts, no overlap
  for (std::size_t i = 0; i + 1 < s.phonemes.size(); ++i) {
    EXPECT_EQ(s.phonemes[i].end_ms, s.phonemes[i + 1].start_ms) << i;  // end = next start
  }
  const double duration_ms = s.audio.duration_ms();
  EXPECT_NEAR(duration_ms, 1661, 80);  // about 1.66 s at 175 words per minute
  EXPECT_EQ(s.phonemes.back().end_ms, duration_ms);
  // The last spoken phoneme ends within the final pause, and the audio is speech where the phonemes say:
  // the vowel of "world" is loud, the pause after the comma nearly silent.
  const std::vector<std::string> all = Labels(s, true);
  EXPECT_TRUE(IsEspeakPause(all.back()));
  const TimedPhoneme* vowel = nullptr;
  const TimedPhoneme* pause = nullptr;
  for (const TimedPhoneme& p : s.phonemes) {
    if (p.phoneme == "3:" && !vowel) vowel = &p;
    if (p.phoneme == "_:" && !pause) pause = &p;
  }
  ASSERT_TRUE(vowel && pause);
  EXPECT_GT(Rms(s.audio, vowel->start_ms, vowel->end_ms), 20 * Rms(s.audio, pause->start_ms + 20, pause->end_ms));
}

TEST(TextToSpeech, RateChangesTheDurationAndVoicesWork) {
  TextToSpeechOptions slow, fast;
  slow.rate_wpm = 120;
  fast.rate_wpm = 300;
  const double slow_ms = SynthesizeText("The quick brown fox jumps over the lazy dog.", slow).audio.duration_ms();
  const double fast_ms = SynthesizeText("The quick brown fox jumps over the lazy dog.", fast).audio.duration_ms();
  EXPECT_GT(slow_ms, 1.8 * fast_ms);  // 2.5x the words per minute, pauses and edges shrink less
  TextToSpeechOptions british;
  british.voice = "en";  // British English
  EXPECT_FALSE(SynthesizeText("Tomato.", british).phonemes.empty());
  // UTF-8 text and several threads at once (espeak-ng under its mutex).
  std::vector<std::thread> threads;
  threads.reserve(4);
  std::vector<std::size_t> counts(4, 0);
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back(
        [&counts, t] { counts[t] = SynthesizeText("Café au lait, s'il vous plaît.").phonemes.size(); });
  }
  for (std::thread& t : threads) t.join();
  for (const std::size_t c : counts) EXPECT_GT(c, 10u);
}

void ExpectOptionsError(const std::function<void()>& fn, const std::string& part) {
  try {
    fn();
    ADD_FAILURE() << "no OptionsError; expected one with " << part;
  } catch (const OptionsError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
    EXPECT_NE(what.find(part), std::string::npos) << what;
  }
}

TEST(TextToSpeech, BadTextAndOptionsAreOneLine) {
  ExpectOptionsError([] { SynthesizeText(""); }, "empty");
  ExpectOptionsError([] { SynthesizeText(" \t\n "); }, "empty");
  ExpectOptionsError(
      [] {
        SynthesizeText(
            "ab\xff"
            "cd");
      },
      "not valid UTF-8 (byte 2");
  ExpectOptionsError([] { SynthesizeText("\xc0\xaf"); }, "not valid UTF-8");      // overlong '/'
  ExpectOptionsError([] { SynthesizeText("\xed\xa0\x80"); }, "not valid UTF-8");  // a surrogate
  ExpectOptionsError([] { SynthesizeText("...!? ,;"); }, "nothing to speak");
  ExpectOptionsError([] { SynthesizeText("\x01\x02\x1b"); }, "nothing to speak");
  TextToSpeechOptions o;
  o.voice = "xx-no-such-voice";
  ExpectOptionsError([&] { SynthesizeText("Hello.", o); }, "TextToSpeechOptions.voice = \"xx-no-such-voice\"");
  o = {};
  o.rate_wpm = 10;
  EXPECT_EQ(OptionsProblem(o), "TextToSpeechOptions.rate_wpm = 10: must be in [80, 450] words per minute");
  o = {};
  o.pitch = 101;
  EXPECT_EQ(OptionsProblem(o), "TextToSpeechOptions.pitch = 101: must be in [0, 100]");
  o = {};
  o.voice = "";
  EXPECT_NE(OptionsProblem(o), "");
  // Control characters inside speakable text are spoken around.
  EXPECT_GT(SynthesizeText("one\x01two").phonemes.size(), 4u);
}

}  // namespace
}  // namespace mm
