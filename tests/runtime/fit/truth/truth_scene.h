// Test faces with known truth for the fitter (issue 14, "Accuracy with known truth"): an identity that is
// not in the model (the synthetic scanner's identity generator with a seed the dataset did not use), with a
// random mouth configuration of the generator's rig, evaluated at every model vertex (TruthModel), aligned
// into the model frame and rendered with the runtime renderer (the imaging model of seed paper section 3.1)
// over a photograph, with image noise. Everything follows from TruthSceneOptions::seed.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "builder/core/procrustes.h"
#include "builder/synth/head_model.h"
#include "formats/fit_file.h"
#include "runtime/render/rasterizer.h"
#include "tests/runtime/fit/truth/truth_model.h"

namespace mm::fit_truth {

struct TruthSceneOptions {
  std::uint64_t seed = 1;
  int width = 640, height = 480;  // pixels, 16..4096
  int antialias = 3;              // RenderOptions::antialias: 1, 3, 5 or 7
  // Pose (degrees), each uniform in [-max, max]; RenderParameters::rotation_rad = (pitch, yaw, roll).
  double max_yaw_deg = 40, max_pitch_deg = 20, max_roll_deg = 5;  // [0, 89]
  // Camera: focal length uniform in [min, max] (pixels, > 0); the face region's projected height is a
  // fraction of the image height uniform in [min, max] (0, 1]; its centre is offset from the image centre
  // by up to this fraction of the width and height, [0, 0.3].
  double min_focal_px = 800, max_focal_px = 1500;
  double min_face_fill = 0.55, max_face_fill = 0.75;
  double max_center_offset = 0.06;
  // Light (camera frame): direction towards the light with azimuth uniform in [-max, max] about the
  // viewing axis and elevation uniform in [min, max] (degrees, |.| <= 89; 0 = from the camera).
  double max_light_azimuth_deg = 60;
  double min_light_elevation_deg = -15, max_light_elevation_deg = 55;
  // Intensities: ambient and directional uniform in [min, max] (>= 0), each channel times 1 + U(-tint, tint).
  double min_ambient = 0.25, max_ambient = 0.55;
  double min_directional = 0.4, max_directional = 0.8;
  double light_tint = 0.08;  // [0, 0.5]
  // Colour transform: gains 1 + U(-g, g) per channel, offsets U(-o, o), contrast 1 + U(-c, c). [0, 0.5].
  double gain_spread = 0.1, offset_spread = 0.03, contrast_spread = 0.1;
  // Mouth: a random viseme of the rig (StandardExpressions, scaled by U(0.7, 1.15)) or, with this
  // probability [0, 1], a random opening (jaw 2 to 22 degrees, lips apart 0 to 5 mm, a little width and smile).
  double open_probability = 0.4;
  // Gaussian image noise, standard deviation in 8-bit grey levels, [0, 50].
  double noise_sigma = 2.0;
  // Backgrounds: one of these images (picked by the seed, scaled to cover the image and cropped at random);
  // empty: a procedural textured background.
  std::vector<std::string> background_paths;
  // Error regions: the mouth region is the face region within this distance of the mouth centre (mm, > 0).
  double mouth_radius_mm = 25;
  // Jaw-line points (iBUG 0 to 16; the chin 8 too unless chin_on_contour is false, as runtime/fit's
  // IsIbugContourPoint has it) go to the occluding contour within this distance of the anatomical point
  // (mm, > 0; runtime/fit FitOptions::contour_radius_mm has the same default); where the contour is not
  // that close (the side of the face turned to the camera), the anatomical point stays.
  double contour_radius_mm = 35;
  bool chin_on_contour = false;
  void Check() const;  // throws OptionsError "TruthSceneOptions.FIELD = VALUE: RULE"
};

// One of the model's iBUG-68 points on the true face. The anatomical point is the model's landmark
// vertex on the true face; for the jaw line (iBUG 0 to 16) the image point is where an annotator clicks the
// visible outline: among the true mesh's visible occluding-contour vertices (OccludingContourVertices,
// ContourVisibility) in the jaw-line region and within contour_radius_mm of the anatomical point, the one
// nearest in the image to the projected anatomical point.
struct TruthLandmark {
  int ibug_id = -1;       // 0-based iBUG 68 index
  int vertex_id = -1;     // the model's landmark vertex (ModelExtension::ibug68_vertices)
  int image_vertex = -1;  // the vertex whose projection is image_px (vertex_id, or the contour vertex)
  bool contour = false;   // a jaw-line point placed on the occluding contour
  bool visible = false;   // image_vertex passes the z-buffer test (ContourVisibility for contour points)
  Eigen::Vector2d image_px = Eigen::Vector2d::Zero();  // x right, y down, pixel centres at integers
};

struct TruthScene {
  TruthSceneOptions options;
  // The image: 8-bit BGR (what a fitter reads from a PNG) and the same values as float RGB in [0, 1].
  cv::Mat image_bgr8;  // CV_8UC3
  cv::Mat image_rgb;   // CV_32FC3
  // The true face, model frame (mm), 3 by #N, in vertex correspondence with the model.
  Eigen::Matrix3Xf vertices;             // with the mouth configuration
  Eigen::Matrix3Xf neutral_vertices;     // the same identity, relaxed closed mouth (HeadExpression{})
  Eigen::Matrix3Xf albedo;               // the generator's albedo, linear RGB
  RenderParameters render;               // the true imaging parameters (light_direction unit, camera frame)
  std::vector<TruthLandmark> landmarks;  // the iBUG points the model locates, in iBUG order
  // Per vertex (#N), 1 = in the region. Face: skin of the face from the jaw line to the forehead below the
  // cap, within 1.1 rad of the midline, and the eyes; mouth: face-region vertices within mouth_radius_mm of the
  // true neutral mouth centre (skin and lips); contour candidates: the skin where jaw-line points are
  // searched, below eye level from ear to ear and beneath the jaw, not the ears, nor the mouth region, nor
  // within 28 mm of the nose tip or 20 mm of the eyes (those features' own outlines).
  std::vector<std::uint8_t> face_region, mouth_region, contour_candidates;
  RenderedImage rendered;  // the true face alone (mask, depth, vertex_image, vertex_visible)
  // How it was made.
  std::uint64_t identity_seed = 0;
  HeadIdentity identity;
  HeadExpression expression;
  std::string expression_label;                               // e.g. "viseme aa x0.93" or "open"
  std::string background;                                     // the image path, or "procedural"
  SimilarityTransform model_from_generator;                   // the upper-face alignment of the true neutral face
  double alignment_rms_mm = 0;                                // its residual over the upper face (identity differences)
  Eigen::Vector3d mouth_centre_mm = Eigen::Vector3d::Zero();  // true neutral, model frame
};

// Makes the scene for `options` (deterministic: the same options give the same bytes). Throws
// OptionsError for bad options, FormatError for an unreadable background image.
TruthScene MakeTruthScene(const TruthModel& truth, const TruthSceneOptions& options);

// Image position (x right, y down) of a model-frame point under `params` (runtime/render/camera.h).
Eigen::Vector2d ProjectPoint(const RenderParameters& params, int width, int height, const Eigen::Vector3d& point);

// Vertices on the occluding contour seen from the camera of `params`: some of the triangles around the
// vertex face the camera and some face away (the surface normal orthogonal to the line of sight, eq. 7's
// contour points), among `candidates` (#N, empty = all) and `visible` (#N, empty = all).
std::vector<int> OccludingContourVertices(const MorphableModel& model, const Eigen::Matrix3Xf& vertices,
                                          const RenderParameters& params, const std::vector<std::uint8_t>& candidates,
                                          const std::vector<std::uint8_t>& visible);

// Of `contour` (vertex ids) with image positions `contour_px`, the index of the one nearest to `image_px`
// among those within `radius_mm` (3D, in `vertices`) of `anatomical_vertex`; -1 when none is.
int NearestContourVertex(const std::vector<int>& contour, const std::vector<Eigen::Vector2d>& contour_px,
                         const Eigen::Matrix3Xf& vertices, int anatomical_vertex, const Eigen::Vector2d& image_px,
                         double radius_mm);

// Per vertex (#N): 1 when the vertex is in the image and, within the 3 x 3 pixels around its rounded
// position, some pixel is uncovered or no nearer than the vertex's depth minus `tolerance_mm`. The
// renderer's vertex_visible tests the one rounded pixel, which for a vertex on the occluding contour often
// lands on the same surface in front of it (depth changes fast across an outline): this is the test for
// contour vertices.
std::vector<std::uint8_t> ContourVisibility(const RenderedImage& image, double tolerance_mm = 1.0);

// The image with the true landmarks drawn (anatomical points green, contour points yellow, hidden ones red;
// the iBUG number beside each), 8-bit BGR.
cv::Mat DrawTruthScene(const TruthScene& scene);

// Writes an 8-bit image as PNG, atomically (formats/atomic_file.h). Throws FormatError.
void WritePng(const cv::Mat& image, const std::string& path);

}  // namespace mm::fit_truth
