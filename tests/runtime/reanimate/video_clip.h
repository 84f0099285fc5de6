// A synthetic clip with known truth for the video reanimation tests (no tracker needed): the model's
// mean face talking (the jaw opening and closing as the "aa" viseme blended from the closed mouth) while
// the head moves from side to side, rendered with anti-aliasing over a fixed background that has fine
// per-pixel texture (so a continued background is told apart from the true one), and the track that is
// the truth itself (every frame's pose and mouth, the clip's camera and light).
#pragma once

#include <cmath>
#include <opencv2/core.hpp>
#include <random>
#include <vector>

#include "formats/track_file.h"
#include "runtime/model/morphable_model.h"
#include "runtime/reanimate/mouth_trajectory.h"
#include "runtime/render/rasterizer.h"
#include "tests/runtime/fit/fit_scene.h"

namespace mm::testing {

struct SyntheticClip {
  cv::Mat background;           // 8-bit BGR: what every frame shows where the face is not
  std::vector<cv::Mat> frames;  // 8-bit BGR
  std::vector<double> jaw;      // the "aa" amount of each frame (0 closed .. 1 open)
  TrackFile track;              // the truth (model and video fields left for the caller)
};

// The background: smooth sinusoids (TexturedBackground) plus per-pixel noise of +-24 grey levels.
inline cv::Mat NoisyBackground(int width, int height, unsigned seed) {
  cv::Mat bg = TexturedBackground(width, height, seed);
  std::mt19937 rng(seed + 1);
  std::uniform_int_distribution<int> noise(-24, 24);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      cv::Vec3b& p = bg.at<cv::Vec3b>(y, x);
      for (int c = 0; c < 3; ++c) p[c] = cv::saturate_cast<std::uint8_t>(p[c] + noise(rng));
    }
  }
  return bg;
}

// `num_frames` frames of `width` x `height`: for the first `talking_frames` the jaw opens and closes with
// a period of 8 frames; after them it stays open. The head turns (yaw +-0.1 rad) and moves sideways
// (+-20 mm) with a period of 36 frames. The face fills about 70 % of the frame's height.
inline SyntheticClip MakeSyntheticClip(const MorphableModel& model, int width, int height, int num_frames,
                                       int talking_frames, unsigned seed = 7) {
  SyntheticClip clip;
  clip.background = NoisyBackground(width, height, seed);
  Coefficients person;
  person.expression = NeutralMouth(model);
  const Instance neutral = model.ComputeInstance(person);
  RenderParameters base;
  base.rotation_rad = Eigen::Vector3d(0.05, -0.15, 0.0);
  SetSceneLight(&base);
  base = FrameVertices(neutral.vertices, base, width, height, 0.7);

  TrackFile& t = clip.track;
  t.width = width;
  t.height = height;
  t.fps = 25;
  t.shape_coefficients = Eigen::VectorXd::Zero(model.num_shape());
  t.color_coefficients = Eigen::VectorXd::Zero(model.num_color());
  t.render = base;
  t.key_frames = {0};
  t.num_tracked_expression = model.num_expression();
  for (int f = 0; f < num_frames; ++f) {
    const double jaw = f < talking_frames ? 0.5 - 0.5 * std::cos(2 * M_PI * f / 8.0) : 1.0;
    clip.jaw.push_back(jaw);
    TrackFrame frame;
    frame.rotation_rad = base.rotation_rad + Eigen::Vector3d(0, 0.1 * std::sin(2 * M_PI * f / 36.0), 0);
    frame.translation_mm = base.translation_mm + Eigen::Vector3d(20 * std::sin(2 * M_PI * f / 36.0), 0, 0);
    frame.expression = ExpressionMouth(model, "aa", jaw).cast<double>();
    person.expression = frame.expression.cast<float>();
    const Instance instance = model.ComputeInstance(person);
    RenderParameters p = base;
    p.rotation_rad = frame.rotation_rad;
    p.translation_mm = frame.translation_mm;
    clip.frames.push_back(RenderScene(model, instance.vertices, instance.albedo, p, clip.background, 0.0, 1).image);
    t.frames.push_back(frame);
  }
  return clip;
}

}  // namespace mm::testing
