#include "runtime/speech/text_to_speech.h"

#include <espeak-ng/speak_lib.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <mutex>
#include <stdexcept>

#include "formats/error.h"
#include "formats/options.h"

namespace mm {

namespace {

// What the synthesis callback collects.
struct Sink {
  std::vector<short> samples;
  std::vector<std::pair<std::string, int>> phonemes;  // mnemonic, espeak-ng's time in ms
};

// The sink of the synthesis in progress (set and cleared under EspeakMutex()).
Sink* g_sink = nullptr;

int OnSynth(short* wav, int num_samples, espeak_EVENT* events) {
  if (g_sink == nullptr) return 0;
  for (espeak_EVENT* e = events; e->type != espeakEVENT_LIST_TERMINATED; ++e) {
    if (e->type == espeakEVENT_PHONEME) {
      // id.string holds up to 8 bytes, not always NUL-terminated.
      const std::string name(e->id.string, strnlen(e->id.string, sizeof e->id.string));
      if (!name.empty()) g_sink->phonemes.emplace_back(name, e->audio_position);
    }
  }
  if (wav && num_samples > 0) g_sink->samples.insert(g_sink->samples.end(), wav, wav + num_samples);
  return 0;  // continue
}

// espeak-ng is one global synthesiser: initialised once, then used by one caller at a time.
std::mutex& EspeakMutex() {
  static std::mutex m;
  return m;
}

int EspeakSampleRate() {  // call with the mutex held
  static const int rate = [] {
    const int r = espeak_Initialize(AUDIO_OUTPUT_SYNCHRONOUS, 0, nullptr,
                                    espeakINITIALIZE_PHONEME_EVENTS | espeakINITIALIZE_DONT_EXIT);
    if (r > 0) espeak_SetSynthCallback(OnSynth);
    return r;
  }();
  if (rate <= 0) throw std::runtime_error("espeak-ng: cannot initialise (is espeak-ng-data installed?)");
  return rate;
}

// The byte offset of the first invalid UTF-8 sequence (overlong forms, surrogates and code points beyond
// U+10FFFF are invalid), or npos.
std::size_t InvalidUtf8At(const std::string& s) {
  std::size_t i = 0;
  while (i < s.size()) {
    const auto c = static_cast<unsigned char>(s[i]);
    int n = 0;
    std::uint32_t cp = 0, min = 0;
    if (c < 0x80) {
      ++i;
      continue;
    } else if ((c & 0xE0) == 0xC0) {
      n = 1, cp = c & 0x1F, min = 0x80;
    } else if ((c & 0xF0) == 0xE0) {
      n = 2, cp = c & 0x0F, min = 0x800;
    } else if ((c & 0xF8) == 0xF0) {
      n = 3, cp = c & 0x07, min = 0x10000;
    } else {
      return i;
    }
    for (int k = 1; k <= n; ++k) {
      if (i + k >= s.size()) return i;
      const auto d = static_cast<unsigned char>(s[i + k]);
      if ((d & 0xC0) != 0x80) return i;
      cp = (cp << 6) | (d & 0x3F);
    }
    if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return i;
    i += n + 1;
  }
  return std::string::npos;
}

// A short printable excerpt of the text for messages.
std::string Excerpt(const std::string& text) {
  std::string out;
  for (const char ch : text) {
    const auto c = static_cast<unsigned char>(ch);
    out += (c < 0x20 || c == 0x7f) ? ' ' : ch;
    if (out.size() >= 40) {
      out += "...";
      break;
    }
  }
  return "\"" + out + "\"";
}

}  // namespace

void TextToSpeechOptions::Check() const {
  const OptionChecker check("TextToSpeechOptions");
  check.Require(!voice.empty(), "voice", "\"\"", "must name an espeak-ng voice");
  check.Require(std::none_of(voice.begin(), voice.end(),
                             [](char c) { return static_cast<unsigned char>(c) <= 0x20 || c == 0x7f; }),
                "voice", "\"" + voice + "\"", "must not contain spaces or control characters");
  check.Require(rate_wpm >= 80 && rate_wpm <= 450, "rate_wpm", rate_wpm, "must be in [80, 450] words per minute");
  check.Require(pitch >= 0 && pitch <= 100, "pitch", pitch, "must be in [0, 100]");
}

bool IsEspeakPause(const std::string& mnemonic) { return !mnemonic.empty() && mnemonic[0] == '_'; }

SynthesizedSpeech SynthesizeText(const std::string& utf8_text, const TextToSpeechOptions& options) {
  options.Check();
  const std::size_t bad = InvalidUtf8At(utf8_text);
  if (bad != std::string::npos) {
    throw OptionsError("text: not valid UTF-8 (byte " + std::to_string(bad) + " of " +
                       std::to_string(utf8_text.size()) + ")");
  }
  // Control characters (other than tab and line breaks) would reach espeak-ng as text: they become spaces.
  std::string text = utf8_text;
  bool had_control = false;
  for (char& ch : text) {
    const auto c = static_cast<unsigned char>(ch);
    if ((c < 0x20 && c != '\t' && c != '\n' && c != '\r') || c == 0x7f) {
      ch = ' ';
      had_control = true;
    }
  }
  if (text.find_first_not_of(" \t\r\n") == std::string::npos) {
    throw OptionsError(had_control ? "text " + Excerpt(utf8_text) + ": nothing to speak (only control characters)"
                                   : std::string("text: empty (nothing to speak)"));
  }

  Sink sink;
  int rate = 0;
  {
    const std::lock_guard<std::mutex> lock(EspeakMutex());
    rate = EspeakSampleRate();
    if (espeak_SetVoiceByName(options.voice.c_str()) != EE_OK) {
      throw OptionsError("TextToSpeechOptions.voice = \"" + options.voice +
                         "\": no such espeak-ng voice (see espeak-ng --voices)");
    }
    espeak_SetParameter(espeakRATE, options.rate_wpm, 0);
    espeak_SetParameter(espeakPITCH, options.pitch, 0);
    g_sink = &sink;
    const espeak_ERROR e =
        espeak_Synth(text.c_str(), text.size() + 1, 0, POS_CHARACTER, 0, espeakCHARS_UTF8, nullptr, nullptr);
    if (e == EE_OK) espeak_Synchronize();
    g_sink = nullptr;
    if (e != EE_OK) throw std::runtime_error("espeak-ng: synthesis failed (error " + std::to_string(e) + ")");
  }

  SynthesizedSpeech out;
  out.audio.sample_rate_hz = rate;
  out.audio.samples.reserve(sink.samples.size());
  for (const short s : sink.samples) out.audio.samples.push_back(static_cast<float>(s / 32768.0));
  const double duration_ms = out.audio.duration_ms();
  bool speakable = false;
  double previous_ms = 0;
  for (const auto& [name, time_ms] : sink.phonemes) {
    const double start_ms = std::clamp(static_cast<double>(time_ms), previous_ms, duration_ms);
    if (!out.phonemes.empty()) out.phonemes.back().end_ms = start_ms;
    out.phonemes.push_back({start_ms, duration_ms, name});
    previous_ms = start_ms;
    speakable = speakable || !IsEspeakPause(name);
  }
  if (!speakable || out.audio.samples.empty()) {
    throw OptionsError("text " + Excerpt(utf8_text) + ": nothing to speak (only punctuation, symbols or pauses)");
  }
  return out;
}

}  // namespace mm
