// The tracker's known truth (tests/runtime/track/truth/, issue 16) checked on its own: the synthetic clip
// has the asked size, motion amplitudes and speech; the face stays in the picture and its feature points
// inside its mask; outside the mask the frame is the background plus noise of the asked sigma, and the
// true parameters re-render the frame up to that noise; black frames are black, cut frames show another
// face; the MP4 decodes to the frames within the noise and the truth file reads back exactly; and the error
// measures give zero for the truth and the known answers for known perturbations. It also writes two
// strips of frames as PNGs to look at.
//
// The model: $MM_REANIMATE_TEST_MODEL, else the speech tests' small model built once per build folder
// (tests/runtime/reanimate/reanimate_model.h). The background: a photograph of $MM_REAL_INPUTS or
// out/real-inputs (tools/fetch-real-inputs.sh), else the procedural one.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "formats/error.h"
#include "formats/options.h"
#include "formats/units.h"
#include "runtime/model/instance_io.h"
#include "runtime/reanimate/speech_animation.h"
#include "runtime/render/camera.h"
#include "runtime/video/frame_strip.h"
#include "runtime/video/media_probe.h"
#include "runtime/video/video_reader.h"
#include "tests/runtime/landmarks/real_inputs.h"
#include "tests/runtime/reanimate/reanimate_model.h"
#include "tests/runtime/track/truth/synthetic_clip.h"
#include "tests/runtime/track/truth/track_errors.h"
#include "tests/runtime/video/video_test_util.h"

namespace mm::track_truth {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

const MorphableModel& Model() {
  static const std::unique_ptr<MorphableModel> model =
      std::make_unique<MorphableModel>(MorphableModel::Load(mm::testing::ReanimateTestModel()));
  return *model;
}

// A photograph of the real inputs (a street scene with edges and texture), else any there, else "".
std::string BackgroundPhoto() {
  std::string preferred = mm::testing::RealInputPath("backgrounds/motorcycle_left.png");
  if (!preferred.empty()) return preferred;
  const fs::path dir = fs::path(mm::testing::RealInputsDir()) / "backgrounds";
  std::vector<std::string> paths;
  if (fs::is_directory(dir)) {
    for (const auto& e : fs::directory_iterator(dir)) {
      const std::string ext = e.path().extension().string();
      if (ext == ".png" || ext == ".jpg") paths.push_back(e.path().string());
    }
  }
  std::sort(paths.begin(), paths.end());
  if (paths.empty()) std::printf("no photograph (%s): the procedural background\n", dir.c_str());
  return paths.empty() ? std::string() : paths.front();
}

// The issue's clip: 640 x 480, 25 fps, 300 frames, yaw +-35, pitch +-15; 10 black frames and a cut of 20.
SyntheticClipOptions IssueOptions() {
  SyntheticClipOptions o;
  o.seed = 16;
  o.background_path = BackgroundPhoto();
  o.black = {100, 10};
  o.cut = {200, 20};
  return o;
}

// The issue clip's truth and a renderer of its frames (each test process makes its own: ctest runs every
// test in a process of its own, so the frames are rendered where needed, not all up front).
SyntheticClipRenderer& Renderer() {
  static const std::unique_ptr<SyntheticClipRenderer> renderer = [] {
    const auto t0 = Clock::now();
    auto r = std::make_unique<SyntheticClipRenderer>(Model(), IssueOptions());
    std::printf("the truth of %d frames in %.2f s (model: %d vertices, %d triangles; background %s)\n",
                r->truth().num_frames(), std::chrono::duration<double>(Clock::now() - t0).count(),
                Model().num_vertices(), Model().num_triangles(), r->truth().background.c_str());
    return r;
  }();
  return *renderer;
}
const ClipTruth& Truth() { return Renderer().truth(); }

cv::Mat Image(int f) {
  cv::Mat image;
  Renderer().RenderFrame(f, &image, nullptr);
  return image;
}
cv::Mat Mask(int f) {
  cv::Mat mask;
  Renderer().RenderFrame(f, nullptr, &mask);
  return mask;
}

// (pitch, yaw, roll) of R = Rz(roll) Ry(yaw) Rx(pitch), away from |yaw| = 90 degrees.
Eigen::Vector3d AnglesOf(const Eigen::Matrix3d& r) {
  return Eigen::Vector3d(std::atan2(r(2, 1), r(2, 2)), std::asin(-r(2, 0)), std::atan2(r(1, 0), r(0, 0)));
}

std::string ScratchDir() {
  const char* env = std::getenv("MM_PREVIEW_DIR");
  std::string dir = env != nullptr ? env : std::string(MM_BINARY_DIR) + "/test-scratch/track-truth";
  fs::create_directories(dir);
  return dir;
}

// Mean and standard deviation of (a - b) over pixels where `use` is set (all channels).
std::pair<double, double> DifferenceStats(const cv::Mat& a, const cv::Mat& b, const cv::Mat& use) {
  double sum = 0, sum2 = 0;
  long n = 0;
  for (int y = 0; y < a.rows; ++y) {
    for (int x = 0; x < a.cols; ++x) {
      if (!use.empty() && use.at<std::uint8_t>(y, x) == 0) continue;
      for (int c = 0; c < 3; ++c) {
        const double d = a.at<cv::Vec3b>(y, x)[c] - b.at<cv::Vec3b>(y, x)[c];
        sum += d, sum2 += d * d, ++n;
      }
    }
  }
  const double mean = n > 0 ? sum / n : 0;
  return {mean, n > 1 ? std::sqrt(std::max(0.0, sum2 / n - mean * mean)) : 0};
}

// The number of bytes in which two images of one size and type differ.
int DifferingBytes(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat differ;
  cv::compare(a, b, differ, cv::CMP_NE);
  return cv::countNonZero(differ.reshape(1));
}

// Pixels of the background that clipping at 0 or 255 cannot bias (every channel in 16..239).
cv::Mat Unclipped(const cv::Mat& background, const cv::Mat& outside) {
  cv::Mat ok;
  cv::inRange(background, cv::Scalar(16, 16, 16), cv::Scalar(239, 239, 239), ok);
  return ok & outside;
}

TEST(TrackTruthClip, HasTheAskedSizeCameraAndMotionAmplitudes) {
  const ClipTruth& clip = Truth();
  const SyntheticClipOptions& o = clip.options;
  ASSERT_EQ(clip.num_frames(), 300);
  const cv::Mat image = Image(0), mask = Mask(0);
  EXPECT_EQ(image.cols, 640);
  EXPECT_EQ(image.rows, 480);
  EXPECT_EQ(image.type(), CV_8UC3);
  EXPECT_EQ(mask.type(), CV_8UC1);
  EXPECT_EQ(mask.size(), image.size());
  const RenderParameters& camera = clip.frames[0].render;
  EXPECT_DOUBLE_EQ(camera.focal_length_px, 1.2 * 640);
  EXPECT_GE(clip.mean_distance_mm, 500);
  EXPECT_LE(clip.mean_distance_mm, 1000);
  EXPECT_DOUBLE_EQ(clip.frames[10].time_ms, 1000 * 10.5 / 25);
  // The angles the renderer sees (from R), and the pivot's camera-frame offset from its mean place.
  Eigen::Vector3d max_deg = Eigen::Vector3d::Zero(), max_offset = Eigen::Vector3d::Zero();
  double max_step_deg = 0;
  const Eigen::Vector3d home(0, 0, -(clip.mean_distance_mm + o.pivot_behind_face_mm));
  for (int f = 0; f < clip.num_frames(); ++f) {
    const RenderParameters& p = clip.frames[f].render;
    const Eigen::Matrix3d r = RotationFromAngles<double>(p.rotation_rad);
    const Eigen::Vector3d deg = AnglesOf(r) * (180 / kPi);
    max_deg = max_deg.cwiseMax(deg.cwiseAbs());
    const Eigen::Vector3d offset = r * clip.pivot_mm + p.translation_mm - home;
    max_offset = max_offset.cwiseMax(offset.cwiseAbs());
    if (f > 0) {
      const Eigen::Matrix3d r0 = RotationFromAngles<double>(clip.frames[f - 1].render.rotation_rad);
      max_step_deg = std::max(max_step_deg, RadiansToDegrees(Eigen::AngleAxisd(r * r0.transpose()).angle()));
    }
  }
  std::printf(
      "mean distance %.0f mm; max |pitch, yaw, roll| %.2f %.2f %.2f deg; max |offset| %.1f %.1f %.1f mm; largest "
      "step %.2f deg/frame\n",
      clip.mean_distance_mm, max_deg.x(), max_deg.y(), max_deg.z(), max_offset.x(), max_offset.y(), max_offset.z(),
      max_step_deg);
  EXPECT_NEAR(max_deg.y(), 35, 1);
  EXPECT_NEAR(max_deg.x(), 15, 1);
  EXPECT_NEAR(max_deg.z(), o.roll_amplitude_deg, 1);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(max_offset[i], o.translation_amplitude_mm[i], 1e-6) << "axis " << i;
  // Smooth: no jumps between frames (a head turns at most ~100 degrees per second), but it does move.
  EXPECT_LT(max_step_deg, 4.0);
  EXPECT_GT(max_step_deg, 0.5);
}

TEST(TrackTruthClip, TheFaceStaysInThePictureAndItsFeaturePointsInsideItsMask) {
  const ClipTruth& clip = Truth();
  const MorphableModel& model = Model();
  SyntheticClipRenderer& renderer = Renderer();
  // Every third frame (the pose changes by at most 1.5 degrees a frame). Points on the outline (the nose tip in a
  // three-quarter view, the jaw, the brows' ends) may land on a pixel none of whose 3 x 3 samples is covered: inside
  // means within one pixel of the mask.
  int frames = 0, checked = 0, on_outline = 0;
  double min_fill = 1, max_fill = 0;
  for (int f = 0; f < clip.num_frames(); f += 3) {
    if (clip.frames[f].kind != FrameKind::kFace) continue;
    ++frames;
    const cv::Mat mask = Mask(f);
    cv::Mat near_mask;
    cv::dilate(mask, near_mask, cv::Mat::ones(3, 3, CV_8U));
    const cv::Rect box = cv::boundingRect(mask);
    EXPECT_GT(box.x, 0) << "frame " << f;
    EXPECT_GT(box.y, 0) << "frame " << f;
    EXPECT_LT(box.br().x, mask.cols) << "frame " << f;
    EXPECT_LT(box.br().y, mask.rows) << "frame " << f;
    min_fill = std::min(min_fill, box.height / static_cast<double>(mask.rows));
    max_fill = std::max(max_fill, box.height / static_cast<double>(mask.rows));
    const Eigen::Matrix3Xf v = model.ComputeInstance(renderer.PersonAt(f)).vertices;
    for (int id = 0; id < 68; ++id) {
      const int vertex = model.ibug68_vertices()[id];
      if (vertex < 0) continue;
      const Eigen::Vector2d px =
          ProjectPoint(clip.frames[f].render, mask.cols, mask.rows, v.col(vertex).cast<double>());
      const int x = static_cast<int>(std::lround(px.x())), y = static_cast<int>(std::lround(px.y()));
      ++checked;
      const bool in_image = x >= 0 && y >= 0 && x < mask.cols && y < mask.rows;
      if (in_image && mask.at<std::uint8_t>(y, x) == 0) ++on_outline;
      if (!in_image || near_mask.at<std::uint8_t>(y, x) == 0) {
        ADD_FAILURE() << "frame " << f << ": iBUG " << id << " at " << px.transpose() << " is outside the mask";
      }
    }
  }
  std::printf(
      "%d feature points checked, %d on the outline (within a pixel of the mask); the head's mask is %.2f to "
      "%.2f of the image height\n",
      checked, on_outline, min_fill, max_fill);
  EXPECT_LT(on_outline, checked / 200);
  EXPECT_GT(checked, frames * 60);  // the model knows (nearly) all 68
  // The whole head (with hair cap and neck) is taller than the face region's 40 %.
  EXPECT_GT(min_fill, 0.4);
  EXPECT_LT(max_fill, 0.95);
}

TEST(TrackTruthClip, OutsideTheMaskIsTheBackgroundPlusNoiseAndTheTruthRerendersTheFrame) {
  const ClipTruth& clip = Truth();
  SyntheticClipRenderer& renderer = Renderer();
  for (int f : {0, 57, 150, 299}) {
    ASSERT_EQ(clip.frames[f].kind, FrameKind::kFace);
    const cv::Mat image = Image(f), frame_mask = Mask(f);
    cv::Mat outside;
    cv::bitwise_not(frame_mask, outside);
    const auto [mean_bg, sigma_bg] =
        DifferenceStats(image, clip.background_bgr8, Unclipped(clip.background_bgr8, outside));
    // The noise-free render of the frame's true parameters (a render without the face is the background).
    const Coefficients person = renderer.PersonAt(f);
    cv::Mat clean, mask;
    renderer.RenderFace(&person, clip.frames[f].render, 0, 0, &clean, &mask);
    EXPECT_EQ(cv::countNonZero(mask != frame_mask), 0) << "frame " << f;
    cv::Mat unclipped;
    cv::inRange(clean, cv::Scalar(16, 16, 16), cv::Scalar(239, 239, 239), unclipped);
    const auto [mean_all, sigma_all] = DifferenceStats(image, clean, unclipped);
    std::printf("frame %d: image - background outside the mask %.3f +- %.3f; image - clean render %.3f +- %.3f\n", f,
                mean_bg, sigma_bg, mean_all, sigma_all);
    // Noise of sigma 2 grey levels, rounded to integers (+1/12 variance).
    const double expected = std::sqrt(4.0 + 1.0 / 12);
    EXPECT_NEAR(sigma_bg, expected, 0.05 * expected);
    EXPECT_NEAR(sigma_all, expected, 0.05 * expected);
    EXPECT_NEAR(mean_bg, 0, 0.05);
    EXPECT_NEAR(mean_all, 0, 0.05);
  }
}

TEST(TrackTruthClip, BlackFramesAreBlackAndCutFramesShowAnotherFace) {
  const ClipTruth& clip = Truth();
  SyntheticClipRenderer& renderer = Renderer();
  EXPECT_NE(clip.identity.shape, clip.cut_identity.shape);
  int black = 0, cut = 0;
  for (int f = 0; f < clip.num_frames(); ++f) {
    const FrameKind kind = clip.frames[f].kind;
    if (kind == FrameKind::kBlack) {
      ++black;
      EXPECT_EQ(cv::countNonZero(Image(f).reshape(1)), 0) << "frame " << f;
      EXPECT_EQ(cv::countNonZero(Mask(f)), 0) << "frame " << f;
    } else if (kind == FrameKind::kCut) {
      ++cut;
      const cv::Mat shown = Mask(f);
      // The person would be elsewhere: the shown face's mask overlaps theirs by less than half.
      const Coefficients person = renderer.PersonAt(f);
      cv::Mat person_mask;
      renderer.RenderFace(&person, clip.frames[f].render, 0, 0, nullptr, &person_mask);
      const double both = cv::countNonZero(person_mask & shown);
      const double either = cv::countNonZero(person_mask | shown);
      EXPECT_LT(both / either, 0.5) << "frame " << f;
      EXPECT_GT(cv::countNonZero(shown), 640 * 480 / 20) << "frame " << f;
    }
  }
  EXPECT_EQ(black, 10);
  EXPECT_EQ(cut, 20);
  // The disruptions change only their frames: the same clip without them has the same other frames and truth.
  SyntheticClipOptions clean_options = IssueOptions();
  clean_options.black = clean_options.cut = FrameRange();
  SyntheticClipRenderer clean(Model(), clean_options);
  for (int f = 0; f < clip.num_frames(); ++f) {
    EXPECT_EQ(clean.truth().frames[f].render.rotation_rad, clip.frames[f].render.rotation_rad);
    EXPECT_EQ(clean.truth().frames[f].render.translation_mm, clip.frames[f].render.translation_mm);
    EXPECT_EQ(clean.truth().frames[f].gamma, clip.frames[f].gamma);
  }
  for (int f : {99, 110, 199, 220}) {
    cv::Mat image;
    clean.RenderFrame(f, &image, nullptr);
    EXPECT_EQ(DifferingBytes(image, Image(f)), 0) << "frame " << f;
  }
}

TEST(TrackTruthClip, TheMouthSpeaksTheSentenceAndTheAudioCoversTheClip) {
  const ClipTruth& clip = Truth();
  const MorphableModel& model = Model();
  const LipGauge gauge(model);
  const SyntheticClipRenderer& renderer = Renderer();
  std::vector<double> gap(static_cast<std::size_t>(clip.num_frames()));
  for (int f = 0; f < clip.num_frames(); ++f)
    gap[f] = gauge.GapMm(model.ComputeInstance(renderer.PersonAt(f)).vertices);
  auto gap_of = [&](const char* label) {
    Coefficients c = clip.identity;
    c.expression = model.ExpressionCoefficients(label);
    return gauge.GapMm(model.ComputeInstance(c).vertices);
  };
  const double pp = gap_of("PP"), aa = gap_of("aa");
  // Every bilabial closure reaches the model's closure, every "aa" opens the lips, within one frame of its key.
  int closures = 0, openings = 0;
  double worst_closure = 0, worst_opening = 1e9;
  for (const TimedViseme& v : clip.visemes) {
    const int f = FrameAt(v.key_ms, clip.options.fps);
    if (f < 1 || f + 1 >= clip.num_frames()) continue;
    const double lo = std::min({gap[f - 1], gap[f], gap[f + 1]}), hi = std::max({gap[f - 1], gap[f], gap[f + 1]});
    if (v.label == "PP") ++closures, worst_closure = std::max(worst_closure, lo);
    if (v.label == "aa") ++openings, worst_opening = std::min(worst_opening, hi);
  }
  std::printf(
      "%d repetitions of %.0f ms; lip gap: PP example %.2f mm, aa example %.2f mm; %d closures reach %.2f mm "
      "(worst), %d openings %.2f mm (worst)\n",
      clip.repetitions, clip.utterance_ms, pp, aa, closures, worst_closure, openings, worst_opening);
  EXPECT_GE(clip.repetitions, 3);
  EXPECT_GE(closures, 2 * clip.repetitions);  // "Bob", "may", "buy", ...
  EXPECT_GE(openings, clip.repetitions);
  EXPECT_LE(worst_closure, pp + 1.0);
  EXPECT_GE(worst_opening, 0.5 * aa);
  // At rest before the first word.
  EXPECT_EQ(clip.frames[0].gamma, clip.rest_gamma);
  // The speech: exactly the clip's length; sound in every repetition, silence in the gaps.
  EXPECT_NEAR(clip.speech.duration_ms(), 12000, 1000.0 / clip.speech.sample_rate_hz);
  for (int r = 0; r < clip.repetitions; ++r) {
    const double start = clip.options.speech_lead_ms + r * clip.period_ms;
    auto peak = [&](double from_ms, double to_ms) {
      float p = 0;
      for (auto i = static_cast<std::size_t>(from_ms * clip.speech.sample_rate_hz / 1000);
           i <
           std::min(clip.speech.samples.size(), static_cast<std::size_t>(to_ms * clip.speech.sample_rate_hz / 1000));
           ++i)
        p = std::max(p, std::abs(clip.speech.samples[i]));
      return p;
    };
    EXPECT_GT(peak(start, start + clip.utterance_ms), 0.1f) << "repetition " << r;
    EXPECT_EQ(peak(start + clip.utterance_ms + 1, start + clip.period_ms - 1), 0.0f) << "gap after repetition " << r;
  }
}

TEST(TrackTruthClip, RenderingIsDeterministicAndOrderIndependent) {
  // The shared renderer renders 151 then 150, a fresh one 150 alone.
  const cv::Mat a = Image(151), b = Image(150), mask = Mask(151);
  SyntheticClipRenderer renderer(Model(), IssueOptions());
  cv::Mat fresh, fresh_mask;
  renderer.RenderFrame(150, &fresh, nullptr);
  EXPECT_EQ(DifferingBytes(fresh, b), 0);
  renderer.RenderFrame(151, &fresh, &fresh_mask);
  EXPECT_EQ(DifferingBytes(fresh, a), 0);
  EXPECT_EQ(cv::countNonZero(fresh_mask != mask), 0);
  EXPECT_THROW(renderer.RenderFrame(300, &fresh, nullptr), OptionsError);
}

TEST(TrackTruthErrors, TheTruthHasZeroErrorAndUnitCorrelation) {
  const ClipTruth& clip = Truth();
  const TrackErrors e = EvaluateTrack(Model(), clip, TrueTrack(clip));
  std::printf("%s\n", e.Summary().c_str());
  EXPECT_EQ(e.face_frames, 270);
  EXPECT_LT(e.rotation_max_deg, 1e-6);
  EXPECT_LT(e.position_max_mm, 1e-9);
  ASSERT_EQ(e.gamma_r.size(), 4u);
  for (double r : e.gamma_r) EXPECT_NEAR(r, 1.0, 1e-12);
  ASSERT_EQ(e.recoveries.size(), 2u);
  EXPECT_EQ(e.recoveries[0].kind, FrameKind::kBlack);
  EXPECT_EQ(e.recoveries[1].kind, FrameKind::kCut);
  for (const Recovery& r : e.recoveries) {
    EXPECT_EQ(r.recovery_frames, 0);
    EXPECT_TRUE(r.all_flagged());
  }
  EXPECT_TRUE(std::isnan(e.rotation_deg[100]));
  EXPECT_TRUE(std::isnan(e.position_mm[205]));
  EXPECT_NEAR((FaceCentre(Model(), clip) - clip.face_centre_mm).norm(), 0, 1e-9);
}

TEST(TrackTruthErrors, KnownPerturbationsGiveKnownErrors) {
  const ClipTruth& clip = Truth();
  const MorphableModel& model = Model();
  const std::vector<TrackFrame> truth = TrueTrack(clip);
  // One degree more yaw: a rotation error of 1 degree; the face centre moves on a circle about the camera
  // frame's yaw axis through the origin of R: chord 2 sin(0.5 deg) times its distance from that axis.
  std::vector<TrackFrame> yawed = truth;
  for (TrackFrame& t : yawed) t.rotation_rad.y() += DegreesToRadians(1);
  const TrackErrors e = EvaluateTrack(model, clip, yawed);
  for (int f = 0; f < clip.num_frames(); ++f) {
    if (clip.frames[f].kind != FrameKind::kFace) continue;
    EXPECT_NEAR(e.rotation_deg[f], 1.0, 1e-9) << "frame " << f;
    const Eigen::Vector3d angles = clip.frames[f].render.rotation_rad;
    const Eigen::Vector3d u = Eigen::AngleAxisd(angles.y(), Eigen::Vector3d::UnitY()) *
                              (Eigen::AngleAxisd(angles.x(), Eigen::Vector3d::UnitX()) * clip.face_centre_mm);
    const double chord = 2 * std::sin(DegreesToRadians(0.5)) * std::hypot(u.x(), u.z());
    EXPECT_NEAR(e.position_mm[f], chord, 1e-9) << "frame " << f;
  }
  // A shifted position: (1, 2, 2) mm is 3 mm, sqrt(5) lateral and 2 deep.
  std::vector<TrackFrame> shifted = truth;
  for (TrackFrame& t : shifted) t.translation_mm += Eigen::Vector3d(1, 2, 2);
  const TrackErrors s = EvaluateTrack(model, clip, shifted);
  EXPECT_NEAR(s.position_p90_mm, 3, 1e-9);
  EXPECT_NEAR(s.lateral_p90_mm, std::sqrt(5.0), 1e-9);
  EXPECT_NEAR(s.depth_p90_mm, 2, 1e-9);
  EXPECT_LT(s.rotation_max_deg, 1e-6);
  // The worst decile: 10 degrees more yaw on 27 of the 270 face frames (10 %) leaves the 90th percentile at
  // 0; on 28 frames it is 10.
  for (int bad : {27, 28}) {
    std::vector<TrackFrame> some = truth;
    int n = 0;
    for (int f = 0; f < clip.num_frames() && n < bad; ++f) {
      if (clip.frames[f].kind == FrameKind::kFace && f % 7 == 0) some[f].rotation_rad.y() += DegreesToRadians(10), ++n;
    }
    ASSERT_EQ(n, bad);
    const TrackErrors p = EvaluateTrack(model, clip, some);
    EXPECT_NEAR(p.rotation_p90_deg, bad == 27 ? 0.0 : 10.0, 1e-6) << bad << " frames";
    EXPECT_NEAR(p.rotation_max_deg, 10.0, 1e-6);
  }
  // Drift: an error growing with time has a larger mean in the last 30 face frames than in the first.
  std::vector<TrackFrame> drifting = truth;
  for (int f = 0; f < clip.num_frames(); ++f) drifting[f].rotation_rad.x() += DegreesToRadians(0.01 * f);
  const TrackErrors d = EvaluateTrack(model, clip, drifting);
  EXPECT_NEAR(d.rotation_first_deg, 0.01 * 14.5, 1e-6);  // frames 0..29
  EXPECT_NEAR(d.rotation_last_deg, 0.01 * 284.5, 1e-6);  // frames 270..299
  // Mouth: an affine copy correlates perfectly, a negated one at -1, missing components at 0, and noise lowers r.
  std::vector<TrackFrame> mouth = truth;
  for (TrackFrame& t : mouth) {
    t.expression = 2.0 * t.expression.array() + 1.0;
    t.expression[1] = -t.expression[1];
    t.expression.conservativeResize(3);
  }
  const TrackErrors m = EvaluateTrack(model, clip, mouth);
  EXPECT_NEAR(m.gamma_r[0], 1.0, 1e-9);
  EXPECT_NEAR(m.gamma_r[1], -1.0, 1e-9);
  EXPECT_NEAR(m.gamma_r[2], 1.0, 1e-9);
  EXPECT_EQ(m.gamma_r[3], 0.0);
  std::vector<TrackFrame> noisy = truth;
  double sd = 0;
  {
    std::vector<double> g0;
    for (const ClipFrameTruth& f : clip.frames) g0.push_back(f.gamma[0]);
    double mean = 0;
    for (double g : g0) mean += g / g0.size();
    for (double g : g0) sd += (g - mean) * (g - mean) / g0.size();
    sd = std::sqrt(sd);
  }
  // Alternating +-sd on gamma_0: about half the variance is noise, r near 1/sqrt(2).
  for (int f = 0; f < clip.num_frames(); ++f) noisy[f].expression[0] += (f % 2 == 0 ? sd : -sd);
  const double r_noisy = EvaluateTrack(model, clip, noisy).gamma_r[0];
  EXPECT_NEAR(r_noisy, 1 / std::sqrt(2.0), 0.1);
}

TEST(TrackTruthErrors, RecoveryCountsTheFramesUntilTheTrackIsBackWithinBounds) {
  const ClipTruth& clip = Truth();
  std::vector<TrackFrame> track = TrueTrack(clip);
  // After the black frames (100..109): 3 degrees off for frames 110..113, then right: recovered after 4.
  for (int f = 110; f < 114; ++f) track[f].rotation_rad.y() += DegreesToRadians(3);
  // One black frame claims to be fine.
  track[105].status = TrackStatus::kOk;
  // After the cut (200..219): right at 220, 6 mm off at 221, right from 222: with 3 frames to hold, 2.
  track[221].translation_mm.x() += 6;
  const TrackErrors e = EvaluateTrack(Model(), clip, track);
  std::printf("%s\n", e.Summary().c_str());
  ASSERT_EQ(e.recoveries.size(), 2u);
  EXPECT_EQ(e.recoveries[0].recovery_frames, 4);
  EXPECT_EQ(e.recoveries[0].flagged_frames, 9);
  EXPECT_FALSE(e.recoveries[0].all_flagged());
  EXPECT_EQ(e.recoveries[1].recovery_frames, 2);
  EXPECT_TRUE(e.recoveries[1].all_flagged());
  // Never back: -1.
  for (int f = 220; f < clip.num_frames(); ++f) track[f].rotation_rad.x() += DegreesToRadians(5);
  EXPECT_EQ(EvaluateTrack(Model(), clip, track).recoveries[1].recovery_frames, -1);
  // One line errors for bad input.
  track.pop_back();
  EXPECT_THROW(EvaluateTrack(Model(), clip, track), OptionsError);
  TrackErrorOptions bad;
  bad.hold_frames = 0;
  EXPECT_EQ(OptionsProblem(bad), "TrackErrorOptions.hold_frames = 0: must be >= 1");
}

TEST(TrackTruthFiles, TheMp4DecodesToTheFramesAndTheTruthFileReadsBack) {
  const auto t0 = Clock::now();
  SyntheticClip clip = MakeSyntheticClip(Model(), IssueOptions());
  const auto t1 = Clock::now();
  mm::testing::TempDir dir;
  WriteClipVideo(&clip, dir.File("clip.mp4"));
  std::printf("made the clip in memory in %.1f s; wrote the MP4 in %.1f s (%.1f MB)\n",
              std::chrono::duration<double>(t1 - t0).count(), std::chrono::duration<double>(Clock::now() - t1).count(),
              fs::file_size(dir.File("clip.mp4")) / 1e6);
  ASSERT_EQ(clip.images.size(), 300u);
  ASSERT_EQ(clip.masks.size(), 300u);
  // The same frames as the renderer's, one by one.
  for (int f : {0, 105, 210, 299}) {
    EXPECT_EQ(DifferingBytes(clip.images[f], Image(f)), 0) << "frame " << f;
    EXPECT_EQ(DifferingBytes(clip.masks[f], Mask(f)), 0) << "frame " << f;
  }
  EXPECT_EQ(dir.Names(),
            (std::vector<std::string>{"clip.background.png", "clip.mp4", "clip.speech.wav", "clip.truth.json"}));
  const MediaInfo info = ProbeMedia(dir.File("clip.mp4"));
  EXPECT_EQ(info.video_frames, 300);
  EXPECT_NEAR(info.fps, 25, 1e-6);
  EXPECT_EQ(info.audio_codec, "aac");
  EXPECT_NEAR(info.video_duration_s, 12, 1e-3);

  // Within the noise: the decoded frames against the noise-free truth (every 10th face frame re-rendered
  // without noise), compared with a lossless encoding of the same frames (crf 0: what yuv420p itself loses,
  // the chroma at half resolution). crf 12 may add at most 10 % to that; it even removes some noise.
  SyntheticClipRenderer& renderer = Renderer();
  std::vector<cv::Mat> clean(300);
  for (int f = 0; f < 300; f += 10) {
    if (clip.frames[f].kind != FrameKind::kFace) continue;
    const Coefficients person = renderer.PersonAt(f);
    renderer.RenderFace(&person, clip.frames[f].render, 0, 0, &clean[f], nullptr);
  }
  struct Decoded {
    int frames = 0;
    double luma_to_clean = 0;    // mean over the re-rendered frames, RMS grey levels
    double worst_to_frames = 0;  // the largest RMS (BGR) against the in-memory frames
  };
  auto decode = [&](const std::string& path) {
    Decoded d;
    VideoReader reader(path);
    EXPECT_EQ(reader.width(), 640);
    EXPECT_EQ(reader.height(), 480);
    auto luma = [](const cv::Mat& bgr) {
      cv::Mat y;
      cv::cvtColor(bgr, y, cv::COLOR_BGR2GRAY);
      return y;
    };
    cv::Mat frame;
    int compared = 0;
    while (reader.Read(&frame) && d.frames < 300) {
      d.worst_to_frames =
          std::max(d.worst_to_frames, cv::norm(frame, clip.images[d.frames]) / std::sqrt(640.0 * 480 * 3));
      if (!clean[d.frames].empty()) {
        d.luma_to_clean += cv::norm(luma(frame), luma(clean[d.frames])) / std::sqrt(640.0 * 480);
        ++compared;
      }
      ++d.frames;
    }
    d.luma_to_clean /= std::max(1, compared);
    return d;
  };
  const Decoded crf12 = decode(dir.File("clip.mp4"));
  SyntheticClip lossless_clip = clip;
  WriteClipVideo(&lossless_clip, dir.File("lossless.mp4"), 0);
  const Decoded lossless = decode(dir.File("lossless.mp4"));
  std::printf(
      "decoded %d frames; luma RMS to the noise-free truth: crf 12 %.2f, lossless %.2f grey levels; worst "
      "RMS to the frames %.2f\n",
      crf12.frames, crf12.luma_to_clean, lossless.luma_to_clean, crf12.worst_to_frames);
  EXPECT_EQ(crf12.frames, 300);
  EXPECT_LE(crf12.luma_to_clean, 1.1 * lossless.luma_to_clean);
  // Every frame in its place: a frame out of order would differ by tens of grey levels.
  EXPECT_LT(crf12.worst_to_frames, 3 * clip.options.noise_sigma);

  const ClipTruth loaded = LoadClipTruth(dir.File("clip.truth.json"));
  EXPECT_EQ(loaded.video_path, dir.File("clip.mp4"));
  ASSERT_EQ(loaded.num_frames(), 300);
  for (int f = 0; f < 300; ++f) {
    EXPECT_EQ(loaded.frames[f].kind, clip.frames[f].kind);
    EXPECT_EQ(loaded.frames[f].render.rotation_rad, clip.frames[f].render.rotation_rad);
    EXPECT_EQ(loaded.frames[f].render.translation_mm, clip.frames[f].render.translation_mm);
    EXPECT_EQ(loaded.frames[f].render.light_direction, clip.frames[f].render.light_direction);
    EXPECT_EQ(loaded.frames[f].gamma, clip.frames[f].gamma);
    if (clip.frames[f].kind == FrameKind::kCut) {
      EXPECT_EQ(loaded.frames[f].cut_gamma, clip.frames[f].cut_gamma);
    }
  }
  EXPECT_EQ(loaded.identity.shape, clip.identity.shape);
  EXPECT_EQ(loaded.visemes.size(), clip.visemes.size());
  EXPECT_EQ(loaded.speech.samples.size(), clip.speech.samples.size());
  EXPECT_EQ(DifferingBytes(loaded.background_bgr8, clip.background_bgr8), 0);
  // The loaded truth renders the same frames.
  SyntheticClipRenderer again(Model(), loaded);
  cv::Mat image;
  again.RenderFrame(210, &image, nullptr);
  EXPECT_EQ(DifferingBytes(image, clip.images[210]), 0);

  // Bad files: one line naming the file and the item.
  auto error_of = [&](const std::string& text) {
    mm::testing::WriteText(dir.File("bad.json"), text);
    try {
      LoadClipTruth(dir.File("bad.json"));
    } catch (const FormatError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(error_of("{\"format\": \"mm-fit\", \"version\": \"1.0\"}").find("format"), std::string::npos);
  EXPECT_NE(error_of("{\"format\": \"mm-track-truth\", \"version\": \"2.0\"}").find("major version 1"),
            std::string::npos);
  EXPECT_NE(error_of("{\"format\": \"mm-track-truth\", \"version\": \"1.0\"}").find("options: expected present"),
            std::string::npos);
  EXPECT_NE(error_of("not json").find("valid JSON"), std::string::npos);
  for (const char* text : {"{}", "[1, 2]", "{\"format\": 7}"}) EXPECT_EQ(error_of(text).find('\n'), std::string::npos);
}

TEST(TrackTruthFiles, TheStreamingWriterRendersAsItGoes) {
  SyntheticClipOptions o = IssueOptions();
  o.frames = 30;
  o.black = {10, 2};
  o.cut = FrameRange();
  SyntheticClipRenderer renderer(Model(), o);
  mm::testing::TempDir dir;
  const ClipTruth written = WriteClipVideo(&renderer, dir.File("short.mp4"));
  EXPECT_EQ(written.truth_path, dir.File("short.truth.json"));
  EXPECT_EQ(ProbeMedia(dir.File("short.mp4")).video_frames, 30);
  const ClipTruth loaded = LoadClipTruth(written.truth_path);
  EXPECT_EQ(loaded.frames[11].kind, FrameKind::kBlack);
  EXPECT_EQ(loaded.frames[29].render.rotation_rad, written.frames[29].render.rotation_rad);
}

TEST(TrackTruthOptions, BadOptionsGiveOneLineErrors) {
  SyntheticClipOptions o;
  EXPECT_EQ(OptionsProblem(o), "");
  o.width = 641;
  EXPECT_EQ(OptionsProblem(o), "SyntheticClipOptions.width = 641: must be even and in 16..4096");
  o = SyntheticClipOptions();
  o.black = {295, 10};
  EXPECT_EQ(OptionsProblem(o),
            "SyntheticClipOptions.black = 295: first .. first + count must lie within the clip's 300 frames");
  o = SyntheticClipOptions();
  o.black = {100, 10};
  o.cut = {105, 20};
  EXPECT_EQ(OptionsProblem(o), "SyntheticClipOptions.cut = 105: must not overlap black (100 + 10)");
  o = SyntheticClipOptions();
  o.noise_sigma = -1;
  EXPECT_EQ(OptionsProblem(o), "SyntheticClipOptions.noise_sigma = -1: must be in [0, 50]");
  o = SyntheticClipOptions();
  o.voice.rate_wpm = 10;
  EXPECT_NE(OptionsProblem(o).find("SyntheticClipOptions.voice: TextToSpeechOptions.rate_wpm = 10"), std::string::npos);
  o = SyntheticClipOptions();
  o.background_path = "/nonexistent/photo.png";
  EXPECT_THROW(SyntheticClipRenderer(Model(), o), FormatError);
}

// Two strips to look at: the clip turning and speaking (every 25th frame), and the disruptions.
TEST(TrackTruthFigures, WritesStripsOfFrames) {
  const ClipTruth& clip = Truth();
  std::vector<cv::Mat> frames;
  std::vector<std::string> captions;
  for (int f = 0; f < clip.num_frames(); f += 25) {
    frames.push_back(Image(f));
    const Eigen::Vector3d deg = clip.frames[f].render.rotation_rad * (180 / kPi);
    char caption[96];
    std::snprintf(caption, sizeof caption, "%d  yaw %.0f pitch %.0f  g0 %.1f", f, deg.y(), deg.x(),
                  clip.frames[f].gamma[0]);
    captions.emplace_back(caption);
  }
  const std::string motion = ScratchDir() + "/track-truth-motion.png";
  WritePngAtomically(MakeFrameStrip(frames, 4, 320, captions), motion);
  frames.clear();
  captions.clear();
  // A speaking close-up: frames around the first repetition, cropped to the face.
  for (int f : {99, 100, 109, 110, 199, 200, 219, 220}) {
    cv::Mat shown = Image(f);
    std::vector<std::vector<cv::Point>> outline;
    cv::findContours(Mask(f), outline, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
    cv::drawContours(shown, outline, -1, cv::Scalar(0, 255, 255), 1, cv::LINE_AA);
    frames.push_back(shown);
    captions.push_back(std::to_string(f) + " " + FrameKindName(clip.frames[f].kind) + " (mask outlined)");
  }
  const std::string disruptions = ScratchDir() + "/track-truth-disruptions.png";
  WritePngAtomically(MakeFrameStrip(frames, 4, 320, captions), disruptions);
  frames.clear();
  captions.clear();
  const int first = FrameAt(clip.options.speech_lead_ms, clip.options.fps);
  for (int f = first; f < first + 16; ++f) {
    const cv::Rect box = cv::boundingRect(Mask(f));
    // The face: from the brows to below the chin, without the cap and most of the neck.
    const cv::Rect face(box.x, box.y + box.height * 3 / 20, box.width, box.height / 2);
    frames.push_back(Image(f)(face & cv::Rect(0, 0, 640, 480)).clone());
    std::string nearest = "rest";
    double best = 60;
    for (const TimedViseme& v : clip.visemes) {
      if (std::abs(v.key_ms - clip.frames[f].time_ms) < best)
        best = std::abs(v.key_ms - clip.frames[f].time_ms), nearest = v.label;
    }
    captions.push_back(std::to_string(f) + " " + nearest);
  }
  const std::string speech = ScratchDir() + "/track-truth-speech.png";
  WritePngAtomically(MakeFrameStrip(frames, 8, 160, captions), speech);
  std::printf("wrote %s, %s and %s\n", motion.c_str(), disruptions.c_str(), speech.c_str());
  EXPECT_TRUE(fs::exists(motion));
  EXPECT_TRUE(fs::exists(disruptions));
  EXPECT_TRUE(fs::exists(speech));
}

}  // namespace
}  // namespace mm::track_truth
