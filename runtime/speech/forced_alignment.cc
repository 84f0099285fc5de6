#include "runtime/speech/forced_alignment.h"

#include <pocketsphinx.h>
#include <sphinxbase/ckd_alloc.h>
#include <sphinxbase/err.h>
#include <sphinxbase/logmath.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <sstream>

#include "formats/error.h"
#include "formats/options.h"
#include "runtime/speech/audio.h"
#include "runtime/speech/phoneme_sets.h"
#include "runtime/speech/text_to_speech.h"

namespace mm {

namespace {

constexpr int kDecoderRateHz = 16000;  // the en-us model's sample rate
constexpr const char* kPhonePrefix = "ph_";
// The silence "word": anything but "sil", which is a real dictionary word.
constexpr const char* kSilenceWord = "ph_SIL";
// pocketsphinx keeps search scores in units of 2^10 steps of its log base (SENSCR_SHIFT).
constexpr double kScoreShift = 1024.0;

// CMUdict's 39 phones: the free phone loop's alphabet.
const std::vector<std::string>& CmuPhones() {
  static const std::vector<std::string> phones = {"AA", "AE", "AH", "AO", "AW", "AY", "B",  "CH", "D",  "DH",
                                                  "EH", "ER", "EY", "F",  "G",  "HH", "IH", "IY", "JH", "K",
                                                  "L",  "M",  "N",  "NG", "OW", "OY", "P",  "R",  "S",  "SH",
                                                  "T",  "TH", "UH", "UW", "V",  "W",  "Y",  "Z",  "ZH"};
  return phones;
}

// pocketsphinx's logging is process-global; decoding is serialised with it.
std::mutex& SphinxMutex() {
  static std::mutex m;
  return m;
}

struct DecoderDeleter {
  void operator()(ps_decoder_t* ps) const { ps_free(ps); }
};
using Decoder = std::unique_ptr<ps_decoder_t, DecoderDeleter>;

// One decoded segment: a phone (ARPAbet, "SIL" for silence and fillers), frames [first, last], its acoustic
// score in pocketsphinx units.
struct Segment {
  std::string phone;
  int first_frame = 0, last_frame = 0;
  double acoustic = 0;
};

std::vector<Segment> Segments(ps_decoder_t* ps) {
  std::vector<Segment> out;
  for (ps_seg_t* s = ps_seg_iter(ps); s != nullptr; s = ps_seg_next(s)) {
    const std::string word = ps_seg_word(s);
    int first = 0, last = 0;
    ps_seg_frames(s, &first, &last);
    if (word == "(NULL)" || last < first || last < 0) continue;  // grammar transitions, no frames
    int32 acoustic = 0, language = 0, backoff = 0;
    ps_seg_prob(s, &acoustic, &language, &backoff);
    Segment seg;
    const std::string prefix = kPhonePrefix;
    seg.phone = word.compare(0, prefix.size(), prefix) == 0 ? word.substr(prefix.size()) : "SIL";  // fillers
    seg.first_frame = std::max(0, first);
    seg.last_frame = last;
    seg.acoustic = acoustic;
    if (!out.empty() && seg.first_frame <= out.back().last_frame) seg.first_frame = out.back().last_frame + 1;
    if (seg.last_frame >= seg.first_frame) out.push_back(seg);
  }
  return out;
}

// Decodes the whole utterance with the named search; false when the search found no hypothesis.
bool Decode(ps_decoder_t* ps, const char* search, const std::vector<int16>& pcm) {
  if (ps_set_search(ps, search) < 0)
    throw std::runtime_error(std::string("pocketsphinx: cannot select search ") + search);
  if (ps_start_utt(ps) < 0) throw std::runtime_error("pocketsphinx: cannot start an utterance");
  ps_process_raw(ps, pcm.data(), pcm.size(), FALSE, TRUE);  // full utterance: batch cepstral mean
  ps_end_utt(ps);
  int32 score = 0;
  return ps_get_hyp(ps, &score) != nullptr;
}

// Per-frame acoustic scores (each segment's score spread evenly over its frames).
std::vector<double> FrameScores(const std::vector<Segment>& segments, int frames) {
  std::vector<double> s(static_cast<std::size_t>(std::max(frames, 0)), 0.0);
  for (const Segment& seg : segments) {
    const double per_frame = seg.acoustic / (seg.last_frame - seg.first_frame + 1);
    for (int f = seg.first_frame; f <= seg.last_frame && f < frames; ++f) s[static_cast<std::size_t>(f)] = per_frame;
  }
  return s;
}

// 16-bit samples for the decoder with a fixed pseudo-random dither of +-1 LSB: digital silence (exact zeros,
// as synthesisers write) would give log(0) filter-bank energies that distort the utterance's cepstral mean
// and shift the alignment of the first phones. Deterministic, unlike pocketsphinx's own -dither.
std::vector<int16> ToDecoderPcm(const Audio& audio) {
  std::vector<int16> pcm;
  pcm.reserve(audio.samples.size());
  std::uint32_t state = 12345;
  for (const float v : audio.samples) {
    state = state * 1664525u + 1013904223u;
    const int dither = static_cast<int>(state >> 30) % 3 - 1;  // -1, 0, 1
    const long q = std::lround(std::clamp(static_cast<double>(v), -1.0, 1.0) * 32767.0) + dither;
    pcm.push_back(static_cast<int16>(std::clamp(q, -32768L, 32767L)));
  }
  return pcm;
}

// The decoder: silence removal and noise removal off (both shift the times; the noise estimate also carries
// over between utterances), all senones scored in every frame (so that the forced and the free decoding's
// acoustic scores share one per-frame normalisation and compare), beams wider than the defaults (with
// those, the whole-utterance grammar of some correct transcripts was pruned away).
Decoder MakeDecoder(const AlignmentOptions& options) {
  err_set_logfp(nullptr);  // also silences cmd_ln_init's listing of the configuration
  cmd_ln_t* config =
      cmd_ln_init(nullptr, ps_args(), TRUE, "-hmm", options.model_dir.c_str(), "-dict", options.dictionary_path.c_str(),
                  "-remove_silence", "no", "-remove_noise", "no", "-dither", "no", "-compallsen", "yes", "-beam",
                  "1e-80", "-pbeam", "1e-80", "-wbeam", "1e-60", "-logfn", "/dev/null", nullptr);
  if (config == nullptr) throw std::runtime_error("pocketsphinx: invalid configuration");
  Decoder ps(ps_init(config));
  cmd_ln_free_r(config);  // the decoder holds its own reference
  if (!ps) {
    throw OptionsError("AlignmentOptions.model_dir = " + options.model_dir +
                       ", dictionary_path = " + options.dictionary_path + ": pocketsphinx cannot load them");
  }
  return ps;
}

std::string Lower(std::string s) {
  for (char& c : s) {
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  }
  return s;
}

std::vector<std::string> SplitPhones(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string p; in >> p;) out.push_back(NormalizeArpabet(p));
  return out;
}

// The dictionary's pronunciations of `word` ("word", "word(2)", ...).
std::vector<std::vector<std::string>> DictionaryPronunciations(ps_decoder_t* ps, const std::string& word) {
  std::vector<std::vector<std::string>> out;
  for (int variant = 1; variant < 100; ++variant) {
    const std::string key = variant == 1 ? word : word + "(" + std::to_string(variant) + ")";
    char* phones = ps_lookup_word(ps, key.c_str());
    if (phones == nullptr) break;
    out.push_back(SplitPhones(phones));
    ckd_free(phones);
    if (out.back().empty()) out.pop_back();
  }
  return out;
}

// espeak-ng's letter-to-sound pronunciation of a word, in ARPAbet; empty when it has none.
std::vector<std::string> GuessPronunciation(const std::string& word) {
  std::vector<std::string> phones;
  try {
    for (const TimedPhoneme& p : SynthesizeText(word).phonemes) {
      for (const std::string& a : EspeakToArpabet(p.phoneme)) phones.push_back(a);
    }
  } catch (const OptionsError&) {
    return {};
  }
  return phones;
}

struct Word {
  std::string text;
  std::vector<std::vector<std::string>> pronunciations;
};

// Which pronunciation of each word the decoded phones (silences removed) follow, or false when they do not
// spell the whole transcript.
bool ParseWords(const std::vector<Word>& words, const std::vector<std::string>& phones, std::vector<int>* choice) {
  const std::size_t n = words.size(), m = phones.size();
  // reachable[w][p]: words w.. can spell phones p..; -1 unknown, 0 no, 1 yes. choice_at[w][p]: the variant.
  std::vector<std::vector<int>> reachable(n + 1, std::vector<int>(m + 1, -1));
  std::vector<std::vector<int>> choice_at(n, std::vector<int>(m + 1, -1));
  std::function<bool(std::size_t, std::size_t)> solve = [&](std::size_t w, std::size_t p) -> bool {
    if (w == n) return p == m;
    int& r = reachable[w][p];
    if (r >= 0) return r == 1;
    r = 0;
    for (std::size_t v = 0; v < words[w].pronunciations.size(); ++v) {
      const std::vector<std::string>& pron = words[w].pronunciations[v];
      if (p + pron.size() > m || !std::equal(pron.begin(), pron.end(), phones.begin() + static_cast<long>(p))) {
        continue;
      }
      if (solve(w + 1, p + pron.size())) {
        r = 1;
        choice_at[w][p] = static_cast<int>(v);
        break;
      }
    }
    return r == 1;
  };
  if (!solve(0, 0)) return false;
  choice->clear();
  std::size_t p = 0;
  for (std::size_t w = 0; w < n; ++w) {
    choice->push_back(choice_at[w][p]);
    p += words[w].pronunciations[static_cast<std::size_t>(choice_at[w][p])].size();
  }
  return true;
}

}  // namespace

void AlignmentOptions::Check() const {
  const OptionChecker check("AlignmentOptions");
  check.Require(std::filesystem::is_regular_file(std::filesystem::path(model_dir) / "mdef"), "model_dir", model_dir,
                "must be a pocketsphinx acoustic model folder (with mdef)");
  check.Require(std::filesystem::is_regular_file(dictionary_path), "dictionary_path", dictionary_path,
                "must be a pronunciation dictionary file");
  check.Require(min_confidence >= 0 && min_confidence <= 1, "min_confidence", min_confidence, "must be in [0, 1]");
  check.Require(min_audio_ms >= 30 && min_audio_ms <= 60000, "min_audio_ms", min_audio_ms, "must be in [30, 60000] ms");
}

std::vector<std::string> TranscriptWords(const std::string& transcript) {
  std::vector<std::string> words;
  std::string word;
  auto flush = [&] {
    while (!word.empty() && word.front() == '\'') word.erase(word.begin());
    while (!word.empty() && word.back() == '\'') word.pop_back();
    if (!word.empty()) words.push_back(Lower(word));
    word.clear();
  };
  for (const char ch : transcript) {
    const auto c = static_cast<unsigned char>(ch);
    // Letters, digits, apostrophes, and every byte of a non-ASCII character (letters such as "é").
    if (std::isalnum(c) || c == '\'' || c >= 0x80) {
      word += ch;
    } else {
      flush();
    }
  }
  flush();
  return words;
}

namespace {

void CheckAudio(const Audio& audio, const AlignmentOptions& options) {
  if (audio.sample_rate_hz <= 0) {
    throw OptionsError("audio: sample_rate_hz = " + std::to_string(audio.sample_rate_hz) + ": must be > 0");
  }
  const double duration_ms = audio.duration_ms();
  if (duration_ms < options.min_audio_ms) {
    std::ostringstream m;
    m << "audio: " << duration_ms << " ms: too short to align (at least " << options.min_audio_ms << " ms)";
    throw AlignmentError(m.str());
  }
  const double peak = PeakOf(audio);
  if (peak < 1e-3) {  // -60 dBFS
    std::ostringstream m;
    m << "audio: silent (peak " << (peak > 0 ? 20 * std::log10(peak) : -1000.0) << " dBFS, at least -60 needed)";
    throw AlignmentError(m.str());
  }
}

// The pronunciations of the transcript's words: the dictionary's, else espeak-ng's guess (added to
// `guessed`), else an AlignmentError.
std::vector<Word> LookUpWords(ps_decoder_t* ps, const std::vector<std::string>& texts, const AlignmentOptions& options,
                              std::vector<std::string>* guessed) {
  std::vector<Word> words;
  for (const std::string& text : texts) {
    Word w{text, DictionaryPronunciations(ps, text)};
    if (w.pronunciations.empty()) {
      if (!options.guess_unknown_words) {
        throw AlignmentError("transcript: word \"" + text + "\" is not in the dictionary " + options.dictionary_path);
      }
      std::vector<std::string> guess = GuessPronunciation(text);
      if (guess.empty()) {
        throw AlignmentError("transcript: word \"" + text +
                             "\": no pronunciation (not in the dictionary, and espeak-ng has none)");
      }
      w.pronunciations.push_back(guess);
      guessed->push_back(text);
    }
    words.push_back(w);
  }
  return words;
}

// One dictionary word per phone: the loop's 39, any other phone the pronunciations use, and the silence.
void AddPhoneWords(ps_decoder_t* ps, const std::vector<Word>& words, const AlignmentOptions& options) {
  std::set<std::string> phones(CmuPhones().begin(), CmuPhones().end());
  for (const Word& w : words) {
    for (const auto& pron : w.pronunciations) phones.insert(pron.begin(), pron.end());
  }
  for (const std::string& p : phones) {
    if (ps_add_word(ps, (kPhonePrefix + p).c_str(), p.c_str(), FALSE) < 0) {
      throw AlignmentError("transcript: phone \"" + p + "\" is not in the acoustic model " + options.model_dir);
    }
  }
  if (ps_add_word(ps, kSilenceWord, "SIL", TRUE) < 0) throw std::runtime_error("pocketsphinx: cannot add silence");
}

// The transcript as a JSGF grammar: each word's pronunciations as alternatives, an optional silence before,
// between and after the words.
std::string AlignmentGrammar(const std::vector<Word>& words) {
  const std::string silence = std::string(" [ ") + kSilenceWord + " ]";
  std::string g = "#JSGF V1.0;\ngrammar align;\npublic <utterance> =" + silence;
  for (const Word& w : words) {
    g += " (";
    for (std::size_t v = 0; v < w.pronunciations.size(); ++v) {
      g += v ? " |" : "";
      for (const std::string& p : w.pronunciations[v]) g += " " + std::string(kPhonePrefix) + p;
    }
    g += " )" + silence;
  }
  return g + ";\n";
}

// Any phone (or silence) after any phone.
std::string LoopGrammar() {
  std::string g = "#JSGF V1.0;\ngrammar loop;\npublic <loop> = ( " + std::string(kSilenceWord);
  for (const std::string& p : CmuPhones()) g += " | " + std::string(kPhonePrefix) + p;
  return g + " )+;\n";
}

// What the two decodings of the utterance give.
struct Decoding {
  std::vector<Word> words;
  std::vector<std::string> guessed;  // words pronounced by espeak-ng's rules
  std::vector<Segment> forced, loop;
  int frames = 0;
  double frame_ms = 10, nats_per_unit = 0;
};

Decoding DecodeBoth(const std::vector<int16>& pcm, const std::vector<std::string>& texts,
                    const AlignmentOptions& options) {
  const std::lock_guard<std::mutex> lock(SphinxMutex());
  Decoder decoder = MakeDecoder(options);
  ps_decoder_t* ps = decoder.get();
  Decoding d;
  d.frame_ms = 1000.0 / cmd_ln_int32_r(ps_get_config(ps), "-frate");
  d.nats_per_unit = std::log(logmath_get_base(ps_get_logmath(ps))) * kScoreShift;
  d.words = LookUpWords(ps, texts, options, &d.guessed);
  AddPhoneWords(ps, d.words, options);
  if (ps_set_jsgf_string(ps, "align", AlignmentGrammar(d.words).c_str()) < 0 ||
      ps_set_jsgf_string(ps, "loop", LoopGrammar().c_str()) < 0) {
    throw std::runtime_error("pocketsphinx: cannot compile the alignment grammar");
  }
  const bool aligned = Decode(ps, "align", pcm);
  d.forced = Segments(ps);
  d.frames = ps_get_n_frames(ps);
  if (!aligned || d.forced.empty()) {
    throw AlignmentError("the transcript does not match the audio (no alignment found)");
  }
  if (Decode(ps, "loop", pcm)) d.loop = Segments(ps);
  return d;
}

// The phonemes, the words and the confidence of the decodings (their phones spelled by `choice`).
void FillAlignment(const Decoding& d, const std::vector<int>& choice, double duration_ms, Alignment* result) {
  auto ms = [&](int frame) { return std::min(duration_ms, frame * d.frame_ms); };
  for (const Segment& s : d.forced) {
    const double start = ms(s.first_frame), end = ms(s.last_frame + 1);
    if (s.phone == "SIL" && !result->phonemes.empty() && result->phonemes.back().phoneme == "SIL") {
      result->phonemes.back().end_ms = end;
    } else if (end > start || result->phonemes.empty()) {
      result->phonemes.push_back({start, end, s.phone});
    }
  }
  // Confidence: forced minus free-loop acoustic score per frame, over the frames of speech (the pauses
  // match in both and say nothing about the words).
  const std::vector<double> forced = FrameScores(d.forced, d.frames), loop = FrameScores(d.loop, d.frames);
  auto difference_nats = [&](int first, int last) {  // mean over frames [first, last]
    double sum = 0;
    int n = 0;
    for (int f = std::max(0, first); f <= last && f < d.frames; ++f, ++n) {
      sum += forced[static_cast<std::size_t>(f)] - loop[static_cast<std::size_t>(f)];
    }
    return n > 0 ? sum / n * d.nats_per_unit : 0.0;
  };
  double speech_sum = 0;
  int speech_frames = 0;
  std::vector<const Segment*> spoken;  // the segments of the words' phones
  for (const Segment& s : d.forced) {
    if (s.phone == "SIL") continue;
    spoken.push_back(&s);
    const int n = std::min(s.last_frame, d.frames - 1) - s.first_frame + 1;
    if (n <= 0) continue;
    speech_sum += difference_nats(s.first_frame, s.last_frame) * n;
    speech_frames += n;
  }
  result->score_per_frame_nats = speech_frames > 0 ? speech_sum / speech_frames : 0;
  result->confidence = std::clamp(
      (result->score_per_frame_nats - kZeroConfidenceScore) / (kFullConfidenceScore - kZeroConfidenceScore), 0.0, 1.0);
  std::size_t p = 0;
  for (std::size_t w = 0; w < d.words.size(); ++w) {
    const std::size_t count = d.words[w].pronunciations[static_cast<std::size_t>(choice[w])].size();
    const Segment& first = *spoken[p];
    const Segment& last = *spoken[p + count - 1];
    p += count;
    result->words.push_back({ms(first.first_frame), ms(last.last_frame + 1), d.words[w].text});
    result->word_scores_nats.push_back(difference_nats(first.first_frame, last.last_frame));
  }
}

std::string Warning(const Alignment& a, const AlignmentOptions& options, const std::vector<std::string>& guessed) {
  std::vector<std::string> warnings;
  if (a.confidence < options.min_confidence) {
    std::ostringstream m;
    m.precision(2);
    m << "low confidence " << a.confidence << " (< " << options.min_confidence
      << "): the transcript may not match the audio (least supported:";
    std::vector<std::size_t> order(a.words.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::sort(order.begin(), order.end(),
              [&](std::size_t x, std::size_t y) { return a.word_scores_nats[x] < a.word_scores_nats[y]; });
    for (std::size_t i = 0; i < order.size() && i < 3; ++i) m << " " << a.words[order[i]].phoneme;
    m << ")";
    warnings.push_back(m.str());
  }
  if (!guessed.empty()) {
    std::string list;
    for (const std::string& g : guessed) list += (list.empty() ? "" : ", ") + g;
    warnings.push_back("not in the dictionary, pronounced by espeak-ng's rules: " + list);
  }
  std::string out;
  for (const std::string& w : warnings) out += (out.empty() ? "" : "; ") + w;
  return out;
}

}  // namespace

Alignment AlignTranscript(const Audio& audio, const std::string& transcript, const AlignmentOptions& options) {
  options.Check();
  const std::vector<std::string> texts = TranscriptWords(transcript);
  if (texts.empty()) throw OptionsError("transcript: no words to align");
  CheckAudio(audio, options);
  const Decoding d = DecodeBoth(ToDecoderPcm(Resample(audio, kDecoderRateHz)), texts, options);
  // Which pronunciation of each word the decoded phones follow; none when the decoder ended before the
  // grammar's end (pocketsphinx then returns its best partial path).
  std::vector<std::string> spoken;
  for (const Segment& s : d.forced) {
    if (s.phone != "SIL") spoken.push_back(s.phone);
  }
  std::vector<int> choice;
  if (!ParseWords(d.words, spoken, &choice)) {
    throw AlignmentError("the transcript does not match the audio (the alignment ends inside the transcript)");
  }
  Alignment result;
  FillAlignment(d, choice, audio.duration_ms(), &result);
  result.warning = Warning(result, options, d.guessed);
  return result;
}

}  // namespace mm
