// A track with known values in every field, shared by the track file and mm-inspect tests.
#pragma once

#include <string>

#include "formats/track_file.h"

namespace mm::testing {

// Five frames with every status (ok, ok, reinitialized, lost, reinitialized), KE = 3 expression
// components of which 2 are tracked, key frames 0 and 2, and a texture of `num_vertices` vertices (every
// second one extracted). Notes with quotes, a backslash, a newline and non-ASCII UTF-8.
inline TrackFile MakeTrack(int num_vertices = 4) {
  TrackFile t;
  t.model_path = "models/bfm2019-reanimate.h5";
  t.model_sha256 = std::string(32, 'a') + "0123456789abcdef0123456789abcdef";
  t.video_path = "clips/talk \"take 2\".mp4";
  t.video_bytes = 5'000'000'123LL;  // > 2^32: needs the int64 dataset
  t.video_sha256 = "0123456789abcdef0123456789abcdef" + std::string(32, 'f');
  t.width = 640;
  t.height = 480;
  t.fps = 29.97;
  t.shape_coefficients = Eigen::VectorXd::LinSpaced(7, -1.5, 2.25);
  t.color_coefficients = Eigen::VectorXd::LinSpaced(4, 0.1, 0.4);
  t.extracted_texture.resize(3 * num_vertices);
  for (int i = 0; i < 3 * num_vertices; ++i) t.extracted_texture[i] = 0.01f * static_cast<float>(i);
  for (int i = 0; i < num_vertices; ++i) t.texture_valid.push_back(static_cast<std::uint8_t>(i % 2));
  RenderParameters& r = t.render;
  r.rotation_rad = {0.05, -0.4, 0.01};
  r.translation_mm = {3, -12.5, -850};
  r.focal_length_px = 1234.5;
  r.principal_point_px = {-2.25, 4.5};
  r.ambient_rgb = {0.5, 0.55, 0.6};
  r.directional_rgb = {0.3, 0.35, 0.4};
  r.light_direction = Eigen::Vector3d(1, 2, 2) / 3.0;
  r.specular = 0.2;
  r.shininess = 15;
  r.color_contrast = 0.9;
  r.gains = {1.1, 1.0, 0.95};
  r.offsets = {0.01, -0.02, 0.03};
  t.key_frames = {0, 2};
  t.num_tracked_expression = 2;
  const TrackStatus statuses[5] = {TrackStatus::kOk, TrackStatus::kOk, TrackStatus::kReinitialized, TrackStatus::kLost,
                                   TrackStatus::kReinitialized};
  const char* notes[5] = {"", "cost 5.2 \xC3\x97 median", "cut \"hard\" at 'scene 2'",
                          "no face found \xE2\x80\x94 Gesicht verloren", "back\\slash\nsecond line \xF0\x9F\x98\x80"};
  for (int f = 0; f < 5; ++f) {
    TrackFrame frame;
    frame.status = statuses[f];
    frame.note = notes[f];
    frame.rotation_rad = {0.01 * f, -0.4 + 0.02 * f, 0.003 * f};
    frame.translation_mm = {3.0 + f, -12.5 - 0.5 * f, -850 + 2.0 * f};
    frame.expression = Eigen::VectorXd::Zero(3);
    frame.expression[0] = 0.1 * f;
    frame.expression[1] = -0.05 * f;
    frame.image_cost = 0.01 * (f + 1);  // 0.01 .. 0.05
    frame.visible_face_pixels = 20000 + 100 * f;
    t.frames.push_back(frame);
  }
  return t;
}

}  // namespace mm::testing
