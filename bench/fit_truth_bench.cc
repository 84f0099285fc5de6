// Fitting accuracy with known truth (issue 14): identities the model was not built from, in exact
// correspondence with the model's vertices (tests/runtime/fit/truth), rendered at 640 x 480 with random
// pose (yaw +-40, pitch +-20 degrees), light and colour, a viseme or mouth opening, over photographs, with
// noise. Each scene fitted three ways: the full fit from the true 68 points, the full fit from dlib's
// automatic points, and the feature points alone (what landmark fitters such as eos do).
//   build/bin/mm_fit_truth_bench [MODEL.h5 SCANS_DIR [SCENES [EFFECTIVE_PIXELS]]]
//   (default out/model.h5 out/scans 8, and FitOptions' effective_pixels); with MM_FIT_BENCH_PICTURES=DIR
//   each full fit's summary picture goes to DIR/scene-<i>.png.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "runtime/fit/fit_pictures.h"
#include "runtime/fit/fitter.h"
#include "runtime/landmarks/landmark_detector.h"
#include "tests/runtime/fit/truth/truth_metrics.h"
#include "tests/runtime/fit/truth/truth_model.h"
#include "tests/runtime/fit/truth/truth_scene.h"

namespace {

using mm::fit_truth::TruthMetrics;

struct Row {
  double shape = 0, neutral = 0, mouth = 0, points = 0, pose = 0, light = 0, seconds = 0;
  int count = 0;
  void Add(const TruthMetrics& m, double s) {
    shape += m.shape_mean_mm, neutral += m.neutral_mean_mm, mouth += m.mouth_mean_mm, points += m.landmark_mean_px;
    pose += m.pose_deg, light += m.light_camera_deg, seconds += s, ++count;
  }
  void Print(const char* name) const {
    const double n = count > 0 ? count : 1;
    std::printf("| %s | %d | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f |\n", name, count, shape / n, neutral / n,
                mouth / n, points / n, pose / n, light / n, seconds / n);
  }
};

mm::FitOptions FeaturesOnly() {
  mm::FitOptions o;
  for (mm::FitStage& s : o.stages)
    s.weight_image = 0, s.num_color = 0, s.fit_light = s.fit_color = false, s.weight_feature = 1;
  return o;
}

TruthMetrics Evaluate(const mm::fit_truth::TruthModel& truth, const mm::fit_truth::TruthScene& scene,
                      const mm::FitResult& fit) {
  const mm::MorphableModel& model = truth.model();
  mm::fit_truth::FitEstimate e;
  e.vertices = model.ComputeInstance(fit.CoefficientsOf(0)).vertices;
  e.neutral_vertices = model.ComputeInstance(model.Neutral(fit.CoefficientsOf(0))).vertices;
  e.render = fit.views[0].render;
  return mm::fit_truth::EvaluateFit(truth, scene, e);
}

}  // namespace

int main(int argc, char** argv) {
  const std::string root = MM_SOURCE_ROOT;
  const std::string model_path = argc > 2 ? argv[1] : root + "/out/model.h5";
  const std::string scans = argc > 2 ? argv[2] : root + "/out/scans";
  const int scenes = argc > 3 ? std::atoi(argv[3]) : 8;
  mm::FitOptions full_options;
  if (argc > 4) full_options.effective_pixels = std::atof(argv[4]);
  if (!std::filesystem::exists(model_path) || !std::filesystem::exists(scans)) {
    std::printf("%s or %s absent: run tools/run.sh demo first\n", model_path.c_str(), scans.c_str());
    return 0;
  }
  const mm::fit_truth::TruthModel truth = mm::fit_truth::TruthModel::Load(model_path, scans);
  std::vector<std::string> backgrounds;
  const std::string bg_dir = root + "/out/real-inputs/backgrounds";
  if (std::filesystem::exists(bg_dir)) {
    for (const auto& entry : std::filesystem::directory_iterator(bg_dir)) backgrounds.push_back(entry.path().string());
  }
  std::sort(backgrounds.begin(), backgrounds.end());
  mm::LandmarkDetector detector;
  Row full, automatic, features;
  std::printf("# mm_fit_truth_bench: %s, %d scenes, %zu backgrounds\n\n", model_path.c_str(), scenes,
              backgrounds.size());
  std::printf("| scene | fit | shape mm | neutral mm | mouth mm | points px | pose deg | light deg | s |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|\n");
  for (int i = 0; i < scenes; ++i) {
    mm::fit_truth::TruthSceneOptions so;
    so.seed = 100 + i;
    so.background_paths = backgrounds;
    const mm::fit_truth::TruthScene scene = mm::fit_truth::MakeTruthScene(truth, so);
    mm::FitView view;
    view.image = scene.image_bgr8;
    for (const mm::fit_truth::TruthLandmark& l : scene.landmarks) {
      if (l.visible) view.points.push_back({l.ibug_id, -1, l.image_px, false});
    }
    auto run = [&](const mm::FitView& v, const mm::FitOptions& o, Row* row, const char* name) {
      const mm::FitResult fit = mm::FitModel(truth.model(), {v}, o);
      if (const char* dir = std::getenv("MM_FIT_BENCH_PICTURES"); dir != nullptr && row == &full) {
        cv::imwrite(std::string(dir) + "/scene-" + std::to_string(i) + ".png",
                    mm::DrawFitSummary(truth.model(), fit, 0, v.image, nullptr));
      }
      const TruthMetrics m = Evaluate(truth, scene, fit);
      row->Add(m, fit.seconds);
      std::printf("| %d %s | %s | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f |\n", i,
                  scene.expression_label.c_str(), name, m.shape_mean_mm, m.neutral_mean_mm, m.mouth_mean_mm,
                  m.landmark_mean_px, m.pose_deg, m.light_camera_deg, fit.seconds);
    };
    run(view, full_options, &full, "full, true points");
    run(view, FeaturesOnly(), &features, "feature points alone");
    try {
      const mm::DetectedFace face = detector.Detect(scene.image_bgr8, "scene " + std::to_string(i));
      mm::FitView dlib_view;
      dlib_view.image = scene.image_bgr8;
      for (std::size_t k = 0; k < face.landmarks.points.size(); ++k) {
        dlib_view.points.push_back({face.landmarks.ids[k], -1, face.landmarks.points[k], false});
      }
      run(dlib_view, full_options, &automatic, "full, dlib points");
    } catch (const std::exception& e) {
      std::printf("| %d | dlib: %s | | | | | | | |\n", i, e.what());
    }
  }
  std::printf("\n| mean over scenes | n | shape mm | neutral mm | mouth mm | points px | pose deg | light deg | s |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|\n");
  full.Print("full fit, true points");
  automatic.Print("full fit, dlib points");
  features.Print("feature points alone");
  std::printf("| bounds (issue 14) | | 1.5 | 1.5 | 1.0 | 1.0 | 2.0 | 5.0 | 2.0 |\n");
  return 0;
}
