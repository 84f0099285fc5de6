// Fitting (issue 14): speed per stage and peak memory of one full fit at 640 x 480, the paper's
// stochastic gradient descent against Levenberg-Marquardt on the same image (the time each needs to reach
// the same E), and the hold-out check on the real inputs. Run on one core:
//   taskset -c 0 build/bin/mm_fit_bench [MODEL.h5]
// MODEL.h5 (default out/model.h5, the README's main job's model) is used for the real inputs; the
// speed and method tables use the ICT-FaceKit face (../shared/data/ict-facekit) rendered with known truth.
#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <string>

#include "formats/units.h"
#include "runtime/fit/fitter.h"
#include "runtime/landmarks/landmark_detector.h"
#include "runtime/render/camera.h"
#include "tests/runtime/fit/fit_scene.h"
#include "tests/runtime/ict_facekit.h"

namespace {

using Clock = std::chrono::steady_clock;

double PeakMemoryMb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;
}

mm::FitView IctScene(const mm::MorphableModel& model) {
  mm::RenderParameters p;
  p.rotation_rad = Eigen::Vector3d(mm::DegreesToRadians(-8), mm::DegreesToRadians(25), mm::DegreesToRadians(3));
  p.focal_length_px = 900;
  p.translation_mm = Eigen::Vector3d(12, 25, -650);
  p.light_direction = Eigen::Vector3d(-0.4, 0.5, 0.77).normalized();
  const mm::Instance truth = model.ComputeInstance(model.RandomCoefficients(7, 0.8f, true));
  const mm::testing::FitScene scene = mm::testing::RenderScene(model, truth.vertices, truth.albedo, p,
                                                               mm::testing::TexturedBackground(640, 480, 3), 0.01, 5);
  mm::FitView view;
  view.image = scene.image;
  view.points = scene.points;
  view.name = "ict-scene";
  return view;
}

void SpeedTable(const mm::MorphableModel& model, const mm::FitView& view, mm::FitOptions options) {
  options.image_face_region_only = false;
  const mm::FitResult fit = mm::FitModel(model, {view}, options);
  std::printf("\n## One full fit, 640 x 480, %d + %d + %d components (all the model has up to 99/99/10)\n\n",
              model.num_shape(), model.num_color(), std::min(10, model.num_expression()));
  std::printf("| stage | level | iterations | seconds | feature error px |\n|---|---|---|---|---|\n");
  for (const mm::FitStageReport& s : fit.stages) {
    std::printf("| %s | %d x %d | %d | %.3f | %.2f |\n", s.name.c_str(), s.level_width, s.level_height, s.iterations,
                s.seconds, s.feature_error_px);
  }
  std::printf("| total | | | %.3f | %.2f |\n\npeak resident memory: %.0f MB\n", fit.seconds,
              fit.views[0].feature_error_px, PeakMemoryMb());
}

void MethodTable(const mm::MorphableModel& model, const mm::FitView& view, mm::FitOptions options) {
  options.image_face_region_only = false;
  std::printf("\n## Levenberg-Marquardt against the paper's stochastic gradient descent (same image, same E)\n\n");
  std::printf("| method | iterations per stage | seconds | E (FitCost, 4000 pixels) |\n|---|---|---|---|\n");
  options.method = mm::FitMethod::kGaussNewton;
  const mm::FitResult gn = mm::FitModel(model, {view}, options);
  const double e_gn = mm::FitCost(model, {view}, gn, options);
  std::printf("| gauss-newton (LM) | %d..%d | %.2f | %.1f |\n", 6, 8, gn.seconds, e_gn);
  options.method = mm::FitMethod::kStochasticGradient;
  double reached = -1;
  for (int iterations : {100, 200, 400, 800, 1600, 3200}) {
    options.sgd_iterations_per_stage = iterations;
    const mm::FitResult sgd = mm::FitModel(model, {view}, options);
    const double e = mm::FitCost(model, {view}, sgd, options);
    std::printf("| sgd (40 pixels per iteration) | %d | %.2f | %.1f |\n", iterations, sgd.seconds, e);
    if (e <= e_gn && reached < 0) reached = sgd.seconds;
  }
  if (reached >= 0) {
    std::printf("\nSGD reaches Levenberg-Marquardt's E after %.2f s (LM: %.2f s).\n", reached, gn.seconds);
  } else {
    std::printf("\nSGD did not reach Levenberg-Marquardt's E (%.1f) within the budgets above.\n", e_gn);
  }
}

// The hold-out check: 20 of dlib's 68 points fitted, the other non-jaw points measured.
void HoldOutTable(const mm::MorphableModel& model, const std::string& model_name) {
  const std::string dir = std::string(MM_SOURCE_ROOT) + "/out/real-inputs/";
  const std::set<int> fitted = {0, 8, 16, 17, 21, 22, 26, 27, 30, 31, 35, 36, 39, 42, 45, 48, 51, 54, 57, 33};
  std::printf("\n## Real inputs, %s: fitted from 20 of dlib's 68 points, the others measured\n\n", model_name.c_str());
  std::printf("| image | method | fitted points px | held-out px | %% of eye distance (bound 5) | seconds |\n");
  std::printf("|---|---|---|---|---|---|\n");
  mm::LandmarkDetector detector;
  for (const char* name : {"mona.png", "astronaut.png", "grace_hopper.jpg", "Marie_Curie.jpg"}) {
    const cv::Mat image = cv::imread(dir + name, cv::IMREAD_UNCHANGED);
    if (image.empty()) {
      std::printf("| %s | absent: run tools/fetch-real-inputs.sh | | | | |\n", name);
      continue;
    }
    const mm::DetectedFace face = detector.Detect(image, name);
    mm::FitView view;
    view.image = image;
    Eigen::Vector2d eye[2] = {Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};
    for (std::size_t i = 0; i < face.landmarks.points.size(); ++i) {
      const int id = face.landmarks.ids[i];
      if (id >= 36 && id <= 47) eye[id >= 42] += face.landmarks.points[i] / 6.0;
      if (fitted.count(id)) view.points.push_back({id, -1, face.landmarks.points[i], false});
    }
    const double eye_distance = (eye[1] - eye[0]).norm();
    for (int features_only = 0; features_only < 2; ++features_only) {
      mm::FitOptions options;
      if (features_only) {
        for (mm::FitStage& s : options.stages) {
          s.weight_image = 0, s.num_color = 0, s.fit_light = s.fit_color = false, s.weight_feature = 1;
        }
      }
      const mm::FitResult fit = mm::FitModel(model, {view}, options);
      const mm::Instance instance = model.ComputeInstance(fit.CoefficientsOf(0));
      const mm::RenderParameters& p = fit.views[0].render;
      const Eigen::Matrix3d r = mm::RotationFromAngles<double>(p.rotation_rad);
      const Eigen::Vector2d c = mm::ImageCenter(p, image.cols, image.rows);
      double sum = 0;
      int n = 0;
      for (std::size_t i = 0; i < face.landmarks.points.size(); ++i) {
        const int id = face.landmarks.ids[i];
        if (fitted.count(id) || mm::IsIbugContourPoint(id) || model.ibug68_vertices()[id] < 0) continue;
        const Eigen::Vector3d q =
            r * instance.vertices.col(model.ibug68_vertices()[id]).cast<double>() + p.translation_mm;
        sum += (mm::ProjectToImage<double>(q, p.focal_length_px, c.x(), c.y()).head<2>() - face.landmarks.points[i])
                   .norm();
        ++n;
      }
      std::printf("| %s | %s | %.2f | %.2f (%d points) | %.1f | %.2f |\n", name,
                  features_only ? "feature points alone" : "full fit", fit.views[0].feature_error_px, sum / n, n,
                  100 * sum / n / eye_distance, fit.seconds);
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  const std::string model_path = argc > 1 ? argv[1] : std::string(MM_SOURCE_ROOT) + "/out/model.h5";
  std::printf("# mm_fit_bench\n");
  if (mm::ict::Available()) {
    mm::ModelFile f = mm::ict::MakeModel(20, {"jawOpen", "mouthFunnel", "mouthPucker", "mouthSmile_L", "mouthSmile_R",
                                              "mouthStretch_L", "mouthStretch_R", "mouthLowerDown_L",
                                              "mouthLowerDown_R", "mouthUpperUp_L", "mouthUpperUp_R", "mouthClose"});
    mm::ict::CompleteExtension(&f);
    const mm::MorphableModel ict(f, "ict");
    const mm::FitView scene = IctScene(ict);
    SpeedTable(ict, scene, mm::FitOptions());
    MethodTable(ict, scene, mm::FitOptions());
    HoldOutTable(ict, "the ICT-FaceKit model (20 identity, 12 expression components, untextured)");
  } else {
    std::printf("ICT-FaceKit subset absent (%s): speed and method tables skipped\n", mm::ict::Directory().c_str());
  }
  if (std::filesystem::exists(model_path)) {
    const mm::MorphableModel model = mm::MorphableModel::Load(model_path);
    HoldOutTable(model, model_path);
  } else {
    std::printf("\n%s absent (tools/run.sh demo builds it): its hold-out table skipped\n", model_path.c_str());
  }
  return 0;
}
