// Video reanimation (seed paper section 4) against a synthetic clip with known truth (video_clip.h): the
// model's face talking and moving over a fixed, finely textured background, its track the truth itself.
// Closing the mouth where the truth was open reveals background: where a neighbouring frame within 10
// showed it, the output must be the true background; re-rendering the tracked mouths must give the input
// back; lost frames pass through; bad inputs are one-line errors.
#include "runtime/reanimate/video_reanimator.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "formats/error.h"
#include "runtime/reanimate/mouth_trajectory.h"
#include "runtime/video/frame_strip.h"
#include "tests/runtime/reanimate/pixel_differences.h"
#include "tests/runtime/reanimate/reanimate_model.h"
#include "tests/runtime/reanimate/video_clip.h"

namespace mm {
namespace {

constexpr int kWidth = 320, kHeight = 240, kFrames = 36, kTalking = 18;

const MorphableModel& Model() {
  static const std::unique_ptr<MorphableModel> model =
      std::make_unique<MorphableModel>(MorphableModel::Load(testing::ReanimateTestModel()));
  return *model;
}

const testing::SyntheticClip& Clip() {
  static const testing::SyntheticClip clip = testing::MakeSyntheticClip(Model(), kWidth, kHeight, kFrames, kTalking);
  return clip;
}

using testing::Differences;
using testing::Percentile;

double Mean(const std::vector<int>& v) {
  double sum = 0;
  for (int x : v) sum += x;
  return v.empty() ? 0.0 : sum / static_cast<double>(v.size());
}

// Every frame of the clip through `reanimator` with the mouths gammas(f), in the streaming order a tool
// uses (add frames until the next one can be rendered, render it).
template <typename Gammas, typename Check>
void Stream(VideoReanimator* reanimator, const std::vector<cv::Mat>& frames, const Gammas& gammas, const Check& check) {
  std::size_t next_input = 0;
  cv::Mat out;
  for (int f = 0; f < static_cast<int>(frames.size()); ++f) {
    while (!reanimator->CanRender(f)) {
      if (next_input < frames.size()) {
        reanimator->AddFrame(frames[next_input++]);
      } else {
        reanimator->EndOfVideo();
      }
    }
    reanimator->Render(f, gammas(f), &out);
    check(f, out);
  }
}

// True where frame g shows the background itself at the pixel and its 8 neighbours (no face there, not
// even the anti-aliased outline's share).
cv::Mat ShowsBackground(const cv::Mat& frame, const cv::Mat& background) {
  cv::Mat diff;
  cv::absdiff(frame, background, diff);
  cv::Mat grey;
  cv::transform(diff, grey, cv::Matx13f(1, 1, 1));
  cv::Mat face = grey > 0;
  cv::dilate(face, face, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
  return face == 0;
}

TEST(VideoReanimatorTest, RevealedPixelsAreTheTrueBackgroundWhereANeighbourShowedIt) {
  const MorphableModel& model = Model();
  const testing::SyntheticClip& clip = Clip();
  VideoReanimator reanimator(model, clip.track);
  const Eigen::VectorXf closed = NeutralMouth(model);
  std::vector<cv::Mat> shows;
  for (const cv::Mat& frame : clip.frames) shows.push_back(ShowsBackground(frame, clip.background));

  std::vector<int> shown_diff, unshown_to_background, unshown_to_old;
  int frames_with_neighbours = 0, frames_with_continuation = 0;
  std::vector<cv::Mat> strip;
  std::vector<std::string> captions;
  Stream(
      &reanimator, clip.frames, [&](int) { return std::vector<Eigen::VectorXf>{closed}; },
      [&](int f, const cv::Mat& out) {
        // Revealed: the tracked (true) face covered the pixel, the new one does not.
        const cv::Mat revealed = reanimator.TrackedFaceMask(f) & (reanimator.last_face_mask() == 0);
        cv::Mat shown(revealed.size(), CV_8U, cv::Scalar(0));
        for (int g = std::max(0, f - 10); g <= std::min(kFrames - 1, f + 10); ++g) {
          if (g != f) shown |= shows[static_cast<std::size_t>(g)];
        }
        const cv::Mat revealed_shown = revealed & shown, revealed_unshown = revealed & (shown == 0);
        const std::vector<int> d = Differences(out, clip.background, revealed_shown);
        shown_diff.insert(shown_diff.end(), d.begin(), d.end());
        const std::vector<int> b = Differences(out, clip.background, revealed_unshown);
        const std::vector<int> o = Differences(out, clip.frames[static_cast<std::size_t>(f)], revealed_unshown);
        unshown_to_background.insert(unshown_to_background.end(), b.begin(), b.end());
        unshown_to_old.insert(unshown_to_old.end(), o.begin(), o.end());
        frames_with_neighbours += reanimator.last_report().from_neighbours_px > 0;
        frames_with_continuation += reanimator.last_report().continued_px > 0;
        // Outside the tracked and the new face, nothing changes.
        const cv::Mat elsewhere = (reanimator.TrackedFaceMask(f) == 0) & (reanimator.last_face_mask() == 0);
        EXPECT_EQ(Differences(out, clip.frames[static_cast<std::size_t>(f)], elsewhere).back(), 0) << "frame " << f;
        if (f % 6 == 0) {
          const cv::Rect box = reanimator.last_report().region;
          cv::Mat pair;
          cv::hconcat(clip.frames[static_cast<std::size_t>(f)](box), out(box), pair);
          strip.push_back(pair);
          captions.push_back("frame " + std::to_string(f) + " jaw " +
                             std::to_string(clip.jaw[static_cast<std::size_t>(f)]).substr(0, 4));
        }
      });
  std::sort(shown_diff.begin(), shown_diff.end());
  std::sort(unshown_to_background.begin(), unshown_to_background.end());
  std::sort(unshown_to_old.begin(), unshown_to_old.end());
  std::printf(
      "revealed and shown by a neighbour: %zu px over the clip, difference to the true background mean %.3f, p99 "
      "%.0f, max %d grey levels (%d frames took neighbours' pixels)\n",
      shown_diff.size(), Mean(shown_diff), Percentile(shown_diff, 0.99), shown_diff.empty() ? -1 : shown_diff.back(),
      frames_with_neighbours);
  std::printf(
      "revealed, no neighbour showed it: %zu px (%d frames continued): to the true background median %.0f, to the old "
      "face median %.0f grey levels\n",
      unshown_to_background.size(), frames_with_continuation, Percentile(unshown_to_background, 0.5),
      Percentile(unshown_to_old, 0.5));
  // The clip reveals enough to measure, both ways.
  ASSERT_GT(shown_diff.size(), 500u);
  ASSERT_GT(unshown_to_background.size(), 200u);
  // "The pixels equal the true background from the neighbouring frames": within a few grey levels.
  EXPECT_LE(Percentile(shown_diff, 0.99), 2.0);
  EXPECT_LE(Mean(shown_diff), 0.5);
  EXPECT_LE(shown_diff.back(), 8);
  // Where no neighbour showed it: the continued background (section 3.3), nearer the true background than
  // the old face is.
  EXPECT_LT(Percentile(unshown_to_background, 0.5), Percentile(unshown_to_old, 0.5));
  EXPECT_GT(frames_with_continuation, 0);

  if (const char* dir = std::getenv("MM_REANIMATE_TEST_PICTURES")) {
    cv::imwrite(std::string(dir) + "/video-closed-strip.png", MakeFrameStrip(strip, 6, 200, captions));
  }
}

// The new mouth ("oh") on every fifth frame against a direct render of the same instance with the frame's
// pose, inside the new face: the skin (the frame's own pixels moved and reshaded) within a few grey levels;
// the mouth (lips, teeth, interior and a rim of 3 px: partly the frame's pixels of another mouth, partly
// the rendered colour without anti-aliasing, against the direct render's 3 x 3) within a looser bound.
TEST(VideoReanimatorTest, TheNewFaceEqualsADirectRenderWithTheFramesPose) {
  const MorphableModel& model = Model();
  const testing::SyntheticClip& clip = Clip();
  VideoReanimationOptions options;
  options.still.cavity_light = 1;  // the direct render has no cavity shading: like with like
  VideoReanimator reanimator(model, clip.track, options);
  const Eigen::VectorXf mouth = ExpressionMouth(model, "oh");
  Coefficients c;
  c.expression = mouth;
  const Instance instance = model.ComputeInstance(c);
  std::vector<int> skin, inner_mouth, still_skin, to_still;
  Stream(
      &reanimator, clip.frames, [&](int) { return std::vector<Eigen::VectorXf>{mouth}; },
      [&](int f, const cv::Mat& out) {
        if (f % 5 != 0) return;
        RenderParameters p = clip.track.render;
        p.rotation_rad = clip.track.frames[static_cast<std::size_t>(f)].rotation_rad;
        p.translation_mm = clip.track.frames[static_cast<std::size_t>(f)].translation_mm;
        const cv::Mat direct =
            testing::RenderScene(model, instance.vertices, instance.albedo, p, clip.background, 0, 1).image;
        // The segments of the new face.
        Renderer renderer;
        RenderOptions ro;
        ro.width = kWidth;
        ro.height = kHeight;
        RenderedImage segments;
        renderer.Render(model, instance, p, ro, &segments);
        cv::Mat is_mouth(kHeight, kWidth, CV_8U, cv::Scalar(0));
        for (int i = 0; i < kWidth * kHeight; ++i) {
          const std::uint8_t sg = segments.segment[static_cast<std::size_t>(i)];
          if (sg == static_cast<std::uint8_t>(Segment::kLips) ||
              sg == static_cast<std::uint8_t>(Segment::kMouthInterior) ||
              sg == static_cast<std::uint8_t>(Segment::kUpperTeeth) ||
              sg == static_cast<std::uint8_t>(Segment::kLowerTeeth)) {
            is_mouth.data[i] = 255;
          }
        }
        // Inside the new face, 2 px from its outline (the outline is anti-aliased differently).
        cv::Mat inside;
        cv::erode(reanimator.last_face_mask(), inside, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)));
        // The mouth with a rim of 3 px (the skin next to the lips takes the lips' blurred edge of the frame).
        cv::dilate(is_mouth, is_mouth, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(7, 7)));
        const std::vector<int> d = Differences(out, direct, inside & (is_mouth == 0));
        const std::vector<int> m = Differences(out, direct, inside & is_mouth);
        skin.insert(skin.end(), d.begin(), d.end());
        inner_mouth.insert(inner_mouth.end(), m.begin(), m.end());
        // The still version on this frame alone (its fit: the frame's track), with the same mouth.
        FitFile fit;
        fit.shape_coefficients = clip.track.shape_coefficients;
        fit.color_coefficients = clip.track.color_coefficients;
        fit.expression_coefficients = clip.track.frames[static_cast<std::size_t>(f)].expression;
        fit.render = p;
        StillReanimator still(model, fit, clip.frames[static_cast<std::size_t>(f)], options.still);
        cv::Mat still_out;
        still.RenderFrame(mouth, &still_out);
        const std::vector<int> sd = Differences(still_out, direct, inside & (is_mouth == 0));
        still_skin.insert(still_skin.end(), sd.begin(), sd.end());
        const std::vector<int> vs = Differences(out, still_out, inside);
        to_still.insert(to_still.end(), vs.begin(), vs.end());
        if (const char* dir = std::getenv("MM_REANIMATE_TEST_PICTURES")) {
          cv::Mat diff;
          cv::absdiff(out, direct, diff);
          const cv::Rect box = reanimator.last_report().region;
          cv::Mat row;
          cv::hconcat(
              std::vector<cv::Mat>{clip.frames[static_cast<std::size_t>(f)](box), out(box), direct(box), diff(box) * 4},
              row);
          cv::resize(row, row, cv::Size(), 3, 3, cv::INTER_NEAREST);
          cv::imwrite(std::string(dir) + "/video-direct-" + std::to_string(f) + ".png", row);
          cv::Mat grey_diff;
          cv::cvtColor(diff, grey_diff, cv::COLOR_BGR2GRAY);
          cv::Mat err = ((grey_diff > 3) & inside & (is_mouth == 0))(box);
          cv::resize(err, err, cv::Size(), 3, 3, cv::INTER_NEAREST);
          cv::imwrite(std::string(dir) + "/video-direct-err-" + std::to_string(f) + ".png", err);
        }
      });
  for (auto* v : {&skin, &inner_mouth, &still_skin, &to_still}) std::sort(v->begin(), v->end());
  std::printf(
      "inside the new face vs a direct render, 8 frames: skin (%zu px) mean %.2f, p95 %.0f, p99 %.0f; mouth (%zu px) "
      "mean %.2f, p50 %.0f, p95 %.0f grey levels; the still version's skin mean %.2f, p95 %.0f\n",
      skin.size(), Mean(skin), Percentile(skin, 0.95), Percentile(skin, 0.99), inner_mouth.size(), Mean(inner_mouth),
      Percentile(inner_mouth, 0.5), Percentile(inner_mouth, 0.95), Mean(still_skin), Percentile(still_skin, 0.95));
  std::printf(
      "vs the still version frame by frame, inside the face: p95 %.0f, p99 %.0f, p99.9 %.0f, max %d grey levels\n",
      Percentile(to_still, 0.95), Percentile(to_still, 0.99), Percentile(to_still, 0.999), to_still.back());
  ASSERT_GT(skin.size(), 20000u);
  ASSERT_GT(inner_mouth.size(), 1000u);
  // The still version's colour transfer, frame by frame (but where points moved by more than a pixel from
  // where the frame did not show them clearly: rendered_where_unseen).
  EXPECT_LE(Percentile(to_still, 0.95), 1.0);
  EXPECT_LE(Percentile(to_still, 0.99), 3.0);
  // And so its accuracy on this model (the image's anti-aliased texture resampled where the skin moves):
  // the skin within a few grey levels of the direct render, the mouth looser.
  EXPECT_LE(Percentile(skin, 0.95), 6.0);
  EXPECT_LE(Mean(skin), 2.0);
  EXPECT_LE(Mean(inner_mouth), 12.0);
}

TEST(VideoReanimatorTest, TheTrackedMouthsGiveTheInputBack) {
  const MorphableModel& model = Model();
  const testing::SyntheticClip& clip = Clip();
  VideoReanimator reanimator(model, clip.track);
  std::vector<int> face, outside;
  Stream(
      &reanimator, clip.frames, [&](int f) { return std::vector<Eigen::VectorXf>{reanimator.TrackedGamma(f)}; },
      [&](int f, const cv::Mat& out) {
        const cv::Mat& frame = clip.frames[static_cast<std::size_t>(f)];
        const cv::Mat on = reanimator.TrackedFaceMask(f) | reanimator.last_face_mask();
        const std::vector<int> d = Differences(out, frame, on), e = Differences(out, frame, on == 0);
        face.insert(face.end(), d.begin(), d.end());
        outside.insert(outside.end(), e.begin(), e.end());
        EXPECT_EQ(reanimator.last_report().revealed_px, 0) << "frame " << f;
      });
  std::sort(face.begin(), face.end());
  std::sort(outside.begin(), outside.end());
  std::printf(
      "tracked mouths re-rendered: on the face (%zu px) mean %.4f, p99.9 %.0f, max %d grey levels; elsewhere max %d\n",
      face.size(), Mean(face), Percentile(face, 0.999), face.back(), outside.back());
  EXPECT_LE(Percentile(face, 0.999), 1.0);
  EXPECT_LE(face.back(), 3);
  EXPECT_EQ(outside.back(), 0);
}

TEST(VideoReanimatorTest, LostFramesPassThroughAndLendNoBackground) {
  const MorphableModel& model = Model();
  const testing::SyntheticClip& clip = Clip();
  TrackFile track = clip.track;
  // Frame 12 lost; for frame 20 every other frame lost: its revealed pixels can only be continued.
  track.frames[12].status = TrackStatus::kLost;
  for (int f = 8; f < kFrames; ++f) {
    if (f != 20 && f != 12) track.frames[static_cast<std::size_t>(f)].status = TrackStatus::kLost;
  }
  VideoReanimator reanimator(model, track);
  const Eigen::VectorXf closed = NeutralMouth(model);
  Stream(
      &reanimator, clip.frames, [&](int) { return std::vector<Eigen::VectorXf>{closed}; },
      [&](int f, const cv::Mat& out) {
        const cv::Mat& frame = clip.frames[static_cast<std::size_t>(f)];
        if (track.frames[static_cast<std::size_t>(f)].status == TrackStatus::kLost) {
          EXPECT_TRUE(reanimator.last_report().passed_through) << "frame " << f;
          EXPECT_EQ(cv::norm(out, frame, cv::NORM_INF), 0) << "frame " << f;
        } else {
          EXPECT_FALSE(reanimator.last_report().passed_through) << "frame " << f;
          if (clip.jaw[static_cast<std::size_t>(f)] > 0.2) {
            EXPECT_GT(cv::norm(out, frame, cv::NORM_INF), 20) << "frame " << f;
          }
        }
        if (f == 20) {
          EXPECT_GT(reanimator.last_report().revealed_px, 100);
          EXPECT_EQ(reanimator.last_report().from_neighbours_px, 0);
          EXPECT_EQ(reanimator.last_report().continued_px, reanimator.last_report().revealed_px);
        }
      });
}

TEST(VideoReanimatorTest, KeepsOnlyTheWindowAndHoldsTheLastFrame) {
  const MorphableModel& model = Model();
  const testing::SyntheticClip& clip = Clip();
  VideoReanimator reanimator(model, clip.track);
  const std::vector<Eigen::VectorXf> closed{NeutralMouth(model)};
  cv::Mat out;
  for (int f = 0; f < 10; ++f) reanimator.AddFrame(clip.frames[static_cast<std::size_t>(f)]);
  EXPECT_FALSE(reanimator.CanRender(0));  // frames 1..10 are needed first
  EXPECT_THROW(reanimator.Render(0, closed, &out), OptionsError);
  reanimator.AddFrame(clip.frames[10]);
  EXPECT_TRUE(reanimator.CanRender(0));
  for (int f = 11; f < 30; ++f) reanimator.AddFrame(clip.frames[static_cast<std::size_t>(f)]);
  reanimator.Render(19, closed, &out);
  // Frames before 19 - 10 are gone.
  EXPECT_THROW(reanimator.TrackedFaceMask(8), OptionsError);
  EXPECT_FALSE(reanimator.TrackedFaceMask(9).empty());
  EXPECT_THROW(reanimator.Render(8, closed, &out), OptionsError);
  for (int f = 30; f < kFrames; ++f) reanimator.AddFrame(clip.frames[static_cast<std::size_t>(f)]);
  EXPECT_FALSE(reanimator.CanRender(kFrames - 1));
  reanimator.EndOfVideo();
  EXPECT_THROW(reanimator.AddFrame(clip.frames[0]), OptionsError);
  // The last frame again and again (holding it while the speech goes on): the same picture.
  cv::Mat first, again;
  reanimator.Render(kFrames - 1, closed, &first);
  reanimator.Render(kFrames - 1, closed, &again);
  EXPECT_EQ(cv::norm(first, again, cv::NORM_INF), 0);
  EXPECT_THROW(reanimator.TrackedFaceMask(kFrames - 12), OptionsError);
}

TEST(VideoReanimatorTest, MotionBlurRendersOnlySubframesThatMove) {
  const MorphableModel& model = Model();
  const testing::SyntheticClip& clip = Clip();
  VideoReanimator reanimator(model, clip.track);
  for (int f = 0; f <= 15; ++f) reanimator.AddFrame(clip.frames[static_cast<std::size_t>(f)]);
  const Eigen::VectorXf closed = NeutralMouth(model), open = ExpressionMouth(model, "aa");
  cv::Mat at_rest, moving, closed_frame, open_frame;
  reanimator.Render(4, {closed, closed, closed, closed}, &at_rest);
  EXPECT_EQ(reanimator.last_report().subframes, 1);
  reanimator.Render(4, {closed}, &closed_frame);
  EXPECT_EQ(cv::norm(at_rest, closed_frame, cv::NORM_INF), 0);
  const cv::Mat closed_mask = reanimator.last_face_mask().clone();
  reanimator.Render(4, {open}, &open_frame);
  const cv::Mat open_mask = reanimator.last_face_mask().clone();
  reanimator.Render(4, {closed, open}, &moving);
  EXPECT_EQ(reanimator.last_report().subframes, 2);
  // The blurred frame is the mean of the two within a grey level (rounding) where both faces cover the
  // pixel, 1 px from their outlines (the background under a sub-frame's revealed pixels depends on what
  // all sub-frames reveal).
  cv::Mat mean, both;
  cv::addWeighted(closed_frame, 0.5, open_frame, 0.5, 0, mean);
  cv::erode(closed_mask & open_mask, both, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
  const std::vector<int> d = Differences(moving, mean, both);
  ASSERT_GT(d.size(), 5000u);
  // (A few pixels at the teeth's edges may rasterize differently: the frames' regions differ.)
  EXPECT_LE(Percentile(d, 0.999), 1.0);
  EXPECT_GT(cv::norm(moving, closed_frame, cv::NORM_INF), 20);
}

TEST(VideoReanimatorTest, BadInputsAreOneLineErrors) {
  const MorphableModel& model = Model();
  const testing::SyntheticClip& clip = Clip();
  auto one_line = [](const std::exception& e) { return std::string(e.what()).find('\n') == std::string::npos; };
  // A track of another model: one shape coefficient too many.
  TrackFile other = clip.track;
  other.shape_coefficients.conservativeResize(other.shape_coefficients.size() + 1);
  other.shape_coefficients[other.shape_coefficients.size() - 1] = 0;
  try {
    VideoReanimator r(model, other);
    ADD_FAILURE() << "a track of another model was accepted";
  } catch (const OptionsError& e) {
    EXPECT_TRUE(one_line(e)) << e.what();
  }
  // Another model's mouth size in a frame, a texture of the wrong size, no frames.
  other = clip.track;
  other.frames[3].expression.conservativeResize(2);
  EXPECT_THROW(VideoReanimator(model, other), OptionsError);
  other = clip.track;
  other.extracted_texture = Eigen::VectorXf::Zero(30);
  EXPECT_THROW(VideoReanimator(model, other), OptionsError);
  other = clip.track;
  other.frames.clear();
  EXPECT_THROW(VideoReanimator(model, other), OptionsError);
  // Options out of range.
  VideoReanimationOptions options;
  options.background_window_frames = -1;
  EXPECT_THROW(VideoReanimator(model, clip.track, options), OptionsError);
  // A frame of another size, a gamma of another size.
  VideoReanimator r(model, clip.track);
  cv::Mat small;
  cv::resize(clip.frames[0], small, cv::Size(160, 120));
  try {
    r.AddFrame(small);
    ADD_FAILURE() << "a frame of another size was accepted";
  } catch (const OptionsError& e) {
    EXPECT_TRUE(one_line(e)) << e.what();
    EXPECT_NE(std::string(e.what()).find("160 x 120"), std::string::npos) << e.what();
  }
  for (int f = 0; f <= 10; ++f) r.AddFrame(clip.frames[static_cast<std::size_t>(f)]);
  cv::Mat out;
  EXPECT_THROW(r.Render(0, {Eigen::VectorXf::Zero(3)}, &out), OptionsError);
  EXPECT_THROW(r.Render(0, {}, &out), OptionsError);
}

}  // namespace
}  // namespace mm
