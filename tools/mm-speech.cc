// mm-speech: the speech stage of seed paper section 4.2 on the command line: text to speech with timed
// phonemes (espeak-ng), forced alignment of a transcript to a recording (pocketsphinx, the paper's
// CMU-SPHINX), and timed phonemes to viseme keys for the animation.
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <optional>
#include <sstream>

#include "formats/error.h"
#include "formats/phonemes.h"
#include "formats/wav.h"
#include "runtime/speech/forced_alignment.h"
#include "runtime/speech/text_to_speech.h"
#include "runtime/speech/visemes.h"
#include "tools/cli.h"

namespace {

constexpr const char* kUsage =
    "Usage: mm-speech --text TEXT -o SPEECH.wav [--phonemes-out P.tsv] [--visemes-out V.tsv]\n"
    "       mm-speech --audio A.wav --transcript T.txt --phonemes-out P.tsv [--visemes-out V.tsv]\n"
    "       mm-speech --phonemes P.tsv|P.TextGrid --visemes-out V.tsv";
constexpr const char* kDescription =
    R"(The speech stage (seed paper section 4.2), in one of three modes:
  --text: speaks the text with espeak-ng and writes the audio (16-bit WAV) and espeak-ng's timed phonemes
          (ASCII mnemonics);
  --audio with --transcript: aligns the transcript to the recording with pocketsphinx (any WAV; resampled to
          16 kHz) and writes the timed ARPAbet phones, with a confidence (0..1) that the transcript is what
          the recording says;
  --phonemes: reads timed phonemes (TSV or Praat TextGrid from an aligner; espeak-ng mnemonics, ARPAbet or
          IPA).
Each mode can write the viseme keys (the 15 visemes sil PP FF TH DD kk CH SS nn RR aa E ih oh ou): TSV, or
JSON when the name ends in .json. A one-line summary goes to stdout, warnings to stderr.)";
constexpr const char* kFooter = "Exit status: 0 on success, 1 on bad input, 2 on bad usage.";

struct SpeechCommand {
  std::string text, output, audio, transcript, phonemes, phonemes_out, words_out, visemes_out;
  std::string phoneme_set = "auto";
  mm::TextToSpeechOptions speech;
  mm::AlignmentOptions alignment;
  mm::VisemeOptions visemes;
  std::optional<double> stop_lead_ms;
  bool no_guess = false;
};

void Parse(mm::cli::Parser& parser, SpeechCommand& c) {
  parser.Group("Text to speech");
  parser.Text("--text", &c.text, "TEXT", "the text to speak (UTF-8)");
  parser.Text("-o,--output", &c.output, "SPEECH.wav", "the audio (16-bit mono WAV at 22050 Hz)");
  parser.Text("--voice", &c.speech.voice, "NAME", "espeak-ng voice (default " + c.speech.voice + ")");
  parser.Int("--rate", &c.speech.rate_wpm, mm::cli::IntegersFrom(80, 450), "WPM",
             "speaking rate, words per minute (default " + std::to_string(c.speech.rate_wpm) + ")");
  parser.Int("--pitch", &c.speech.pitch, mm::cli::IntegersFrom(0, 100), "P",
             "base pitch, 0..100 (default " + std::to_string(c.speech.pitch) + ")");
  parser.Group("Forced alignment");
  parser.Text("--audio", &c.audio, "A.wav", "the recording");
  parser.Text("--transcript", &c.transcript, "T.txt", "what the recording says (UTF-8 text file)");
  parser.Text("--model-dir", &c.alignment.model_dir, "DIR",
              "pocketsphinx acoustic model (default: pocketsphinx-en-us's)");
  parser.Text("--dictionary", &c.alignment.dictionary_path, "FILE.dict", "pronunciations (default: CMUdict's)");
  std::ostringstream min_confidence;
  min_confidence << c.alignment.min_confidence;
  parser.Number("--min-confidence", &c.alignment.min_confidence, "C",
                "warn below this confidence, 0..1 (default " + min_confidence.str() + ")");
  parser.Flag("--no-guess", &c.no_guess, "a word missing from the dictionary is an error (default: espeak-ng guesses)");
  parser.Text("--words-out", &c.words_out, "W.tsv", "the words' times (the phonemes' TSV, a word per row)");
  parser.Group("Phonemes and visemes");
  parser.Text("--phonemes", &c.phonemes, "P.tsv|P.TextGrid", "timed phonemes to turn into viseme keys");
  parser.Text("--phonemes-out", &c.phonemes_out, "P.tsv", "the timed phonemes (start_ms, end_ms, phoneme)");
  parser.Text("--visemes-out", &c.visemes_out, "V.tsv|V.json",
              "the viseme keys (key_ms, start_ms, end_ms, viseme, phoneme)");
  parser.Text("--phoneme-set", &c.phoneme_set, "SET", "auto (default), espeak, arpabet or ipa");
  parser.Number("--stop-lead-ms", &c.stop_lead_ms, "MS",
                "plosives close this long before their time stamp (default 40;\n"
                "0 with --audio: aligned plosives start at the closure)");
}

void CheckCommand(const mm::cli::Parser& parser, SpeechCommand& c) {
  const int modes = !c.text.empty() + !c.audio.empty() + !c.phonemes.empty();
  if (modes == 0) throw parser.Error("give --text, --audio or --phonemes");
  if (modes > 1) throw parser.Error("give only one of --text, --audio and --phonemes");
  if (!c.text.empty() && c.output.empty()) throw parser.Error("--text: no --output given");
  if (c.text.empty() && !c.output.empty()) throw parser.Error("--output: only with --text");
  if (!c.audio.empty() && c.transcript.empty()) throw parser.Error("--audio: no --transcript given");
  if (c.audio.empty() && !c.transcript.empty()) throw parser.Error("--transcript: only with --audio");
  if (c.audio.empty() && !c.words_out.empty()) throw parser.Error("--words-out: only with --audio");
  if (!c.audio.empty() && c.phonemes_out.empty() && c.visemes_out.empty() && c.words_out.empty()) {
    throw parser.Error("--audio: give --phonemes-out, --words-out or --visemes-out");
  }
  if (!c.phonemes.empty() && c.visemes_out.empty()) throw parser.Error("--phonemes: no --visemes-out given");
  if (!c.phonemes.empty() && !c.phonemes_out.empty()) throw parser.Error("--phonemes-out: not with --phonemes");
  c.visemes.phoneme_set = mm::cli::CheckUsage([&] { return mm::ParsePhonemeSet(c.phoneme_set); }, "--phoneme-set: ");
  c.visemes.stop_lead_ms = c.stop_lead_ms.value_or(c.audio.empty() ? 40.0 : 0.0);
  c.alignment.guess_unknown_words = !c.no_guess;
  mm::cli::CheckUsage([&] {
    c.speech.Check();
    c.visemes.Check();
    if (!c.audio.empty()) c.alignment.Check();
  });
}

bool EndsWith(const std::string& text, const std::string& suffix) {
  return text.size() >= suffix.size() && text.compare(text.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string ReadTranscript(const std::string& path) {
  std::string text = mm::ReadFileBytes(path);
  if (text.find('\0') != std::string::npos) throw mm::FormatError(path, "transcript", "UTF-8 text", "binary data");
  return text;
}

// Writes the keys; returns how many.
std::size_t WriteVisemes(const SpeechCommand& c, const std::vector<mm::TimedPhoneme>& phonemes) {
  if (c.visemes_out.empty()) return 0;
  std::vector<mm::VisemeKey> keys;
  try {
    keys = mm::PhonemesToVisemes(phonemes, c.visemes);
  } catch (const mm::OptionsError& e) {  // a label no phoneme set knows
    if (c.phonemes.empty()) throw;
    throw mm::FormatError(c.phonemes, "phonemes", "labels of one phoneme set", e.what());
  }
  if (EndsWith(c.visemes_out, ".json")) {
    mm::WriteVisemesJson(keys, c.visemes_out);
  } else {
    mm::WriteVisemesTsv(keys, c.visemes_out);
  }
  return keys.size();
}

std::string Seconds(double ms) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(2) << ms / 1000 << " s";
  return s.str();
}

}  // namespace

int main(int argc, char** argv) {
  return mm::cli::RunMain("mm-speech", argc, argv, [](const std::vector<std::string>& args) {
    SpeechCommand c;
    mm::cli::Parser parser("mm-speech", kUsage, kDescription, kFooter);
    Parse(parser, c);
    if (!parser.Parse(args)) return mm::cli::kExitOk;
    CheckCommand(parser, c);
    std::ostringstream summary;
    std::vector<mm::TimedPhoneme> phonemes;
    if (!c.text.empty()) {
      mm::SynthesizedSpeech speech;
      try {
        speech = mm::SynthesizeText(c.text, c.speech);
      } catch (const mm::OptionsError& e) {  // an unknown voice is bad usage, unspeakable text bad input
        const std::string what = e.what();
        if (what.rfind("TextToSpeechOptions.", 0) == 0) throw mm::cli::UsageError(what);
        throw std::runtime_error("--text: " + what);
      }
      mm::WriteWav(speech.audio, c.output);
      phonemes = speech.phonemes;
      summary << phonemes.size() << " phonemes, " << Seconds(speech.audio.duration_ms()) << " of speech in "
              << c.output;
    } else if (!c.audio.empty()) {
      const mm::Audio audio = mm::ReadWav(c.audio);
      const std::string transcript = ReadTranscript(c.transcript);
      mm::Alignment alignment;
      try {
        alignment = mm::AlignTranscript(audio, transcript, c.alignment);
      } catch (const mm::AlignmentError& e) {
        throw mm::AlignmentError(c.audio + " and " + c.transcript + ": " + e.what());
      } catch (const mm::OptionsError& e) {  // a transcript without words
        throw mm::FormatError(c.transcript, "transcript", "words to align", e.what());
      }
      phonemes = alignment.phonemes;
      if (!c.words_out.empty()) mm::WritePhonemesTsv(alignment.words, c.words_out);
      summary << phonemes.size() << " phonemes, " << alignment.words.size() << " words aligned over "
              << Seconds(audio.duration_ms()) << ", confidence " << std::fixed << std::setprecision(2)
              << alignment.confidence;
      if (!alignment.warning.empty()) std::cerr << "mm-speech: warning: " << alignment.warning << "\n";
    } else {
      phonemes = mm::ReadPhonemes(c.phonemes);
      summary << phonemes.size() << " phonemes over " << Seconds(phonemes.empty() ? 0 : phonemes.back().end_ms)
              << " from " << c.phonemes;
    }
    if (!c.phonemes_out.empty()) mm::WritePhonemesTsv(phonemes, c.phonemes_out);
    const std::size_t keys = WriteVisemes(c, phonemes);
    if (!c.visemes_out.empty()) summary << ", " << keys << " viseme keys";
    std::cout << "mm-speech: " << summary.str() << "\n";
    return mm::cli::kExitOk;
  });
}
