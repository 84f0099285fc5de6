// A synthetic video with known truth for the tracker (issue 16, seed paper section 4): an instance of the
// model that is none of its examples (random coefficients), turning and moving its head with a known,
// smooth motion and speaking a sentence (espeak-ng -> visemes -> the reanimation's mouth trajectory,
// section 4.2), rendered with the imaging model of section 3.1 (anti-aliased) over a photograph, with
// image noise; optionally a run of black frames and a cut to another face. Everything follows from
// SyntheticClipOptions and the model: the same bytes within a process (each sentence is spoken once per
// process: espeak-ng keeps state between calls), and the truth file (WriteClipTruth) renders the same
// frames anywhere (SyntheticClipRenderer from LoadClipTruth's truth).
//
// Frames and units as everywhere (runtime/render/camera.h): q = R p + t, R = Rz(roll) Ry(yaw) Rx(pitch),
// camera at the origin looking down -z, y up; translation in mm, angles in radians in RenderParameters and
// degrees in the options.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "formats/fit_file.h"
#include "formats/wav.h"
#include "runtime/model/morphable_model.h"
#include "runtime/reanimate/speech_animation.h"
#include "runtime/render/rasterizer.h"
#include "runtime/speech/text_to_speech.h"

namespace mm::track_truth {

// What a frame shows.
enum class FrameKind : int {
  kFace = 0,   // the clip's person
  kBlack = 1,  // a dropped frame: all pixels 0, no noise
  kCut = 2,    // another person (another identity, pose and place) over the same background
};
const char* FrameKindName(FrameKind kind);          // "face", "black", "cut"
FrameKind ParseFrameKind(const std::string& name);  // throws OptionsError

// Frames [first, first + count); count 0 = none.
struct FrameRange {
  int first = 0;
  int count = 0;
  int end() const { return first + count; }
  bool Contains(int frame) const { return count > 0 && frame >= first && frame < end(); }
};

struct SyntheticClipOptions {
  int width = 640, height = 480;  // px, 16..4096 each, even (H.264)
  double fps = 25;                // frames per second, (0, 120]
  int frames = 300;               // 1..100000
  int antialias = 3;              // RenderOptions::antialias: 1, 3, 5 or 7
  std::uint64_t seed = 1;         // identity, motion phases, noise

  // The person: shape and colour coefficients drawn from the prior, each N(0, (identity_scale sigma_i)^2)
  // (MorphableModel::RandomCoefficients), (0, 3].
  double identity_scale = 0.8;

  // Head motion: each angle (degrees) and each translation component (mm, camera frame: x right, y up, z
  // towards the camera) is a sum of three sinusoids with random phases, weights in [0.5, 1] and periods in
  // [min_period_s, max_period_s], scaled so that its largest |value| over the clip's frames is exactly the
  // amplitude. Angles [0, 80], translations >= 0, 0 < min_period_s <= max_period_s.
  double yaw_amplitude_deg = 35, pitch_amplitude_deg = 15, roll_amplitude_deg = 4;
  Eigen::Vector3d translation_amplitude_mm = Eigen::Vector3d(40, 25, 60);
  double min_period_s = 3, max_period_s = 10;
  // The head turns about a point this far behind the face centre (model -z), like a neck: yaw moves the
  // face sideways too. mm, [0, 300].
  double pivot_behind_face_mm = 80;

  // Camera: focal length focal_factor x width (px), (0, 10]; the face region's height (runtime/fit
  // FaceRegion, frontal) fills face_fill of the image height at the mean distance, (0, 1]. The face centre
  // is on the optical axis at the mean position.
  double focal_factor = 1.2;
  double face_fill = 0.4;

  // Light and colour transform: fixed, tests/runtime/fit/fit_scene.h SetSceneLight.

  // Gaussian image noise, standard deviation in 8-bit grey levels, [0, 50] (face and cut frames).
  double noise_sigma = 2.0;

  // The background: a photograph scaled to cover the image and cropped at its centre; "" = a procedural
  // one (fit_scene.h TexturedBackground).
  std::string background_path;

  // Speech: the sentence is spoken (espeak-ng), its visemes keyed (runtime/speech) and turned into the mouth
  // trajectory of the reanimation (SpeechMouthTargets, MouthTrajectory with `animation.trajectory`; the
  // rest pose is the model's closed mouth, NeutralMouth). It is repeated after speech_lead_ms of silence
  // with speech_gap_ms between repetitions as often as it fits whole into the clip; the rest is silence
  // with the mouth at rest. ms, >= 0.
  std::string sentence = "Bob may buy a pretty blue map of Paris.";
  TextToSpeechOptions voice;
  SpeechAnimationOptions animation;  // fps and supersampling are not used (the clip's fps, no blur)
  double speech_lead_ms = 400, speech_gap_ms = 700;

  // Disruptions (within the clip, not overlapping): black frames, and a cut to another face.
  FrameRange black, cut;

  void Check() const;  // throws OptionsError "SyntheticClipOptions.FIELD = VALUE: RULE"
};

// The truth of one frame.
struct ClipFrameTruth {
  int index = 0;
  double time_ms = 0;  // (index + 0.5) / fps, ms: the frame's centre (no motion blur: it shows this instant)
  FrameKind kind = FrameKind::kFace;
  // The clip's person at this instant: pose (rotation_rad, translation_mm), the camera and light of the
  // clip. Defined for every frame (the person goes on moving and speaking through black and cut frames).
  RenderParameters render;
  Eigen::VectorXf gamma;  // #K_expression
  // Cut frames only: the other person's pose and mouth.
  RenderParameters cut_render;
  Eigen::VectorXf cut_gamma;
};

// Everything but the pixels of the frames (what the truth file holds).
struct ClipTruth {
  SyntheticClipOptions options;
  Coefficients identity;      // alpha, beta (expression empty: see the frames' gamma)
  Coefficients cut_identity;  // the other person's
  // The mean of the model's face-region vertices (runtime/fit FaceRegion) of the identity with the rest
  // mouth, model frame, mm: the point whose camera-frame position EvaluateTrack compares.
  Eigen::Vector3d face_centre_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d pivot_mm = Eigen::Vector3d::Zero();  // model frame: the point the head turns about
  double mean_distance_mm = 0;                         // of the face centre at zero translation offset
  Eigen::VectorXf rest_gamma;                          // the closed mouth (NeutralMouth)
  std::vector<TimedViseme> visemes;                    // of the whole clip (every repetition)
  double utterance_ms = 0;                             // one repetition's audio
  int repetitions = 0;
  double period_ms = 0;     // utterance_ms + speech_gap_ms
  std::string background;   // the photograph's path, or "procedural"
  cv::Mat background_bgr8;  // the clean background, width x height
  Audio speech;             // covering the clip exactly (frames / fps)
  std::vector<ClipFrameTruth> frames;
  // Set by WriteClipVideo / LoadClipTruth: the files of a written clip.
  std::string video_path, truth_path, speech_wav_path, background_png_path;

  int num_frames() const { return static_cast<int>(frames.size()); }
};

// A clip in memory: the truth and every frame (640 x 480 x 300: 276 MB of images and 92 MB of masks;
// SyntheticClipRenderer renders frame by frame instead).
struct SyntheticClip : ClipTruth {
  std::vector<cv::Mat> images;  // CV_8UC3 BGR
  // CV_8U, 255 where the shown face (the person's, or the other's in cut frames) covers any of the pixel's
  // anti-aliasing samples, else 0: outside the mask the image is the background plus noise.
  std::vector<cv::Mat> masks;
};

// Renders the frames of a clip one at a time, deterministically (frame f's bytes do not depend on which
// frames were rendered before).
class SyntheticClipRenderer {
 public:
  // Makes the truth: speech, motion, identities, camera, background. Throws OptionsError for bad options,
  // FormatError for an unreadable background, and what SynthesizeText throws.
  SyntheticClipRenderer(const MorphableModel& model, const SyntheticClipOptions& options);
  // Renders a truth made before (e.g. LoadClipTruth's); the same model gives the same frames. Throws
  // OptionsError when the truth's coefficients do not fit the model.
  SyntheticClipRenderer(const MorphableModel& model, ClipTruth truth);

  const ClipTruth& truth() const { return truth_; }
  const MorphableModel& model() const { return *model_; }

  // Frame f (0..frames-1): the BGR8 image and the mask (SyntheticClip::masks); either may be null.
  void RenderFrame(int frame, cv::Mat* bgr8, cv::Mat* mask);

  // Any face of the model (coefficients with gamma) with `params` over the clip's background, with
  // `noise_sigma` grey levels of noise (seeded by noise_seed), and its mask: e.g. the person's face in a
  // cut frame, or with noise 0 the noise-free truth of a frame. Without a face (`coefficients` null) the
  // background itself.
  void RenderFace(const Coefficients* coefficients, const RenderParameters& params, double noise_sigma,
                  std::uint64_t noise_seed, cv::Mat* bgr8, cv::Mat* mask);

  // The person's coefficients at frame f (identity + the frame's gamma).
  Coefficients PersonAt(int frame) const;

 private:
  void Prepare();  // vertex-independent state (the face region) after truth_ is set

  const MorphableModel* model_;
  ClipTruth truth_;
  Renderer renderer_;
  RenderedImage rendered_;
  Instance instance_;
};

// The whole clip in memory (SyntheticClipRenderer, every frame).
SyntheticClip MakeSyntheticClip(const MorphableModel& model, const SyntheticClipOptions& options);

// Writes the clip as an H.264 MP4 with the speech (runtime/video MovieWriter, crf 12: compression stays
// well below the image noise) at `video_path`, and next to it, with the video's name without extension as
// STEM: STEM.truth.json (the frame truth, LoadClipTruth), STEM.speech.wav and STEM.background.png (the
// clean background). Every file atomically. Sets the clip's file paths. Throws FormatError.
void WriteClipVideo(SyntheticClip* clip, const std::string& video_path, int crf = 12);
// Streaming: renders and encodes frame by frame (memory: one frame). Returns the truth with its paths.
ClipTruth WriteClipVideo(SyntheticClipRenderer* renderer, const std::string& video_path, int crf = 12);

// Writes only the truth file (JSON: "format": "mm-track-truth", "version": "1.0"; options, identities,
// camera and light, visemes, and per frame index, time_ms, kind, rotation_rad, translation_mm, gamma, and for
// cut frames the other person's pose and gamma). Atomic; FormatError.
void WriteClipTruth(const ClipTruth& truth, const std::string& path);
// Reads a truth file (and the background PNG and speech WAV it names, when present). Throws FormatError
// "FILE: ITEM: expected X, found Y" for a file that is not one, a newer major version, or a missing or
// ill-shaped item.
ClipTruth LoadClipTruth(const std::string& truth_path);

// The image position (x right, y down, px) of a model-frame point under `params`.
Eigen::Vector2d ProjectPoint(const RenderParameters& params, int width, int height, const Eigen::Vector3d& point);

// The photograph scaled to cover width x height and cropped at its centre (INTER_AREA when shrinking).
// FormatError for an unreadable file.
cv::Mat CoverAndCrop(const std::string& path, int width, int height);

}  // namespace mm::track_truth
