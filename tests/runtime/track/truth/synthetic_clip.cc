#include "tests/runtime/track/truth/synthetic_clip.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/options.h"
#include "formats/units.h"
#include "runtime/fit/fit_terms.h"
#include "runtime/model/instance_io.h"
#include "runtime/reanimate/mouth_trajectory.h"
#include "runtime/render/camera.h"
#include "runtime/speech/visemes.h"
#include "runtime/video/movie_writer.h"
#include "tests/runtime/fit/fit_scene.h"

namespace mm::track_truth {

namespace {

constexpr const char* kTruthFormat = "mm-track-truth";
constexpr int kTruthMajor = 1, kTruthMinor = 0;

// Independent random streams of a clip, so that one option never shifts another's draws.
enum Stream : std::uint64_t { kIdentity = 1, kCutIdentity, kMotion, kCutMotion, kBackground, kNoise = 1000 };

// SplitMix64 (reproducible on every platform).
std::uint64_t Mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}
std::uint64_t Derive(std::uint64_t seed, std::uint64_t stream) { return Mix(Mix(seed) ^ Mix(stream + 0x51ed2701)); }

class Uniforms {
 public:
  explicit Uniforms(std::uint64_t seed) : state_(seed) {}
  double Next(double lo, double hi) {
    state_ = Mix(state_);
    return lo + (hi - lo) * static_cast<double>(state_ >> 11) * 0x1.0p-53;
  }

 private:
  std::uint64_t state_;
};

// One smooth signal of the head motion: three sinusoids, normalised over the clip's frames to a largest
// |value| of 1 (zero amplitude stays zero).
struct Wave {
  double weight[3], period_s[3], phase[3];
  double scale = 1;
  double Raw(double t_s) const {
    double v = 0;
    for (int k = 0; k < 3; ++k) v += weight[k] * std::sin(2 * kPi * t_s / period_s[k] + phase[k]);
    return v;
  }
};

Wave MakeWave(Uniforms* u, const SyntheticClipOptions& o, const std::vector<double>& times_s) {
  Wave w;
  for (int k = 0; k < 3; ++k) {
    w.weight[k] = u->Next(0.5, 1.0);
    w.period_s[k] = u->Next(o.min_period_s, o.max_period_s);
    w.phase[k] = u->Next(0, 2 * kPi);
  }
  double peak = 0;
  for (double t : times_s) peak = std::max(peak, std::abs(w.Raw(t)));
  w.scale = peak > 0 ? 1 / peak : 0;
  return w;
}

// Six waves: pitch, yaw, roll, x, y, z.
struct Motion {
  Wave waves[6];
  Eigen::Vector3d Angles(double t_s, const Eigen::Vector3d& amplitude_rad) const {
    Eigen::Vector3d a;
    for (int i = 0; i < 3; ++i) a[i] = amplitude_rad[i] * waves[i].scale * waves[i].Raw(t_s);
    return a;
  }
  Eigen::Vector3d Offset(double t_s, const Eigen::Vector3d& amplitude_mm) const {
    Eigen::Vector3d a;
    for (int i = 0; i < 3; ++i) a[i] = amplitude_mm[i] * waves[3 + i].scale * waves[3 + i].Raw(t_s);
    return a;
  }
};

Motion MakeMotion(std::uint64_t seed, const SyntheticClipOptions& o) {
  std::vector<double> times_s(static_cast<std::size_t>(o.frames));
  for (int f = 0; f < o.frames; ++f) times_s[static_cast<std::size_t>(f)] = (f + 0.5) / o.fps;
  Uniforms u(seed);
  Motion m;
  for (Wave& w : m.waves) w = MakeWave(&u, o, times_s);
  return m;
}

// The pose that turns the head by `angles` about `pivot` (model frame) and puts the pivot at `pivot_in_camera`:
// q = R (p - pivot) + pivot_in_camera.
void SetPose(const Eigen::Vector3d& angles, const Eigen::Vector3d& pivot, const Eigen::Vector3d& pivot_in_camera,
             RenderParameters* p) {
  p->rotation_rad = angles;
  p->translation_mm = pivot_in_camera - RotationFromAngles<double>(angles) * pivot;
}

void CheckRange(const OptionChecker& check, const char* field, const FrameRange& r, int frames) {
  check.Require(r.count >= 0, field, r.count, "count must be >= 0");
  if (r.count > 0) {
    check.Require(r.first >= 0 && r.end() <= frames, field, r.first,
                  "first .. first + count must lie within the clip's " + std::to_string(frames) + " frames");
  }
}

// espeak-ng keeps state between calls (a later call can lengthen a pause by ~20 ms, docs/SPEECH.md), so
// the same options would not give the same clip twice in one process: each sentence and voice is spoken
// once per process and remembered.
SynthesizedSpeech SpeakOnce(const std::string& sentence, const TextToSpeechOptions& voice) {
  static std::mutex mutex;
  static std::map<std::string, SynthesizedSpeech> spoken;
  const std::string key =
      voice.voice + "\n" + std::to_string(voice.rate_wpm) + "\n" + std::to_string(voice.pitch) + "\n" + sentence;
  const std::lock_guard<std::mutex> lock(mutex);
  auto it = spoken.find(key);
  if (it == spoken.end()) it = spoken.emplace(key, SynthesizeText(sentence, voice)).first;
  return it->second;
}

// The speech: one utterance, repeated; its mouth trajectory over the clip.
void MakeSpeech(const MorphableModel& model, const SyntheticClipOptions& o, ClipTruth* truth,
                std::vector<MouthTarget>* targets) {
  const SynthesizedSpeech speech = SpeakOnce(o.sentence, o.voice);
  const std::vector<TimedViseme> one = TimedVisemes(PhonemesToVisemes(speech.phonemes));
  const int rate = speech.audio.sample_rate_hz;
  const double clip_ms = 1000.0 * o.frames / o.fps;
  truth->utterance_ms = speech.audio.duration_ms();
  truth->period_ms = truth->utterance_ms + o.speech_gap_ms;
  truth->repetitions =
      std::max(0, static_cast<int>(std::floor((clip_ms - o.speech_lead_ms + o.speech_gap_ms) / truth->period_ms)));
  truth->speech.sample_rate_hz = rate;
  truth->speech.samples.assign(static_cast<std::size_t>(std::llround(clip_ms * rate / 1000.0)), 0.0f);
  double last_spoken = -1;
  for (int r = 0; r < truth->repetitions; ++r) {
    const double offset_ms = o.speech_lead_ms + r * truth->period_ms;
    const auto at = static_cast<std::size_t>(std::llround(offset_ms * rate / 1000.0));
    for (std::size_t i = 0; i < speech.audio.samples.size() && at + i < truth->speech.samples.size(); ++i) {
      truth->speech.samples[at + i] = speech.audio.samples[i];
    }
    std::vector<TimedViseme> shifted = one;
    for (TimedViseme& v : shifted) v.key_ms += offset_ms, v.start_ms += offset_ms, v.end_ms += offset_ms;
    // Between repetitions the mouth returns to rest (SpeechMouthTargets sends "sil" inside the sentence to
    // the rest pose): a silence lead_in_ms after the last viseme and before the next first one.
    const auto first_spoken =
        std::find_if(shifted.begin(), shifted.end(), [](const TimedViseme& v) { return v.label != "sil"; });
    if (last_spoken >= 0 && first_spoken != shifted.end()) {
      const double from = last_spoken + o.animation.lead_in_ms, to = first_spoken->key_ms - o.animation.lead_in_ms;
      if (to > from) {
        truth->visemes.push_back({from, from, from, "sil"});
        truth->visemes.push_back({to, to, to, "sil"});
      }
    }
    for (const TimedViseme& v : shifted) {
      if (v.label != "sil") last_spoken = v.key_ms;
    }
    truth->visemes.insert(truth->visemes.end(), shifted.begin(), shifted.end());
  }
  truth->rest_gamma = NeutralMouth(model);
  *targets = SpeechMouthTargets(model, truth->visemes, truth->rest_gamma, clip_ms, o.animation);
}

cv::Mat MakeBackground(const SyntheticClipOptions& o, std::string* name) {
  if (o.background_path.empty()) {
    *name = "procedural";
    return mm::testing::TexturedBackground(o.width, o.height, static_cast<unsigned>(Derive(o.seed, kBackground)));
  }
  *name = o.background_path;
  return CoverAndCrop(o.background_path, o.width, o.height);
}

std::string Stem(const std::string& video_path) {
  const std::filesystem::path p(video_path);
  return (p.parent_path() / p.stem()).string();
}

}  // namespace

const char* FrameKindName(FrameKind kind) {
  switch (kind) {
    case FrameKind::kFace:
      return "face";
    case FrameKind::kBlack:
      return "black";
    case FrameKind::kCut:
      return "cut";
  }
  return "?";
}

FrameKind ParseFrameKind(const std::string& name) {
  for (FrameKind k : {FrameKind::kFace, FrameKind::kBlack, FrameKind::kCut}) {
    if (name == FrameKindName(k)) return k;
  }
  throw OptionsError("frame kind \"" + QuotedExcerpt(name) + "\": expected face, black or cut");
}

void SyntheticClipOptions::Check() const {
  const OptionChecker check("SyntheticClipOptions");
  check.Require(width >= 16 && width <= 4096 && width % 2 == 0, "width", width, "must be even and in 16..4096");
  check.Require(height >= 16 && height <= 4096 && height % 2 == 0, "height", height, "must be even and in 16..4096");
  check.Require(std::isfinite(fps) && fps > 0 && fps <= 120, "fps", fps, "must be in (0, 120]");
  check.Require(frames >= 1 && frames <= 100000, "frames", frames, "must be in 1..100000");
  check.Require(antialias == 1 || antialias == 3 || antialias == 5 || antialias == 7, "antialias", antialias,
                "must be 1, 3, 5 or 7");
  check.Require(identity_scale > 0 && identity_scale <= 3, "identity_scale", identity_scale, "must be in (0, 3]");
  for (const auto& [name, value] : {std::pair<const char*, double>{"yaw_amplitude_deg", yaw_amplitude_deg},
                                    {"pitch_amplitude_deg", pitch_amplitude_deg},
                                    {"roll_amplitude_deg", roll_amplitude_deg}}) {
    check.Require(value >= 0 && value <= 80, name, value, "must be in [0, 80]");
  }
  check.Require(translation_amplitude_mm.allFinite() && translation_amplitude_mm.minCoeff() >= 0,
                "translation_amplitude_mm", translation_amplitude_mm.transpose(), "must be finite and >= 0");
  check.Require(min_period_s > 0 && min_period_s <= max_period_s && std::isfinite(max_period_s), "min_period_s",
                min_period_s, "must be > 0 and <= max_period_s");
  check.Require(pivot_behind_face_mm >= 0 && pivot_behind_face_mm <= 300, "pivot_behind_face_mm", pivot_behind_face_mm,
                "must be in [0, 300]");
  check.Require(focal_factor > 0 && focal_factor <= 10, "focal_factor", focal_factor, "must be in (0, 10]");
  check.Require(face_fill > 0 && face_fill <= 1, "face_fill", face_fill, "must be in (0, 1]");
  check.Require(noise_sigma >= 0 && noise_sigma <= 50, "noise_sigma", noise_sigma, "must be in [0, 50]");
  check.Require(speech_lead_ms >= 0 && std::isfinite(speech_lead_ms), "speech_lead_ms", speech_lead_ms,
                "must be finite and >= 0");
  check.Require(speech_gap_ms >= 0 && std::isfinite(speech_gap_ms), "speech_gap_ms", speech_gap_ms,
                "must be finite and >= 0");
  check.Nested("voice", voice);
  check.Nested("animation", animation);
  CheckRange(check, "black", black, frames);
  CheckRange(check, "cut", cut, frames);
  if (black.count > 0 && cut.count > 0) {
    check.Require(black.end() <= cut.first || cut.end() <= black.first, "cut", cut.first,
                  "must not overlap black (" + std::to_string(black.first) + " + " + std::to_string(black.count) + ")");
  }
}

SyntheticClipRenderer::SyntheticClipRenderer(const MorphableModel& model, const SyntheticClipOptions& options)
    : model_(&model) {
  options.Check();
  const SyntheticClipOptions& o = options;
  ClipTruth& t = truth_;
  t.options = o;
  // Not one of the model's examples: coefficients from the prior (an example would be one point of it).
  t.identity = model.RandomCoefficients(Derive(o.seed, kIdentity), static_cast<float>(o.identity_scale), false);
  t.identity.expression.resize(0);
  t.cut_identity = model.RandomCoefficients(Derive(o.seed, kCutIdentity), static_cast<float>(o.identity_scale), false);
  t.cut_identity.expression.resize(0);

  std::vector<MouthTarget> targets;
  MakeSpeech(model, o, &t, &targets);
  const MouthTrajectory trajectory(targets, o.animation.trajectory);

  // The face centre and height (frontal, rest mouth) set the camera distance.
  Coefficients rest = t.identity;
  rest.expression = t.rest_gamma;
  const Eigen::Matrix3Xf vertices = model.ComputeInstance(rest).vertices;
  std::vector<std::uint8_t> region = FaceRegion(model);
  if (region.empty()) region.assign(static_cast<std::size_t>(model.num_vertices()), 1);
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  int count = 0;
  for (int v = 0; v < model.num_vertices(); ++v) {
    if (!region[static_cast<std::size_t>(v)]) continue;
    centre += vertices.col(v).cast<double>();
    lo = std::min(lo, static_cast<double>(vertices(1, v)));
    hi = std::max(hi, static_cast<double>(vertices(1, v)));
    ++count;
  }
  t.face_centre_mm = centre / count;
  t.pivot_mm = t.face_centre_mm - Eigen::Vector3d(0, 0, o.pivot_behind_face_mm);
  const double focal_px = o.focal_factor * o.width;
  t.mean_distance_mm = focal_px * (hi - lo) / (o.face_fill * o.height);

  RenderParameters base;
  base.focal_length_px = focal_px;
  mm::testing::SetSceneLight(&base);
  const Motion motion = MakeMotion(Derive(o.seed, kMotion), o);
  const Motion cut_motion = MakeMotion(Derive(o.seed, kCutMotion), o);
  const Eigen::Vector3d amplitude_rad(DegreesToRadians(o.pitch_amplitude_deg), DegreesToRadians(o.yaw_amplitude_deg),
                                      DegreesToRadians(o.roll_amplitude_deg));
  const Eigen::Vector3d pivot_home(0, 0, -(t.mean_distance_mm + o.pivot_behind_face_mm));
  // The other person: another shot, nearer, off to the side, turned the other way, moving half as much.
  const double cut_distance = 0.8 * t.mean_distance_mm;
  const Eigen::Vector3d cut_home(0.18 * o.width * cut_distance / focal_px, -0.05 * o.height * cut_distance / focal_px,
                                 -(cut_distance + o.pivot_behind_face_mm));
  const Eigen::Vector3d cut_turn(DegreesToRadians(-5.0), DegreesToRadians(-20.0), 0);

  t.frames.resize(static_cast<std::size_t>(o.frames));
  for (int f = 0; f < o.frames; ++f) {
    ClipFrameTruth& ft = t.frames[static_cast<std::size_t>(f)];
    ft.index = f;
    ft.time_ms = 1000.0 * (f + 0.5) / o.fps;
    const double t_s = ft.time_ms / 1000;
    ft.kind = o.black.Contains(f) ? FrameKind::kBlack : (o.cut.Contains(f) ? FrameKind::kCut : FrameKind::kFace);
    ft.render = base;
    SetPose(motion.Angles(t_s, amplitude_rad), t.pivot_mm, pivot_home + motion.Offset(t_s, o.translation_amplitude_mm),
            &ft.render);
    ft.gamma = trajectory.At(ft.time_ms);
    if (ft.kind == FrameKind::kCut) {
      ft.cut_render = base;
      SetPose(cut_turn + 0.5 * cut_motion.Angles(t_s, amplitude_rad), t.pivot_mm,
              cut_home + 0.5 * cut_motion.Offset(t_s, o.translation_amplitude_mm), &ft.cut_render);
      ft.cut_gamma = trajectory.At(ft.time_ms + 0.5 * t.period_ms);
    }
  }
  t.background_bgr8 = MakeBackground(o, &t.background);
  Prepare();
}

SyntheticClipRenderer::SyntheticClipRenderer(const MorphableModel& model, ClipTruth truth)
    : model_(&model), truth_(std::move(truth)) {
  truth_.options.Check();
  auto fits = [&](const Eigen::VectorXf& v, int n, const char* what) {
    if (v.size() != n) {
      throw OptionsError(std::string("SyntheticClipRenderer: the truth's ") + what + " has " +
                         std::to_string(v.size()) + " coefficients, the model " + std::to_string(n));
    }
  };
  fits(truth_.identity.shape, model.num_shape(), "shape");
  fits(truth_.identity.color, model.num_color(), "colour");
  fits(truth_.cut_identity.shape, model.num_shape(), "other person's shape");
  fits(truth_.cut_identity.color, model.num_color(), "other person's colour");
  for (const ClipFrameTruth& f : truth_.frames) {
    fits(f.gamma, model.num_expression(), "frame gamma");
    if (f.kind == FrameKind::kCut) fits(f.cut_gamma, model.num_expression(), "other person's gamma");
  }
  if (truth_.background_bgr8.empty()) truth_.background_bgr8 = MakeBackground(truth_.options, &truth_.background);
  Prepare();
}

void SyntheticClipRenderer::Prepare() {
  const cv::Mat& bg = truth_.background_bgr8;
  if (bg.cols != truth_.options.width || bg.rows != truth_.options.height || bg.type() != CV_8UC3) {
    throw OptionsError("SyntheticClipRenderer: the background is " + std::to_string(bg.cols) + " x " +
                       std::to_string(bg.rows) + ", not the clip's " + std::to_string(truth_.options.width) + " x " +
                       std::to_string(truth_.options.height) + " BGR8");
  }
}

Coefficients SyntheticClipRenderer::PersonAt(int frame) const {
  Coefficients c = truth_.identity;
  c.expression = truth_.frames.at(static_cast<std::size_t>(frame)).gamma;
  return c;
}

void SyntheticClipRenderer::RenderFace(const Coefficients* coefficients, const RenderParameters& params,
                                       double noise_sigma, std::uint64_t noise_seed, cv::Mat* bgr8, cv::Mat* mask) {
  const SyntheticClipOptions& o = truth_.options;
  const float* colour = nullptr;
  const float* coverage = nullptr;
  if (coefficients != nullptr) {
    model_->ComputeInstance(*coefficients, &instance_);
    RenderOptions ro;
    ro.width = o.width;
    ro.height = o.height;
    ro.antialias = o.antialias;
    ro.compute_visibility = false;
    renderer_.Render(*model_, instance_, params, ro, &rendered_);
    colour = rendered_.color.data();
    coverage = rendered_.coverage.data();
  }
  cv::Mat noise;
  if (noise_sigma > 0) {
    noise.create(o.height, o.width, CV_32FC3);
    cv::RNG rng(noise_seed);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, noise_sigma);
  }
  if (bgr8 != nullptr) bgr8->create(o.height, o.width, CV_8UC3);
  if (mask != nullptr) mask->create(o.height, o.width, CV_8UC1);
  const cv::Mat& bg = truth_.background_bgr8;
  for (int y = 0; y < o.height; ++y) {
    const cv::Vec3b* bg_row = bg.ptr<cv::Vec3b>(y);
    const cv::Vec3f* noise_row = noise.empty() ? nullptr : noise.ptr<cv::Vec3f>(y);
    cv::Vec3b* out_row = bgr8 != nullptr ? bgr8->ptr<cv::Vec3b>(y) : nullptr;
    std::uint8_t* mask_row = mask != nullptr ? mask->ptr<std::uint8_t>(y) : nullptr;
    for (int x = 0; x < o.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * o.width + x;
      const float cover = coverage != nullptr ? coverage[i] : 0.0f;
      if (mask_row != nullptr) mask_row[x] = cover > 0 ? 255 : 0;
      if (out_row == nullptr) continue;
      for (int ch = 0; ch < 3; ++ch) {  // BGR out, the renderer's RGB in
        // The anti-aliased colour is the mean of the samples with black where uncovered (fit_scene.h): the
        // background adds with weight 1 - coverage.
        const double face = colour != nullptr ? 255.0 * colour[3 * i + 2 - ch] : 0.0;
        double v = face + (1.0 - cover) * bg_row[x][ch];
        if (noise_row != nullptr) v += noise_row[x][ch];
        out_row[x][ch] = static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0, 255.0)));
      }
    }
  }
}

void SyntheticClipRenderer::RenderFrame(int frame, cv::Mat* bgr8, cv::Mat* mask) {
  if (frame < 0 || frame >= truth_.num_frames()) {
    throw OptionsError("SyntheticClipRenderer::RenderFrame: frame " + std::to_string(frame) + " is outside 0.." +
                       std::to_string(truth_.num_frames() - 1));
  }
  const ClipFrameTruth& f = truth_.frames[static_cast<std::size_t>(frame)];
  const SyntheticClipOptions& o = truth_.options;
  if (f.kind == FrameKind::kBlack) {
    if (bgr8 != nullptr) *bgr8 = cv::Mat::zeros(o.height, o.width, CV_8UC3);
    if (mask != nullptr) *mask = cv::Mat::zeros(o.height, o.width, CV_8UC1);
    return;
  }
  const std::uint64_t noise_seed = Derive(o.seed, kNoise + static_cast<std::uint64_t>(frame));
  if (f.kind == FrameKind::kCut) {
    Coefficients other = truth_.cut_identity;
    other.expression = f.cut_gamma;
    RenderFace(&other, f.cut_render, o.noise_sigma, noise_seed, bgr8, mask);
    return;
  }
  const Coefficients person = PersonAt(frame);
  RenderFace(&person, f.render, o.noise_sigma, noise_seed, bgr8, mask);
}

SyntheticClip MakeSyntheticClip(const MorphableModel& model, const SyntheticClipOptions& options) {
  SyntheticClipRenderer renderer(model, options);
  SyntheticClip clip;
  static_cast<ClipTruth&>(clip) = renderer.truth();
  clip.images.resize(static_cast<std::size_t>(clip.num_frames()));
  clip.masks.resize(clip.images.size());
  for (int f = 0; f < clip.num_frames(); ++f) {
    renderer.RenderFrame(f, &clip.images[static_cast<std::size_t>(f)], &clip.masks[static_cast<std::size_t>(f)]);
  }
  return clip;
}

namespace {

// The movie and the files next to it; `frame(f)` gives frame f's image.
template <typename FrameSource>
void WriteFiles(ClipTruth* truth, const std::string& video_path, int crf, FrameSource frame) {
  const std::string stem = Stem(video_path);
  truth->video_path = video_path;
  truth->truth_path = stem + ".truth.json";
  truth->speech_wav_path = stem + ".speech.wav";
  truth->background_png_path = stem + ".background.png";
  WriteWav(truth->speech, truth->speech_wav_path);
  WritePngAtomically(truth->background_bgr8, truth->background_png_path);
  MovieOptions movie_options;
  movie_options.fps = truth->options.fps;
  movie_options.crf = crf;
  MovieWriter movie(video_path, truth->options.width, truth->options.height, movie_options);
  for (int f = 0; f < truth->num_frames(); ++f) movie.AddFrame(frame(f));
  movie.Finish(truth->speech_wav_path);
  WriteClipTruth(*truth, truth->truth_path);
}

nlohmann::json Vector(const Eigen::VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); }
nlohmann::json VectorF(const Eigen::VectorXf& v) { return std::vector<float>(v.data(), v.data() + v.size()); }

nlohmann::json RenderJson(const RenderParameters& p) {
  return {{"rotation_rad", Vector(p.rotation_rad)},
          {"translation_mm", Vector(p.translation_mm)},
          {"focal_length_px", p.focal_length_px},
          {"principal_point_px", Vector(p.principal_point_px)},
          {"ambient_rgb", Vector(p.ambient_rgb)},
          {"directional_rgb", Vector(p.directional_rgb)},
          {"light_direction", Vector(p.light_direction)},
          {"specular", p.specular},
          {"shininess", p.shininess},
          {"color_contrast", p.color_contrast},
          {"gains", Vector(p.gains)},
          {"offsets", Vector(p.offsets)}};
}

// Reading: every item checked, FormatError naming it.
class JsonReader {
 public:
  explicit JsonReader(std::string path) : path_(std::move(path)) {}

  const nlohmann::json& At(const nlohmann::json& j, const std::string& key, const std::string& item) const {
    if (!j.is_object() || !j.contains(key)) throw FormatError(path_, item + key, "present", "missing");
    return j.at(key);
  }
  double Number(const nlohmann::json& j, const std::string& key, const std::string& item = "") const {
    const nlohmann::json& v = At(j, key, item);
    if (!v.is_number()) throw FormatError(path_, item + key, "a number", v.type_name());
    return v.get<double>();
  }
  int Int(const nlohmann::json& j, const std::string& key, const std::string& item = "") const {
    const nlohmann::json& v = At(j, key, item);
    if (!v.is_number_integer()) throw FormatError(path_, item + key, "an integer", v.type_name());
    return v.get<int>();
  }
  std::string String(const nlohmann::json& j, const std::string& key, const std::string& item = "") const {
    const nlohmann::json& v = At(j, key, item);
    if (!v.is_string()) throw FormatError(path_, item + key, "a string", v.type_name());
    return v.get<std::string>();
  }
  // size < 0: any length.
  Eigen::VectorXd Vec(const nlohmann::json& j, const std::string& key, int size, const std::string& item = "") const {
    const nlohmann::json& v = At(j, key, item);
    if (!v.is_array()) throw FormatError(path_, item + key, "an array of numbers", v.type_name());
    if (size >= 0 && static_cast<int>(v.size()) != size) {
      throw FormatError(path_, item + key, std::to_string(size) + " numbers", std::to_string(v.size()));
    }
    Eigen::VectorXd out(static_cast<Eigen::Index>(v.size()));
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (!v[i].is_number())
        throw FormatError(path_, item + key + "[" + std::to_string(i) + "]", "a number", v[i].type_name());
      out[static_cast<Eigen::Index>(i)] = v[i].get<double>();
    }
    return out;
  }
  Eigen::VectorXf VecF(const nlohmann::json& j, const std::string& key, const std::string& item = "") const {
    return Vec(j, key, -1, item).cast<float>();
  }
  RenderParameters Render(const nlohmann::json& j, const std::string& item) const {
    RenderParameters p;
    p.rotation_rad = Vec(j, "rotation_rad", 3, item);
    p.translation_mm = Vec(j, "translation_mm", 3, item);
    p.focal_length_px = Number(j, "focal_length_px", item);
    p.principal_point_px = Vec(j, "principal_point_px", 2, item);
    p.ambient_rgb = Vec(j, "ambient_rgb", 3, item);
    p.directional_rgb = Vec(j, "directional_rgb", 3, item);
    p.light_direction = Vec(j, "light_direction", 3, item);
    p.specular = Number(j, "specular", item);
    p.shininess = Number(j, "shininess", item);
    p.color_contrast = Number(j, "color_contrast", item);
    p.gains = Vec(j, "gains", 3, item);
    p.offsets = Vec(j, "offsets", 3, item);
    return p;
  }
  FrameRange Range(const nlohmann::json& j, const std::string& key) const {
    const nlohmann::json& r = At(j, key, "options/");
    return {Int(r, "first", "options/" + key + "/"), Int(r, "count", "options/" + key + "/")};
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

// The options of a truth file (FormatError for a missing or invalid one).
SyntheticClipOptions ReadOptions(const JsonReader& r, const nlohmann::json& oj) {
  SyntheticClipOptions o;
  const std::string op = "options/";
  o.width = r.Int(oj, "width", op);
  o.height = r.Int(oj, "height", op);
  o.fps = r.Number(oj, "fps", op);
  o.frames = r.Int(oj, "frames", op);
  o.antialias = r.Int(oj, "antialias", op);
  {
    const nlohmann::json& seed = r.At(oj, "seed", op);
    if (!seed.is_number_unsigned()) throw FormatError(r.path(), "options/seed", "an unsigned integer", seed.dump());
    o.seed = seed.get<std::uint64_t>();
  }
  o.identity_scale = r.Number(oj, "identity_scale", op);
  o.yaw_amplitude_deg = r.Number(oj, "yaw_amplitude_deg", op);
  o.pitch_amplitude_deg = r.Number(oj, "pitch_amplitude_deg", op);
  o.roll_amplitude_deg = r.Number(oj, "roll_amplitude_deg", op);
  o.translation_amplitude_mm = r.Vec(oj, "translation_amplitude_mm", 3, op);
  o.min_period_s = r.Number(oj, "min_period_s", op);
  o.max_period_s = r.Number(oj, "max_period_s", op);
  o.pivot_behind_face_mm = r.Number(oj, "pivot_behind_face_mm", op);
  o.focal_factor = r.Number(oj, "focal_factor", op);
  o.face_fill = r.Number(oj, "face_fill", op);
  o.noise_sigma = r.Number(oj, "noise_sigma", op);
  o.background_path = r.String(oj, "background_path", op);
  o.sentence = r.String(oj, "sentence", op);
  o.voice.voice = r.String(oj, "voice", op);
  o.voice.rate_wpm = r.Int(oj, "rate_wpm", op);
  o.voice.pitch = r.Int(oj, "pitch", op);
  try {
    o.animation.trajectory.method = ParseMouthInterpolation(r.String(oj, "interpolation", op));
  } catch (const OptionsError& e) {
    throw FormatError(r.path(), "options/interpolation", "keyframes or dominance", e.what());
  }
  o.speech_lead_ms = r.Number(oj, "speech_lead_ms", op);
  o.speech_gap_ms = r.Number(oj, "speech_gap_ms", op);
  o.black = r.Range(oj, "black");
  o.cut = r.Range(oj, "cut");
  const std::string problem = OptionsProblem(o);
  if (!problem.empty()) throw FormatError(r.path(), "options", "valid clip options", problem);
  return o;
}

}  // namespace

void WriteClipVideo(SyntheticClip* clip, const std::string& video_path, int crf) {
  WriteFiles(clip, video_path, crf, [&](int f) -> const cv::Mat& { return clip->images[static_cast<std::size_t>(f)]; });
}

ClipTruth WriteClipVideo(SyntheticClipRenderer* renderer, const std::string& video_path, int crf) {
  ClipTruth truth = renderer->truth();
  cv::Mat image;
  WriteFiles(&truth, video_path, crf, [&](int f) -> const cv::Mat& {
    renderer->RenderFrame(f, &image, nullptr);
    return image;
  });
  return truth;
}

void WriteClipTruth(const ClipTruth& t, const std::string& path) {
  const SyntheticClipOptions& o = t.options;
  nlohmann::json options = {{"width", o.width},
                            {"height", o.height},
                            {"fps", o.fps},
                            {"frames", o.frames},
                            {"antialias", o.antialias},
                            {"seed", o.seed},
                            {"identity_scale", o.identity_scale},
                            {"yaw_amplitude_deg", o.yaw_amplitude_deg},
                            {"pitch_amplitude_deg", o.pitch_amplitude_deg},
                            {"roll_amplitude_deg", o.roll_amplitude_deg},
                            {"translation_amplitude_mm", Vector(o.translation_amplitude_mm)},
                            {"min_period_s", o.min_period_s},
                            {"max_period_s", o.max_period_s},
                            {"pivot_behind_face_mm", o.pivot_behind_face_mm},
                            {"focal_factor", o.focal_factor},
                            {"face_fill", o.face_fill},
                            {"noise_sigma", o.noise_sigma},
                            {"background_path", o.background_path},
                            {"sentence", o.sentence},
                            {"voice", o.voice.voice},
                            {"rate_wpm", o.voice.rate_wpm},
                            {"pitch", o.voice.pitch},
                            {"interpolation", MouthInterpolationName(o.animation.trajectory.method)},
                            {"speech_lead_ms", o.speech_lead_ms},
                            {"speech_gap_ms", o.speech_gap_ms},
                            {"black", {{"first", o.black.first}, {"count", o.black.count}}},
                            {"cut", {{"first", o.cut.first}, {"count", o.cut.count}}}};
  nlohmann::json visemes = nlohmann::json::array();
  for (const TimedViseme& v : t.visemes) {
    visemes.push_back({{"key_ms", v.key_ms}, {"start_ms", v.start_ms}, {"end_ms", v.end_ms}, {"label", v.label}});
  }
  nlohmann::json frames = nlohmann::json::array();
  for (const ClipFrameTruth& f : t.frames) {
    nlohmann::json j = {{"index", f.index},
                        {"time_ms", f.time_ms},
                        {"kind", FrameKindName(f.kind)},
                        {"rotation_rad", Vector(f.render.rotation_rad)},
                        {"translation_mm", Vector(f.render.translation_mm)},
                        {"gamma", VectorF(f.gamma)}};
    if (f.kind == FrameKind::kCut) {
      j["cut_rotation_rad"] = Vector(f.cut_render.rotation_rad);
      j["cut_translation_mm"] = Vector(f.cut_render.translation_mm);
      j["cut_gamma"] = VectorF(f.cut_gamma);
    }
    frames.push_back(std::move(j));
  }
  auto name = [](const std::string& p) { return p.empty() ? p : std::filesystem::path(p).filename().string(); };
  const nlohmann::json doc = {
      {"format", kTruthFormat},
      {"version", std::to_string(kTruthMajor) + "." + std::to_string(kTruthMinor)},
      {"options", options},
      {"identity", {{"shape", VectorF(t.identity.shape)}, {"color", VectorF(t.identity.color)}}},
      {"cut_identity", {{"shape", VectorF(t.cut_identity.shape)}, {"color", VectorF(t.cut_identity.color)}}},
      {"face_centre_mm", Vector(t.face_centre_mm)},
      {"pivot_mm", Vector(t.pivot_mm)},
      {"mean_distance_mm", t.mean_distance_mm},
      {"rest_gamma", VectorF(t.rest_gamma)},
      {"utterance_ms", t.utterance_ms},
      {"repetitions", t.repetitions},
      {"period_ms", t.period_ms},
      {"background", t.background},
      // Files next to the truth, by name.
      {"video", name(t.video_path)},
      {"speech_wav", name(t.speech_wav_path)},
      {"background_png", name(t.background_png_path)},
      {"camera", RenderJson(t.frames.empty() ? RenderParameters() : t.frames.front().render)},
      {"visemes", visemes},
      {"frames", frames}};
  WriteFileAtomically(path, doc.dump(1) + "\n");
}

ClipTruth LoadClipTruth(const std::string& truth_path) {
  const std::string text = ReadFileBytes(truth_path);
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw FormatError(truth_path, "JSON", "valid JSON", "parse error at byte " + std::to_string(e.byte));
  }
  const JsonReader r(truth_path);
  if (r.String(doc, "format") != kTruthFormat) {
    throw FormatError(truth_path, "format", kTruthFormat,
                      "\"" + QuotedExcerpt(doc.at("format").get<std::string>()) + "\"");
  }
  const std::string version = r.String(doc, "version");
  if (version.substr(0, version.find('.')) != std::to_string(kTruthMajor)) {
    throw FormatError(truth_path, "version", "major version " + std::to_string(kTruthMajor), QuotedExcerpt(version));
  }
  ClipTruth t;
  t.options = ReadOptions(r, r.At(doc, "options", ""));
  const SyntheticClipOptions& o = t.options;

  t.identity.shape = r.VecF(r.At(doc, "identity", ""), "shape", "identity/");
  t.identity.color = r.VecF(r.At(doc, "identity", ""), "color", "identity/");
  t.cut_identity.shape = r.VecF(r.At(doc, "cut_identity", ""), "shape", "cut_identity/");
  t.cut_identity.color = r.VecF(r.At(doc, "cut_identity", ""), "color", "cut_identity/");
  t.face_centre_mm = r.Vec(doc, "face_centre_mm", 3);
  t.pivot_mm = r.Vec(doc, "pivot_mm", 3);
  t.mean_distance_mm = r.Number(doc, "mean_distance_mm");
  t.rest_gamma = r.VecF(doc, "rest_gamma");
  t.utterance_ms = r.Number(doc, "utterance_ms");
  t.repetitions = r.Int(doc, "repetitions");
  t.period_ms = r.Number(doc, "period_ms");
  t.background = r.String(doc, "background");
  const RenderParameters camera = r.Render(r.At(doc, "camera", ""), "camera/");
  const nlohmann::json& visemes = r.At(doc, "visemes", "");
  if (!visemes.is_array()) throw FormatError(truth_path, "visemes", "an array", visemes.type_name());
  for (std::size_t i = 0; i < visemes.size(); ++i) {
    const std::string item = "visemes/" + std::to_string(i) + "/";
    t.visemes.push_back({r.Number(visemes[i], "key_ms", item), r.Number(visemes[i], "start_ms", item),
                         r.Number(visemes[i], "end_ms", item), r.String(visemes[i], "label", item)});
  }
  const nlohmann::json& frames = r.At(doc, "frames", "");
  if (!frames.is_array() || static_cast<int>(frames.size()) != o.frames) {
    throw FormatError(truth_path, "frames", "an array of options/frames = " + std::to_string(o.frames) + " frames",
                      frames.is_array() ? std::to_string(frames.size()) : frames.type_name());
  }
  const auto k = static_cast<int>(t.rest_gamma.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const std::string item = "frames/" + std::to_string(i) + "/";
    const nlohmann::json& fj = frames[i];
    ClipFrameTruth f;
    f.index = r.Int(fj, "index", item);
    if (f.index != static_cast<int>(i))
      throw FormatError(truth_path, item + "index", std::to_string(i), std::to_string(f.index));
    f.time_ms = r.Number(fj, "time_ms", item);
    try {
      f.kind = ParseFrameKind(r.String(fj, "kind", item));
    } catch (const OptionsError&) {
      throw FormatError(truth_path, item + "kind", "face, black or cut",
                        QuotedExcerpt(fj.at("kind").get<std::string>()));
    }
    const FrameKind expected =
        o.black.Contains(f.index) ? FrameKind::kBlack : (o.cut.Contains(f.index) ? FrameKind::kCut : FrameKind::kFace);
    if (f.kind != expected)
      throw FormatError(truth_path, item + "kind", FrameKindName(expected), FrameKindName(f.kind));
    f.render = camera;
    f.render.rotation_rad = r.Vec(fj, "rotation_rad", 3, item);
    f.render.translation_mm = r.Vec(fj, "translation_mm", 3, item);
    f.gamma = r.Vec(fj, "gamma", k, item).cast<float>();
    if (f.kind == FrameKind::kCut) {
      f.cut_render = camera;
      f.cut_render.rotation_rad = r.Vec(fj, "cut_rotation_rad", 3, item);
      f.cut_render.translation_mm = r.Vec(fj, "cut_translation_mm", 3, item);
      f.cut_gamma = r.Vec(fj, "cut_gamma", k, item).cast<float>();
    }
    t.frames.push_back(std::move(f));
  }
  // The files next to it.
  const std::filesystem::path dir = std::filesystem::path(truth_path).parent_path();
  auto beside = [&](const char* key) {
    const std::string n = r.String(doc, key);
    return n.empty() ? n : (dir / n).string();
  };
  t.truth_path = truth_path;
  t.video_path = beside("video");
  t.speech_wav_path = beside("speech_wav");
  t.background_png_path = beside("background_png");
  if (!t.background_png_path.empty() && std::filesystem::exists(t.background_png_path)) {
    t.background_bgr8 = cv::imread(t.background_png_path, cv::IMREAD_COLOR);
    if (t.background_bgr8.empty()) throw FormatError(t.background_png_path, "image", "a PNG OpenCV can read", "none");
  }
  if (!t.speech_wav_path.empty() && std::filesystem::exists(t.speech_wav_path)) t.speech = ReadWav(t.speech_wav_path);
  return t;
}

Eigen::Vector2d ProjectPoint(const RenderParameters& params, int width, int height, const Eigen::Vector3d& point) {
  const Eigen::Vector3d q = RotationFromAngles<double>(params.rotation_rad) * point + params.translation_mm;
  const Eigen::Vector2d centre = ImageCenter(params, width, height);
  return ProjectToImage<double>(q, params.focal_length_px, centre.x(), centre.y()).head<2>();
}

cv::Mat CoverAndCrop(const std::string& path, int width, int height) {
  const cv::Mat photo = cv::imread(path, cv::IMREAD_COLOR);
  if (photo.empty()) throw FormatError(path, "image", "a picture OpenCV can read", "none");
  const double scale = std::max(static_cast<double>(width) / photo.cols, static_cast<double>(height) / photo.rows);
  cv::Mat scaled;
  cv::resize(photo, scaled,
             cv::Size(std::max(width, static_cast<int>(std::ceil(photo.cols * scale))),
                      std::max(height, static_cast<int>(std::ceil(photo.rows * scale)))),
             0, 0, scale < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
  const cv::Rect crop((scaled.cols - width) / 2, (scaled.rows - height) / 2, width, height);
  return scaled(crop).clone();
}

}  // namespace mm::track_truth
