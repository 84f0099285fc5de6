// Analysis-by-synthesis fitting of the Morphable Model to one or more images of a person (seed paper
// section 3.1): minimises w_I E_I / sigma_I^2 + w_F E_F / sigma_F^2 + E_P (eqs. 6, 7, 8) over alpha and
// beta (shared by all images), and per image gamma and the rendering parameters (pose, 3D position,
// focal length, ambient and directional light r, g, b, the light's direction, colour contrast, gains and
// offsets). Always starts from the mean face, frontal, at a standard size and position with standard
// light; stages follow FitOptions::stages (coarse to fine, feature points first, image term later).
#pragma once

#include <Eigen/Core>
#include <functional>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "formats/fit_file.h"
#include "runtime/fit/fit_options.h"
#include "runtime/model/morphable_model.h"

namespace mm {

// A feature point of eq. (7): an iBUG-68 point (the model's vertex for it) or a vertex given directly.
// Contour points (iBUG 0..16 but the chin, 8, or contour = true) are matched anew at every iteration to the
// vertex on the face's occluding contour nearest to the image point (section 3.1's temporary
// correspondence).
struct FitFeaturePoint {
  int ibug_id = -1;                                    // 0..67, or -1
  int vertex_id = -1;                                  // >= 0 overrides the model's vertex for ibug_id
  Eigen::Vector2d image_px = Eigen::Vector2d::Zero();  // full image, x right, y down, pixel centres at integers
  bool contour = false;                                // forced contour point (besides the iBUG jaw line)
};
bool IsIbugContourPoint(int ibug_id);  // 0..16 but 8

// The feature points of a landmarks file (formats/landmarks.h: iBUG .pts or our JSON) for an image of
// width x height px; FormatError naming the file and the point for a point outside the image.
std::vector<FitFeaturePoint> ReadFeaturePoints(const std::string& path, int width_px, int height_px);

struct FitView {
  cv::Mat image;  // 8-bit BGR, BGRA or grey (cv::imread), or CV_32FC3 r, g, b
  std::vector<FitFeaturePoint> points;
  std::string name;  // for messages, e.g. the file name
  // Where this image's rendering parameters start (and E_P's centre): StandardStart when empty. Tracking
  // re-initialises a lost frame from the first fit's camera and light this way.
  std::optional<RenderParameters> start;
};

struct FitStageReport {
  std::string name;
  int level_width = 0, level_height = 0;
  int iterations = 0;
  double seconds = 0;
  double cost = 0;              // E at the stage's end (its own weights and samples)
  double cost_image = 0;        // its w_I E_I / sigma_I^2 part
  double cost_feature = 0;      // its w_F E_F / sigma_F^2 part (the rest of E is E_P)
  double feature_error_px = 0;  // mean distance of the feature points, full image
};

struct FitViewResult {
  Eigen::VectorXf expression;  // gamma
  RenderParameters render;
  std::vector<FitLandmark> landmarks;  // the points used, each with the vertex it was matched to last
  double feature_error_px = 0;         // mean over the points, full image
  double image_rms = 0;                // RMS colour difference over the visible face pixels, full image
  int visible_face_pixels = 0;
};

struct FitResult {
  Eigen::VectorXf shape, color;  // alpha, beta
  std::vector<FitViewResult> views;
  std::vector<FitStageReport> stages;
  // The state after each stage (for a strip of the optimisation like the paper's Figure 5).
  struct Snapshot {
    std::string stage;
    Eigen::VectorXf shape, color;
    std::vector<Eigen::VectorXf> expression;
    std::vector<RenderParameters> render;
  };
  std::vector<Snapshot> snapshots;
  double seconds = 0;
  Coefficients CoefficientsOf(int view) const;
};

struct FitProgress {
  int stage = 0, num_stages = 0;
  std::string stage_name;
  int iteration = 0, iterations = 0;
  double cost = 0;
  double feature_error_px = 0;
};
using FitCallback = std::function<void(const FitProgress&)>;

// Throws OptionsError for invalid options, no views, an empty image, a point outside its image, an iBUG
// id the model does not know (and no vertex given), or views whose feature points are all unusable while
// a stage needs E_F.
FitResult FitModel(const MorphableModel& model, const std::vector<FitView>& views, const FitOptions& options,
                   const FitCallback& progress = {});

// E = E_I / sigma_I^2 + E_F / sigma_F^2 (+ E_P of the free parameters: none) of a result, at full
// resolution, on `samples` visible face pixels drawn with options.seed: the same number for the same
// result, so that fits by different methods can be compared (bench/fit_bench).
double FitCost(const MorphableModel& model, const std::vector<FitView>& views, const FitResult& result,
               const FitOptions& options, int samples = 4000);

// The standard start of every fit for an image of this size: the mean face, frontal, its face region
// centred on the optical axis (runtime/fit/fit_options.h).
RenderParameters StandardStart(const MorphableModel& model, int width, int height, const FitOptions& options);

}  // namespace mm
