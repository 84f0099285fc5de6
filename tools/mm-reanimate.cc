// mm-reanimate IMAGE --fit FIT.h5 (--expression LABEL | --viseme V | --coefficients F.json | --neutral) -o OUT.png
// mm-reanimate IMAGE --fit FIT.h5 (--text "..." | --audio WAV (--transcript TXT | --phonemes FILE)) -o OUT.mp4
// mm-reanimate VIDEO --track TRACK.h5 (--text "..." | --audio WAV (...) | --keep-audio) -o OUT.mp4
// A face in a still image with a new mouth, or saying a sentence (seed paper sections 3.2, 3.3 and 4.2); a
// face in a video saying something new (section 4).
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/fit_file.h"
#include "formats/phonemes.h"
#include "formats/sha256.h"
#include "formats/track_file.h"
#include "formats/wav.h"
#include "runtime/model/instance_io.h"
#include "runtime/model/morphable_model.h"
#include "runtime/reanimate/mouth_trajectory.h"
#include "runtime/reanimate/speech_animation.h"
#include "runtime/reanimate/still_reanimator.h"
#include "runtime/reanimate/video_reanimator.h"
#include "runtime/speech/forced_alignment.h"
#include "runtime/speech/phoneme_sets.h"
#include "runtime/speech/text_to_speech.h"
#include "runtime/speech/visemes.h"
#include "runtime/video/frame_strip.h"
#include "runtime/video/media_probe.h"
#include "runtime/video/movie_writer.h"
#include "runtime/video/subprocess.h"
#include "runtime/video/video_reader.h"
#include "tools/cli.h"

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr const char* kUsage =
    "Usage: mm-reanimate IMAGE --fit FIT.h5 (--expression LABEL [--amount A] | --viseme V | --coefficients F.json |\n"
    "                    --neutral) -o OUT.png\n"
    "       mm-reanimate IMAGE --fit FIT.h5 (--text \"...\" | --audio WAV (--transcript TXT | --phonemes FILE))\n"
    "                    -o OUT.mp4 [options]\n"
    "       mm-reanimate VIDEO --track TRACK.h5 (--text \"...\" | --audio WAV (--transcript TXT | --phonemes FILE) |\n"
    "                    --keep-audio) -o OUT.mp4 [options]";
constexpr const char* kDescription =
    R"(Reanimates the face of a fitted image (mm-fit): the fitted person with a new mouth configuration
(eq. 5 of the seed paper, gamma replaced), rendered with the fitted pose, camera and light, coloured with
the image itself where it showed the surface and with the extracted texture or the model's colour
elsewhere (teeth, mouth interior), composited into the image in front of the continued background
(section 3.3: a stripe 15 mm wide outside the face reflected across its contour).

A still (OUT.png): --expression LABEL (one of the model's expression examples, --amount blends it from
the closed mouth), --viseme V (the same for the 15 visemes sil PP FF TH DD kk CH SS nn RR aa E ih oh ou),
--coefficients F.json (gamma from a coefficients file), --neutral (the closed neutral mouth, section 3.2).

A sentence (OUT.mp4, H.264 with AAC sound): --text (espeak-ng speaks it and gives the phonemes' times),
--audio WAV with --transcript TXT (pocketsphinx aligns the words' phonemes to the audio) or with
--phonemes FILE (TSV or Praat TextGrid). Phonemes become visemes, visemes the model's viseme examples at
their times, joined by cosine-shaped keyframe interpolation (the paper) or dominance coarticulation
(--interpolation dominance); 4 sub-frames per frame are averaged for motion blur. Also writes
OUT.strip.png (frames of the sentence) and OUT.visemes.tsv (the timed visemes).

A video (VIDEO: .mp4, .mov, .mkv, .avi, .webm, or anything ffprobe reads as a video) with its track
(mm-track; made from this video and this model): the new mouths of --text or --audio replace the tracked
ones, added to the tracked person's neutral face at each frame and rendered with each frame's pose and the
clip's light over the frame (section 4). Pixels the tracked face covered and the new one does not are
copied from the nearest frame within 10 either way that shows background there (this assumes a static
camera and background), else continued (section 3.3). Frames the tracker lost are left as they are. The
output has the video's frame rate and lasts as long as the speech (when the speech is longer than the
video, the last frame is held while the mouth goes on). --keep-audio re-renders the tracked mouths with the
video's own sound: a check that tracking and rendering are faithful.)";
constexpr const char* kFooter = "Exit status: 0 on success, 1 on bad input, 2 on bad usage.";

struct ReanimateCommand {
  std::vector<std::string> images;
  std::string fit_path, model_path, output;
  // Video.
  std::string track_path;
  bool keep_audio = false, video = false;
  // Still.
  std::string expression, viseme, coefficients;
  double amount = 1;
  bool neutral = false;
  // Sentence.
  std::string text, audio, transcript, phonemes, strip, visemes_out, voice = "en-us", interpolation = "keyframes";
  double fps = 25;
  int supersampling = 4, rate_wpm = 175;
  bool rest_neutral = false;
  // Both.
  bool no_continuation = false, no_image_detail = false, quiet = false;
};

bool EndsWith(const std::string& text, const std::string& suffix) {
  return text.size() >= suffix.size() && text.compare(text.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string WithoutExtension(const std::string& path) {
  const fs::path p(path);
  return (p.parent_path() / p.stem()).string();
}

void Parse(mm::cli::Parser& parser, ReanimateCommand& c) {
  parser.Group("Inputs");
  parser.Positionals("IMAGE", &c.images);
  parser.Text("--fit", &c.fit_path, "FIT.h5", "the image's fit (mm-fit; required for an image)");
  parser.Text("--track", &c.track_path, "TRACK.h5", "the video's track (mm-track; required for a video)");
  parser.Text("--model", &c.model_path, "MODEL.h5", "the model (default: the one the fit or track file names)");
  parser.Group("A still with a new mouth (OUT.png)");
  parser.Text("--expression", &c.expression, "LABEL", "one of the model's labelled expressions (mm-inspect MODEL)");
  parser.Number("--amount", &c.amount, "A", "with --expression/--viseme: neutral + A (example - neutral), default 1");
  parser.Text("--viseme", &c.viseme, "V", "one of the 15 visemes: sil PP FF TH DD kk CH SS nn RR aa E ih oh ou");
  parser.Text("--coefficients", &c.coefficients, "F.json", "gamma from a coefficients file (its \"expression\")");
  parser.Flag("--neutral", &c.neutral, "the closed neutral mouth (section 3.2)");
  parser.Group("A sentence (OUT.mp4)");
  parser.Text("--text", &c.text, "\"...\"", "espeak-ng speaks it");
  parser.Text("--audio", &c.audio, "WAV", "recorded speech (with --transcript or --phonemes)");
  parser.Text("--transcript", &c.transcript, "TXT", "the words of --audio (aligned with pocketsphinx)");
  parser.Text("--phonemes", &c.phonemes, "FILE", "timed phonemes of --audio (TSV or Praat TextGrid)");
  parser.Text("--voice", &c.voice, "NAME", "espeak-ng voice (default en-us)");
  parser.Int("--rate", &c.rate_wpm, mm::cli::IntegersFrom(80, 450), "WPM", "espeak-ng words per minute (default 175)");
  parser.Number("--fps", &c.fps, "FPS", "frames per second (default 25; a video keeps its own)");
  parser.Int("--supersampling", &c.supersampling, mm::cli::IntegersFrom(1, 16), "N",
             "sub-frames per frame for motion blur (default 4, the paper's)");
  parser.Text("--interpolation", &c.interpolation, "NAME",
              "keyframes (default: the paper's cosine keyframes) or dominance (Cohen-Massaro coarticulation)");
  parser.Flag("--rest-neutral", &c.rest_neutral,
              "between words the closed neutral mouth (default: the mouth as fitted in the image; a video: always)");
  parser.Text("--strip", &c.strip, "FILE.png", "frames of the sentence (default OUT.strip.png)");
  parser.Text("--visemes-out", &c.visemes_out, "FILE.tsv", "the timed visemes (default OUT.visemes.tsv)");
  parser.Group("A video (OUT.mp4)");
  parser.Flag("--keep-audio", &c.keep_audio,
              "the tracked mouths and the video's own sound (instead of --text or --audio): a check of the track");
  parser.Group("Both");
  parser.Text("-o,--output", &c.output, "OUT.png|OUT.mp4", "the reanimated image or video (required)");
  parser.Flag("--no-continuation", &c.no_continuation, "no background continuation (section 3.3)");
  parser.Flag("--no-image-detail", &c.no_image_detail,
              "colour the face with the per-vertex extracted texture only (the paper), not the image's pixels");
  parser.Flag("-q,--quiet", &c.quiet, "no progress line");
}

bool IsSentence(const ReanimateCommand& c) { return !c.text.empty() || !c.audio.empty() || !c.phonemes.empty(); }

std::string LowerExtension(const std::string& path) {
  std::string e = fs::path(path).extension().string();
  for (char& ch : e) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return e;
}

// A video by its extension, an image by its, else what ffprobe says (a video stream of more than one frame).
bool IsVideoFile(const std::string& path) {
  const std::string e = LowerExtension(path);
  for (const char* v : {".mp4", ".m4v", ".mov", ".mkv", ".avi", ".webm", ".mpg", ".mpeg", ".ogv"}) {
    if (e == v) return true;
  }
  for (const char* i : {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".ppm", ".pgm", ".exr"}) {
    if (e == i) return false;
  }
  if (!fs::is_regular_file(path)) return false;
  try {
    const mm::MediaInfo info = mm::ProbeMedia(path, "ffprobe", false);
    return info.has_video() && info.video_frames != 1 && info.video_duration_s > 0;
  } catch (const mm::FormatError&) {
    return false;  // not media: read as an image (which says what is wrong)
  }
}

void CheckVideoCommand(const mm::cli::Parser& parser, ReanimateCommand& c) {
  if (c.track_path.empty()) throw parser.Error("a video needs --track TRACK.h5 (mm-track)");
  if (!c.fit_path.empty()) throw parser.Error("--fit is for an image; a video takes --track");
  if (!c.expression.empty() || !c.viseme.empty() || !c.coefficients.empty() || c.neutral) {
    throw parser.Error(
        "a video says something: --text, --audio or --keep-audio (not --expression, --viseme, "
        "--coefficients, --neutral)");
  }
  const int sources = !c.text.empty() + !c.audio.empty() + c.keep_audio;
  if (sources == 0 && c.phonemes.empty()) throw parser.Error("say what to do: --text, --audio or --keep-audio");
  if (sources > 1) throw parser.Error("--text, --audio and --keep-audio exclude each other");
}

void CheckCommand(const mm::cli::Parser& parser, ReanimateCommand& c) {
  if (c.images.size() != 1)
    throw parser.Error("give exactly one IMAGE or VIDEO (found " + std::to_string(c.images.size()) + ")");
  c.video = !c.track_path.empty() || IsVideoFile(c.images[0]);
  if (c.video) {
    CheckVideoCommand(parser, c);
    if (!EndsWith(c.output, ".mp4")) throw parser.Error("--output: \"" + c.output + "\" must end in .mp4 for a video");
    if (c.keep_audio) {
      if (c.strip.empty()) c.strip = WithoutExtension(c.output) + ".strip.png";
      return;
    }
  } else if (c.keep_audio) {
    throw parser.Error("--keep-audio is for a video (with --track)");
  }
  if (!c.video && c.fit_path.empty()) throw parser.Error("no --fit given");
  if (c.output.empty()) throw parser.Error("no --output given");
  const int stills = !c.expression.empty() + !c.viseme.empty() + !c.coefficients.empty() + c.neutral;
  const int sentences = !c.text.empty() + !c.audio.empty();
  if (stills + sentences == 0 && c.phonemes.empty()) {
    throw parser.Error("say what to do: --expression, --viseme, --coefficients, --neutral, --text or --audio");
  }
  if (stills > 1) throw parser.Error("--expression, --viseme, --coefficients and --neutral exclude each other");
  if (stills > 0 && (sentences > 0 || !c.phonemes.empty())) {
    throw parser.Error(
        "a still (--expression, --viseme, --coefficients, --neutral) or a sentence (--text, --audio), not both");
  }
  if (IsSentence(c)) {
    if (!EndsWith(c.output, ".mp4"))
      throw parser.Error("--output: \"" + c.output + "\" must end in .mp4 for a sentence");
    if (!c.text.empty() && !c.audio.empty()) throw parser.Error("--text and --audio exclude each other");
    if (!c.audio.empty() && c.transcript.empty() == c.phonemes.empty()) {
      throw parser.Error("--audio needs exactly one of --transcript and --phonemes");
    }
    if (!c.phonemes.empty() && c.audio.empty()) throw parser.Error("--phonemes needs --audio (the speech it times)");
    if (!c.transcript.empty() && c.audio.empty()) throw parser.Error("--transcript needs --audio");
    if (c.text.find_first_not_of(" \t\r\n") == std::string::npos && c.audio.empty()) {
      throw parser.Error("--text is empty");
    }
    if (!(c.fps >= 1 && c.fps <= 120)) throw parser.Error("--fps " + std::to_string(c.fps) + ": must be in 1..120");
    mm::cli::CheckUsage([&] { return mm::ParseMouthInterpolation(c.interpolation); }, "--interpolation: ");
    if (c.strip.empty()) c.strip = WithoutExtension(c.output) + ".strip.png";
    if (c.visemes_out.empty()) c.visemes_out = WithoutExtension(c.output) + ".visemes.tsv";
  } else if (!EndsWith(c.output, ".png")) {
    throw parser.Error("--output: \"" + c.output + "\" must end in .png for a still");
  }
  if (!(std::isfinite(c.amount))) throw parser.Error("--amount must be finite");
}

// The fit's model: --model or the path the fit names; its SHA-256 must be the fit's.
mm::MorphableModel LoadModel(const ReanimateCommand& c, const mm::FitFile& fit) {
  const std::string path = c.model_path.empty() ? fit.model_path : c.model_path;
  if (path.empty()) throw mm::FormatError(c.fit_path, "/model/path", "the model's path (or --model)", "none");
  if (!fs::is_regular_file(path)) {
    throw mm::FormatError(path, "file", "the model the fit was made with (give it with --model)", "no such file");
  }
  if (!fit.model_sha256.empty()) {
    const std::string sha = mm::Sha256FileHex(path);
    if (sha != fit.model_sha256) {
      throw mm::FormatError(c.fit_path, "/model/sha256", "the SHA-256 of " + path + " (" + sha.substr(0, 12) + "...)",
                            fit.model_sha256.substr(0, 12) + "...: the fit was made with another model");
    }
  }
  return mm::MorphableModel::Load(path);
}

Eigen::VectorXf StillGamma(const ReanimateCommand& c, const mm::MorphableModel& model) {
  if (c.neutral) return mm::NeutralMouth(model);
  if (!c.expression.empty()) return mm::ExpressionMouth(model, c.expression, c.amount);
  if (!c.viseme.empty()) {
    if (mm::VisemeId(c.viseme) < 0) {
      throw mm::OptionsError("--viseme \"" + c.viseme +
                             "\": not one of the 15 visemes sil PP FF TH DD kk CH SS nn RR aa E ih oh ou");
    }
    return mm::ExpressionMouth(model, c.viseme, c.amount);
  }
  const mm::Coefficients coefficients = mm::ReadCoefficientsJson(c.coefficients);
  if (coefficients.expression.size() != model.num_expression()) {
    throw mm::FormatError(c.coefficients, "expression",
                          std::to_string(model.num_expression()) + " coefficients (the model's)",
                          std::to_string(coefficients.expression.size()));
  }
  return coefficients.expression;
}

// The utterance: its audio (a WAV for the movie) and timed phonemes.
struct Utterance {
  mm::Audio audio;
  std::vector<mm::TimedPhoneme> phonemes;
  std::string source;  // for the summary
};

Utterance Speak(const ReanimateCommand& c) {
  Utterance u;
  if (!c.text.empty()) {
    mm::TextToSpeechOptions tts;
    tts.voice = c.voice;
    tts.rate_wpm = c.rate_wpm;
    mm::SynthesizedSpeech speech = mm::SynthesizeText(c.text, tts);
    // 0.25 s of silence first, so that the face is at rest before she speaks (espeak-ng starts at once).
    constexpr double kLeadMs = 250;
    u.audio = std::move(speech.audio);
    u.audio.samples.insert(u.audio.samples.begin(), static_cast<std::size_t>(kLeadMs * u.audio.sample_rate_hz / 1000),
                           0.0f);
    u.phonemes = std::move(speech.phonemes);
    for (mm::TimedPhoneme& p : u.phonemes) p.start_ms += kLeadMs, p.end_ms += kLeadMs;
    u.source = "espeak-ng";
    return u;
  }
  u.audio = mm::ReadWav(c.audio);
  if (!c.phonemes.empty()) {
    u.phonemes = mm::ReadPhonemes(c.phonemes);
    u.source = c.phonemes;
    return u;
  }
  std::ifstream in(c.transcript);
  if (!in) throw mm::FormatError(c.transcript, "file", "a readable transcript", "cannot open it");
  std::stringstream words;
  words << in.rdbuf();
  const mm::Alignment alignment = mm::AlignTranscript(u.audio, words.str(), mm::AlignmentOptions());
  if (!alignment.warning.empty()) std::cerr << "mm-reanimate: warning: " << alignment.warning << "\n";
  u.phonemes = alignment.phonemes;
  std::ostringstream s;
  s << "pocketsphinx alignment (confidence " << std::fixed << std::setprecision(2) << alignment.confidence << ")";
  u.source = s.str();
  return u;
}

int RunStill(const ReanimateCommand& c, const mm::FitFile& fit, const mm::MorphableModel& model, const cv::Mat& image,
             const mm::StillReanimationOptions& options) {
  const Eigen::VectorXf gamma = StillGamma(c, model);
  mm::StillReanimator reanimator(model, fit, image, options);
  reanimator.SetMotionRange({gamma});
  cv::Mat out;
  reanimator.RenderFrame(gamma, &out);
  mm::WritePngAtomically(out, c.output);
  std::cout << "mm-reanimate: wrote " << c.output << " (" << out.cols << " x " << out.rows << " px; background stripe "
            << std::fixed << std::setprecision(1) << reanimator.stripe_width_px() << " px = " << options.stripe_width_mm
            << " mm)\n";
  return mm::cli::kExitOk;
}

int RunSentence(const ReanimateCommand& c, const mm::FitFile& fit, const mm::MorphableModel& model,
                const cv::Mat& image, const mm::StillReanimationOptions& still_options) {
  const auto t0 = Clock::now();
  const Utterance u = Speak(c);
  if (u.audio.samples.empty()) throw mm::OptionsError("the speech has no audio samples");
  const double duration_ms = 1000.0 * static_cast<double>(u.audio.samples.size()) / u.audio.sample_rate_hz;
  const std::vector<mm::VisemeKey> keys = mm::PhonemesToVisemes(u.phonemes, mm::VisemeOptions());
  if (keys.empty()) throw mm::OptionsError("the speech has no phonemes to animate");
  const auto t1 = Clock::now();

  mm::SpeechAnimationOptions options;
  options.fps = c.fps;
  options.supersampling = c.supersampling;
  options.trajectory.method = mm::ParseMouthInterpolation(c.interpolation);
  const std::vector<mm::TimedViseme> visemes = mm::TimedVisemes(keys);
  mm::StillReanimator reanimator(model, fit, image, still_options);
  const Eigen::VectorXf rest = c.rest_neutral ? mm::NeutralMouth(model) : reanimator.fitted_gamma();
  const mm::MouthTrajectory trajectory(mm::SpeechMouthTargets(model, visemes, rest, duration_ms, options),
                                       options.trajectory);
  // Every mouth of the sentence is a convex combination of its targets: only what they move is rendered.
  reanimator.SetMotionRange(trajectory.Mouths());
  const auto t2 = Clock::now();

  // The audio next to the movie, for the muxer.
  const std::string wav = WithoutExtension(c.output) + ".speech.wav";
  mm::WriteWav(u.audio, wav);
  mm::MovieOptions movie_options;
  movie_options.fps = c.fps;
  movie_options.preset = "superfast";  // 167 against veryfast's 132 fps at 640 x 480 (docs/VIDEO.md), about 2x the file
  mm::MovieWriter movie(c.output, image.cols, image.rows, movie_options);
  const int frames = mm::FrameCount(duration_ms, c.fps);
  // The strip shows the face: the region frames change, grown by half its size (the whole image when the
  // region is most of it).
  const cv::Rect region = reanimator.region();
  cv::Rect strip_box(region.x - region.width / 2, region.y - region.height / 2, 2 * region.width, 2 * region.height);
  strip_box &= cv::Rect(0, 0, image.cols, image.rows);
  if (strip_box.area() == 0) strip_box = cv::Rect(0, 0, image.cols, image.rows);
  std::vector<cv::Mat> strip_frames;
  std::vector<std::string> captions;
  const int strip_every = std::max(1, frames / 12);
  double render_s = 0, encode_s = 0;
  cv::Mat frame;
  std::vector<Eigen::VectorXf> gammas(static_cast<std::size_t>(c.supersampling));
  Clock::time_point last_progress = Clock::now() - std::chrono::seconds(1);  // the progress line, 4 times a second
  mm::cli::Progress progress;
  for (int f = 0; f < frames; ++f) {
    const std::vector<double> times = mm::SubframeTimesMs(f, c.fps, c.supersampling);
    for (std::size_t s = 0; s < times.size(); ++s) trajectory.At(times[s], &gammas[s]);
    const auto r0 = Clock::now();
    reanimator.RenderBlurred(gammas, &frame);
    const auto r1 = Clock::now();
    movie.AddFrame(frame);
    const auto r2 = Clock::now();
    render_s += std::chrono::duration<double>(r1 - r0).count();
    encode_s += std::chrono::duration<double>(r2 - r1).count();
    if (f % strip_every == 0 && strip_frames.size() < 12) {
      strip_frames.push_back(frame(strip_box).clone());
      std::ostringstream caption;
      const double t_ms = 1000.0 * (f + 0.5) / c.fps;
      // The viseme whose key is nearest, within 80 ms (else the rest pose).
      std::string nearest = "rest";
      double best = 80;
      for (const mm::TimedViseme& v : visemes) {
        if (std::abs(v.key_ms - t_ms) < best) best = std::abs(v.key_ms - t_ms), nearest = v.label;
      }
      caption << std::fixed << std::setprecision(2) << t_ms / 1000 << " s " << nearest;
      captions.push_back(caption.str());
    }
    if (!c.quiet && (f + 1 == frames || std::chrono::duration<double>(Clock::now() - last_progress).count() > 0.25)) {
      last_progress = Clock::now();
      const double elapsed = std::chrono::duration<double>(Clock::now() - t2).count();
      std::ostringstream line;
      line << "mm-reanimate: frame " << f + 1 << "/" << frames << " (" << std::fixed << std::setprecision(1)
           << (f + 1) / std::max(elapsed, 1e-9) << " fps)";
      progress.Update(line.str());
    }
  }
  progress.Done();
  const auto m0 = Clock::now();
  movie.Finish(wav);
  const auto m1 = Clock::now();
  std::error_code ignored;
  fs::remove(wav, ignored);
  mm::WritePngAtomically(mm::MakeFrameStrip(strip_frames, 6, std::min(240, strip_box.width), captions), c.strip);
  mm::WriteVisemesTsv(keys, c.visemes_out);

  auto seconds = [](Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); };
  std::cout << std::fixed << std::setprecision(2) << "mm-reanimate: wrote " << c.output << " (" << frames
            << " frames at " << c.fps << " fps, " << duration_ms / 1000 << " s of speech from " << u.source << ", "
            << keys.size() << " visemes, " << mm::MouthInterpolationName(options.trajectory.method) << ")\n"
            << "  speech " << seconds(t0, t1) << " s, set-up " << seconds(t1, t2) << " s, rendering " << render_s
            << " s (" << frames / std::max(render_s, 1e-9) << " fps, " << c.supersampling
            << " sub-frames each), encoding " << encode_s + seconds(m0, m1) << " s\n"
            << "  strip " << c.strip << ", visemes " << c.visemes_out << "\n";
  return mm::cli::kExitOk;
}

// The track must belong to the video (its size and SHA-256) and its model to the model file.
void CheckTrackSources(const ReanimateCommand& c, const mm::TrackFile& track, const std::string& model_path) {
  const std::string video = c.images[0];
  const auto bytes = static_cast<std::int64_t>(fs::file_size(video));
  auto short_sha = [](const std::string& sha) { return sha.substr(0, 12) + "..."; };
  std::string sha;
  if (bytes == track.video_bytes) sha = mm::Sha256FileHex(video);
  if (bytes != track.video_bytes || sha != track.video_sha256) {
    throw mm::FormatError(c.track_path, "/video",
                          "the track of " + video + " (" + std::to_string(bytes) + " bytes" +
                              (sha.empty() ? "" : ", SHA-256 " + short_sha(sha)) + ")",
                          fs::path(c.track_path).filename().string() + " was made from another video (" +
                              track.video_path + ", " + std::to_string(track.video_bytes) + " bytes, SHA-256 " +
                              short_sha(track.video_sha256) + ")");
  }
  const std::string model_sha = mm::Sha256FileHex(model_path);
  if (model_sha != track.model_sha256) {
    throw mm::FormatError(c.track_path, "/model/sha256",
                          "the SHA-256 of " + model_path + " (" + short_sha(model_sha) + ")",
                          short_sha(track.model_sha256) + ": the track was made with another model");
  }
}

// The video's own sound as a WAV (for --keep-audio); false when it has none.
bool ExtractAudio(const std::string& video, const std::string& wav) {
  const mm::MediaInfo info = mm::ProbeMedia(video, "ffprobe", false);
  if (!info.has_audio()) return false;
  const mm::ProcessResult r = mm::RunProcess({"ffmpeg", "-nostdin", "-v", "error", "-y", "-i", mm::FileUrl(video),
                                              "-map", "0:a:0", "-vn", "-c:a", "pcm_s16le", mm::FileUrl(wav)},
                                             "ffmpeg");
  if (!r.ok()) throw mm::FormatError(video, "audio", "a sound track ffmpeg can extract", r.Describe());
  return true;
}

// What a video is to say: new speech (its audio as a WAV, its visemes and mouth trajectory) or, with
// --keep-audio, the tracked mouths with the video's own sound.
struct VideoSpeech {
  Utterance utterance;
  std::vector<mm::VisemeKey> keys;
  std::vector<mm::TimedViseme> visemes;
  std::unique_ptr<mm::MouthTrajectory> trajectory;
  mm::SpeechAnimationOptions options;
  std::string wav;  // "" for a silent movie
  int frames = 0;   // output frames
};

VideoSpeech PrepareVideoSpeech(const ReanimateCommand& c, const mm::TrackFile& track, const mm::MorphableModel& model) {
  VideoSpeech v;
  const auto video_frames = static_cast<int>(track.frames.size());
  v.options.fps = track.fps;
  v.options.supersampling = c.supersampling;
  v.options.trajectory.method = mm::ParseMouthInterpolation(c.interpolation);
  v.wav = WithoutExtension(c.output) + ".speech.wav";
  v.frames = video_frames;
  if (c.keep_audio) {
    if (!ExtractAudio(c.images[0], v.wav)) v.wav.clear();
    v.utterance.source = v.wav.empty() ? "no sound (the video has none)" : "the video's own sound";
    return v;
  }
  v.utterance = Speak(c);
  const mm::Audio& audio = v.utterance.audio;
  if (audio.samples.empty()) throw mm::OptionsError("the speech has no audio samples");
  const double duration_ms = 1000.0 * static_cast<double>(audio.samples.size()) / audio.sample_rate_hz;
  v.keys = mm::PhonemesToVisemes(v.utterance.phonemes, mm::VisemeOptions());
  if (v.keys.empty()) throw mm::OptionsError("the speech has no phonemes to animate");
  v.visemes = mm::TimedVisemes(v.keys);
  // Between words the closed neutral mouth (section 3.2): the tracked mouth would repeat the old speech.
  v.trajectory = std::make_unique<mm::MouthTrajectory>(
      mm::SpeechMouthTargets(model, v.visemes, mm::NeutralMouth(model), duration_ms, v.options), v.options.trajectory);
  v.frames = mm::FrameCount(duration_ms, track.fps);
  mm::WriteWav(audio, v.wav);
  if (v.frames > video_frames) {
    std::cerr << "mm-reanimate: the speech (" << std::fixed << std::setprecision(2) << duration_ms / 1000
              << " s) is longer than the video (" << video_frames / track.fps
              << " s): its last frame is held for the last " << (v.frames - video_frames) / track.fps
              << " s while the mouth goes on\n";
  }
  return v;
}

// The strip's frames and captions, and what the frames did.
struct VideoRun {
  std::vector<cv::Mat> strip_frames;
  std::vector<std::string> captions;
  cv::Rect strip_box;
  int lost = 0, revealed = 0, from_neighbours = 0, continued = 0;
  double decode_s = 0, encode_s = 0;
};

// Adds frames to the reanimator until `frame` can be rendered.
void FeedFrames(const ReanimateCommand& c, int frame, int video_frames, mm::VideoReader* video,
                mm::VideoReanimator* reanimator, VideoRun* run) {
  cv::Mat in;
  while (!reanimator->CanRender(frame)) {
    const auto d0 = Clock::now();
    const bool more = reanimator->frames_added() < video_frames && video->Read(&in);
    run->decode_s += std::chrono::duration<double>(Clock::now() - d0).count();
    if (more) {
      reanimator->AddFrame(in);
    } else if (reanimator->frames_added() < video_frames) {
      throw mm::FormatError(c.images[0], "frames", std::to_string(video_frames) + " frames (the track's)",
                            std::to_string(reanimator->frames_added()) + " that could be decoded");
    } else {
      reanimator->EndOfVideo();
    }
  }
}

void AddToStrip(const cv::Mat& out, int f, const VideoSpeech& v, const mm::VideoFrameReport& report, bool keep_audio,
                VideoRun* run) {
  run->strip_frames.push_back(out.clone());
  if (!report.passed_through) {
    run->strip_box = run->strip_box.area() == 0 ? report.region : (run->strip_box | report.region);
  }
  const double t_ms = 1000.0 * (f + 0.5) / v.options.fps;
  // The viseme whose key is nearest, within 80 ms (else the rest pose).
  std::string nearest = keep_audio ? "tracked" : "rest";
  double best = 80;
  for (const mm::TimedViseme& viseme : v.visemes) {
    if (std::abs(viseme.key_ms - t_ms) < best) best = std::abs(viseme.key_ms - t_ms), nearest = viseme.label;
  }
  if (report.passed_through) nearest = "lost";
  std::ostringstream caption;
  caption << std::fixed << std::setprecision(2) << t_ms / 1000 << " s " << nearest;
  run->captions.push_back(caption.str());
}

VideoRun ReanimateFrames(const ReanimateCommand& c, const mm::TrackFile& track, const VideoSpeech& v,
                         mm::VideoReader* video, mm::VideoReanimator* reanimator, mm::MovieWriter* movie) {
  VideoRun run;
  const auto video_frames = static_cast<int>(track.frames.size());
  const int strip_every = std::max(1, v.frames / 12);
  cv::Mat out;
  std::vector<Eigen::VectorXf> gammas(static_cast<std::size_t>(c.keep_audio ? 1 : c.supersampling));
  Clock::time_point last_progress = Clock::now() - std::chrono::seconds(1);  // the progress line, 4 times a second
  mm::cli::Progress progress;
  const auto r0 = Clock::now();
  for (int f = 0; f < v.frames; ++f) {
    const int source = std::min(f, video_frames - 1);  // past the video's end: its last frame, held
    FeedFrames(c, source, video_frames, video, reanimator, &run);
    if (c.keep_audio) {
      gammas[0] = reanimator->TrackedGamma(source);
    } else {
      const std::vector<double> times = mm::SubframeTimesMs(f, v.options.fps, c.supersampling);
      for (std::size_t s = 0; s < times.size(); ++s) v.trajectory->At(times[s], &gammas[s]);
    }
    reanimator->Render(source, gammas, &out);
    const mm::VideoFrameReport& report = reanimator->last_report();
    run.lost += report.passed_through && f == source;
    run.revealed += report.revealed_px, run.from_neighbours += report.from_neighbours_px;
    run.continued += report.continued_px;
    const auto e0 = Clock::now();
    movie->AddFrame(out);
    run.encode_s += std::chrono::duration<double>(Clock::now() - e0).count();
    if (f % strip_every == 0 && run.strip_frames.size() < 12) AddToStrip(out, f, v, report, c.keep_audio, &run);
    if (!c.quiet && (f + 1 == v.frames || std::chrono::duration<double>(Clock::now() - last_progress).count() > 0.25)) {
      last_progress = Clock::now();
      const double elapsed = std::chrono::duration<double>(Clock::now() - r0).count();
      std::ostringstream line;
      line << "mm-reanimate: frame " << f + 1 << "/" << v.frames << " (" << std::fixed << std::setprecision(1)
           << (f + 1) / std::max(elapsed, 1e-9) << " fps)";
      progress.Update(line.str());
    }
  }
  progress.Done();
  return run;
}

int RunVideo(const ReanimateCommand& c, const mm::StillReanimationOptions& still_options) {
  const auto t0 = Clock::now();
  const std::string& video_path = c.images[0];
  mm::CheckReadableFile(video_path);
  const mm::TrackFile track = mm::ReadTrackFile(c.track_path);
  const std::string model_path = c.model_path.empty() ? track.model_path : c.model_path;
  if (!fs::is_regular_file(model_path)) {
    throw mm::FormatError(model_path, "file", "the model the track was made with (give it with --model)",
                          "no such file");
  }
  CheckTrackSources(c, track, model_path);
  const mm::MorphableModel model = mm::MorphableModel::Load(model_path);
  mm::VideoReader video(video_path);
  if (video.width() != track.width || video.height() != track.height) {
    throw mm::FormatError(video_path, "frame size",
                          std::to_string(track.width) + " x " + std::to_string(track.height) + " px (the track's)",
                          std::to_string(video.width()) + " x " + std::to_string(video.height()) + " px");
  }
  const auto video_frames = static_cast<int>(track.frames.size());
  const VideoSpeech v = PrepareVideoSpeech(c, track, model);
  const auto t1 = Clock::now();

  mm::VideoReanimationOptions reanimation;
  reanimation.still = still_options;
  reanimation.neck_damping_mm = 60;  // the neck's cut stays where the track has it (video_reanimator.h)
  mm::VideoReanimator reanimator(model, track, reanimation);
  mm::MovieOptions movie_options;
  movie_options.fps = track.fps;
  movie_options.preset = "superfast";  // as the sentence mode
  mm::MovieWriter movie(c.output, track.width, track.height, movie_options);
  VideoRun run = ReanimateFrames(c, track, v, &video, &reanimator, &movie);
  const auto m0 = Clock::now();
  movie.Finish(v.wav);
  const auto m1 = Clock::now();
  if (!v.wav.empty()) {
    std::error_code ignored;
    fs::remove(v.wav, ignored);
  }
  // The strip: the frames around the faces (their boxes grown by half), or whole when none was rendered.
  cv::Rect box = run.strip_box;
  box = box.area() == 0
            ? cv::Rect(0, 0, track.width, track.height)
            : cv::Rect(box.x - box.width / 4, box.y - box.height / 4, box.width * 3 / 2, box.height * 3 / 2) &
                  cv::Rect(0, 0, track.width, track.height);
  for (cv::Mat& frame : run.strip_frames) frame = frame(box).clone();
  mm::WritePngAtomically(mm::MakeFrameStrip(run.strip_frames, 6, std::min(240, box.width), run.captions), c.strip);
  if (!c.keep_audio) mm::WriteVisemesTsv(v.keys, c.visemes_out);

  auto seconds = [](Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); };
  const mm::VideoReanimator::Timings& t = reanimator.timings();
  const double reanimate_s = t.tracked_render_s + t.render_s + t.compose_s + t.background_s;
  const int held = std::max(0, v.frames - video_frames);
  std::cout << std::fixed << std::setprecision(2) << "mm-reanimate: wrote " << c.output << " (" << v.frames
            << " frames at " << track.fps << " fps from " << video_path << ", " << v.utterance.source;
  if (!c.keep_audio) {
    std::cout << ", " << v.keys.size() << " visemes, " << mm::MouthInterpolationName(v.options.trajectory.method);
  }
  std::cout << ")\n"
            << "  frames: " << v.frames - run.lost << " reanimated"
            << (held > 0 ? " (" + std::to_string(held) + " of them the last frame held)" : "") << ", " << run.lost
            << " passed through (lost by the tracker); revealed background " << run.revealed
            << " px: " << run.from_neighbours << " from neighbouring frames, " << run.continued << " continued\n"
            << "  set-up " << seconds(t0, t1) << " s, decoding " << run.decode_s << " s, reanimation " << reanimate_s
            << " s CPU (" << v.frames / std::max(reanimate_s, 1e-9) << " fps; " << t.subframes
            << " renders of new faces), encoding " << run.encode_s + seconds(m0, m1) << " s\n"
            << "  strip " << c.strip << (c.keep_audio ? "" : ", visemes " + c.visemes_out) << "\n";
  return mm::cli::kExitOk;
}

int Run(const std::vector<std::string>& args) {
  ReanimateCommand c;
  mm::cli::Parser parser("mm-reanimate", kUsage, kDescription, kFooter);
  Parse(parser, c);
  if (!parser.Parse(args)) return mm::cli::kExitOk;
  CheckCommand(parser, c);
  // Fail before the work when an output cannot be written.
  for (const std::string* path : {&c.output, &c.strip}) {
    if (!path->empty()) mm::CheckOutputWritable(*path);
  }
  mm::StillReanimationOptions still_options;
  still_options.continue_background = !c.no_continuation;
  still_options.image_detail = !c.no_image_detail;

  if (c.video) return RunVideo(c, still_options);
  const cv::Mat image = mm::ReadImageFile(c.images[0]);
  const mm::FitFile fit = mm::ReadFitFile(c.fit_path);
  if (fit.image_width > 0 && (fit.image_width != image.cols || fit.image_height != image.rows)) {
    throw mm::FormatError(
        c.images[0], "image size",
        std::to_string(fit.image_width) + " x " + std::to_string(fit.image_height) + " px (the fitted image's)",
        std::to_string(image.cols) + " x " + std::to_string(image.rows) + " px");
  }
  const mm::MorphableModel model = LoadModel(c, fit);
  return IsSentence(c) ? RunSentence(c, fit, model, image, still_options)
                       : RunStill(c, fit, model, image, still_options);
}

}  // namespace

int main(int argc, char** argv) { return mm::cli::RunMain("mm-reanimate", argc, argv, Run); }
