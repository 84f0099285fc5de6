// mm-fit IMAGE... --model MODEL.h5 [--landmarks FILE...] -o FIT.h5: analysis-by-synthesis fitting of the
// morphable model to one or more images of a person (seed paper section 3.1), texture extraction, and
// pictures of the result.
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/fit_file.h"
#include "formats/landmarks.h"
#include "formats/sha256.h"
#include "runtime/fit/fit_pictures.h"
#include "runtime/fit/fitter.h"
#include "runtime/landmarks/landmark_detector.h"
#include "runtime/model/instance_io.h"
#include "runtime/model/morphable_model.h"
#include "runtime/texture/fit_record.h"
#include "runtime/texture/texture_extraction.h"
#include "tools/cli.h"

namespace {

constexpr const char* kUsage = "Usage: mm-fit IMAGE... --model MODEL.h5 [--landmarks FILE...] -o FIT.h5 [options]";
constexpr const char* kDescription =
    R"(Fits the morphable model to the images of one person by analysis by synthesis (seed paper section
3.1): shape and colour coefficients shared by the images, and per image the expression coefficients, pose,
3D position, focal length, ambient and directional light, the light's direction, colour contrast, gains and
offsets, minimising the image difference E_I, the feature point distance E_F and the prior E_P. It starts
from the mean face, frontal, at a standard size and position, with no manual alignment. Then it extracts
the illumination-corrected texture and writes pictures of the fit.

Feature points: one file per image (iBUG .pts with 68 points, or the toolkit's JSON with any subset; the
jaw line points are matched to the face's occluding contour). Without --landmarks they are found
automatically: dlib's face detector and its 68-point shape predictor (the largest face, or --face N).
Automatic feature points use dlib's 68-point shape predictor (Debian package libdlib-data), trained on
the iBUG 300-W face data set, whose licence excludes commercial use; its authors ask that the trained
model not be used in a commercial product. For commercial work, give your own feature points
(--landmarks FILE) instead.
With one image, FIT.h5 is the fit; with N images, FIT.0.h5 .. FIT.<N-1>.h5 (the same shape and colour
coefficients in each, schemas/fit.md).)";
constexpr const char* kFooter = "Exit status: 0 on success, 1 on bad input, 2 on bad usage.";

struct FitCommand {
  std::vector<std::string> images, landmarks;
  std::string model_path, output, pictures, mesh, method = "gauss-newton", report;
  bool no_texture = false, quiet = false;
  std::uint64_t seed = 1;
  mm::FitOptions options;
  int face = 0, upsample = 0;
  std::string predictor = mm::kDefaultShapePredictorPath, save_landmarks, landmark_map;
};

bool EndsWith(const std::string& text, const std::string& suffix) {
  return text.size() >= suffix.size() && text.compare(text.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string Stem(const std::string& path) { return path.substr(0, path.size() - 3); }  // without ".h5"

std::string OutputOf(const FitCommand& c, std::size_t i) {
  return c.images.size() == 1 ? c.output : Stem(c.output) + "." + std::to_string(i) + ".h5";
}

// {"IBUG_ID": "MODEL_LANDMARK_ID", ...}: each iBUG point to the vertex nearest the model's named landmark.
void ApplyLandmarkMap(const std::string& path, mm::MorphableModel* model) {
  nlohmann::json j;
  try {
    std::ifstream in(path);
    if (!in) throw mm::FormatError(path, "file", "a readable JSON file", "cannot open it");
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw mm::FormatError(path, "JSON", "valid JSON", e.what());
  }
  if (!j.is_object()) throw mm::FormatError(path, "/", "an object {\"IBUG_ID\": \"LANDMARK\"}", j.type_name());
  std::vector<int> vertices = model->ibug68_vertices();
  for (const auto& [key, value] : j.items()) {
    int id = -1;
    try {
      std::size_t used = 0;
      id = std::stoi(key, &used);
      if (used != key.size()) id = -1;
    } catch (const std::exception&) {
      id = -1;
    }
    if (id < 0 || id > 67) throw mm::FormatError(path, "key \"" + key + "\"", "an iBUG id 0..67", key);
    if (!value.is_string()) throw mm::FormatError(path, "/" + key, "a landmark id (string)", value.type_name());
    try {
      vertices[id] = model->NearestVertexOfLandmark(value.get<std::string>());
    } catch (const mm::OptionsError& e) {
      throw mm::FormatError(path, "/" + key, "a landmark of the model", e.what());
    }
  }
  model->SetIbug68Vertices(vertices);
}

void Parse(mm::cli::Parser& parser, FitCommand& c) {
  parser.Group("Inputs");
  parser.Text("--model", &c.model_path, "MODEL.h5", "the morphable model (ours or a Basel Face Model file)");
  parser.List("--landmarks", &c.landmarks, "FILE[,FILE...]", "feature points, one file per image, in order");
  parser.Int("--face", &c.face, mm::cli::IntegersFrom(0, 1000), "N",
             "automatic points: the N-th largest face (default 0, the largest)");
  parser.Int("--upsample", &c.upsample, mm::cli::IntegersFrom(0, 3), "N",
             "automatic points: look for faces on the image doubled N times (small faces)");
  parser.Text("--predictor", &c.predictor, "FILE.dat", "dlib's 68-point shape predictor (default: libdlib-data's)");
  parser.Text("--save-landmarks", &c.save_landmarks, "PREFIX", "write the feature points used as PREFIX.<i>.json");
  parser.Text("--landmark-map", &c.landmark_map, "FILE.json",
              "which model landmark each iBUG point is, for models without the 68 (Basel Face Model files):\n"
              "{\"30\": \"center.nose.tip\", \"36\": \"right.eye.corner_outer\", ...}");
  parser.Positionals("IMAGE", &c.images);
  parser.Group("Fitting");
  parser.Text("--method", &c.method, "NAME",
              "gauss-newton (default: Levenberg-Marquardt on random pixel subsets) or sgd (the paper's)");
  parser.Int("--seed", &c.seed, mm::cli::IntegersFrom(0, 1e9), "N", "random pixel subsets (default 1)");
  parser.Number("--sigma-image", &c.options.sigma_image, "S",
                "sigma_I of eq. (6), colour units 0..1 (default " + std::to_string(c.options.sigma_image) + ")");
  parser.Number("--sigma-feature", &c.options.sigma_feature_px, "PX",
                "sigma_F of eq. (7), pixels (default " + std::to_string(c.options.sigma_feature_px) + ")");
  parser.Number("--effective-pixels", &c.options.effective_pixels, "N",
                "E_I is scaled to N independent pixels (default " + std::to_string(c.options.effective_pixels) + ")");
  parser.Number("--prior-scale", &c.options.prior_scale, "S", "scales every coefficient prior sigma (default 1)");
  parser.Flag("--no-texture", &c.no_texture, "do not extract the texture");
  parser.Group("Outputs");
  parser.Text("-o,--output", &c.output, "FIT.h5", "the fit file (required)");
  parser.Text(
      "--pictures", &c.pictures, "PREFIX",
      "PNG pictures PREFIX-overlay, -texture, -points, -residual, -stages, -summary (default: FIT without .h5)");
  parser.Text("--mesh", &c.mesh, "FILE.ply|FILE.obj", "the textured mesh of the first image's fit");
  parser.Text("--report", &c.report, "FILE.json", "figures of the fit: costs, errors, time per stage");
  parser.Flag("-q,--quiet", &c.quiet, "no progress line");
}

void CheckCommand(const mm::cli::Parser& parser, FitCommand& c) {
  if (c.images.empty()) throw parser.Error("no IMAGE given");
  if (c.model_path.empty()) throw parser.Error("no --model given");
  if (c.output.empty()) throw parser.Error("no --output given");
  if (!EndsWith(c.output, ".h5")) throw parser.Error("--output: \"" + c.output + "\" must end in .h5");
  if (!c.landmarks.empty() && c.landmarks.size() != c.images.size()) {
    throw parser.Error("--landmarks: " + std::to_string(c.landmarks.size()) + " files for " +
                       std::to_string(c.images.size()) + " images (one per image)");
  }
  if (!c.mesh.empty() && !EndsWith(c.mesh, ".ply") && !EndsWith(c.mesh, ".obj")) {
    throw parser.Error("--mesh: \"" + c.mesh + "\" must end in .ply or .obj");
  }
  if (c.pictures.empty()) c.pictures = Stem(c.output);
  mm::cli::CheckUsage([&] { return mm::ParseFitMethod(c.method); }, "--method: ");
}

void PrintReport(const mm::FitResult& fit) {
  for (const mm::FitStageReport& s : fit.stages) {
    std::cout << "  stage " << std::left << std::setw(15) << s.name << std::right << " " << s.level_width << " x "
              << s.level_height << ", " << s.iterations << " iterations, " << std::fixed << std::setprecision(3)
              << s.seconds << " s, E " << std::setprecision(1) << s.cost << " (E_I " << s.cost_image << ", E_F "
              << s.cost_feature << "), feature points " << std::setprecision(2) << s.feature_error_px << " px\n";
  }
  for (std::size_t v = 0; v < fit.views.size(); ++v) {
    const mm::FitViewResult& r = fit.views[v];
    std::cout << "  image " << v << ": feature points " << std::setprecision(2) << r.feature_error_px
              << " px mean, colour RMS " << std::setprecision(4) << r.image_rms << " over " << r.visible_face_pixels
              << " face pixels\n";
  }
  std::cout << "  total " << std::setprecision(2) << fit.seconds << " s\n";
}

nlohmann::json ReportJson(const mm::FitResult& fit) {
  nlohmann::json j;
  for (const mm::FitStageReport& s : fit.stages) {
    j["stages"].push_back({{"name", s.name},
                           {"width", s.level_width},
                           {"height", s.level_height},
                           {"iterations", s.iterations},
                           {"seconds", s.seconds},
                           {"cost", s.cost},
                           {"cost_image", s.cost_image},
                           {"cost_feature", s.cost_feature},
                           {"feature_error_px", s.feature_error_px}});
  }
  for (const mm::FitViewResult& r : fit.views) {
    j["images"].push_back(
        {{"feature_error_px", r.feature_error_px}, {"image_rms", r.image_rms}, {"face_pixels", r.visible_face_pixels}});
  }
  j["seconds"] = fit.seconds;
  return j;
}

}  // namespace

// The images and their feature points (given, or found by dlib).
std::vector<mm::FitView> LoadViews(const FitCommand& c) {
  std::vector<mm::FitView> views;
  std::unique_ptr<mm::LandmarkDetector> detector;
  for (std::size_t i = 0; i < c.images.size(); ++i) {
    mm::FitView view;
    view.name = c.images[i];
    view.image = mm::ReadImageFile(c.images[i]);
    if (!c.landmarks.empty()) {
      view.points = mm::ReadFeaturePoints(c.landmarks[i], view.image.cols, view.image.rows);
    } else {
      if (!detector) {
        mm::LandmarkDetectorOptions lo;
        lo.predictor_path = c.predictor;
        lo.faces.upsample_steps = c.upsample;
        detector = std::make_unique<mm::LandmarkDetector>(lo);
      }
      const mm::DetectedFace face = detector->Detect(view.image, c.images[i], c.face);
      if (!c.quiet) {
        std::cerr << "mm-fit: " << c.images[i] << ": " << face.faces_found << " face(s) found, using face " << c.face
                  << " (" << static_cast<int>(face.face.box_px.width) << " px wide)\n";
      }
      for (std::size_t k = 0; k < face.landmarks.points.size(); ++k) {
        mm::FitFeaturePoint f;
        f.ibug_id = face.landmarks.ids[k];
        f.image_px = face.landmarks.points[k];
        const Eigen::Vector2d& p = f.image_px;
        if (p.x() < -0.5 || p.y() < -0.5 || p.x() > view.image.cols - 0.5 || p.y() > view.image.rows - 0.5) continue;
        view.points.push_back(f);
      }
      if (!c.save_landmarks.empty()) {
        mm::Landmarks2D l = face.landmarks;
        l.image_path = c.images[i];
        mm::WriteLandmarksJson(l, c.save_landmarks + "." + std::to_string(i) + ".json");
      }
    }
    views.push_back(view);
  }
  return views;
}

// Image i's fit file and pictures.
void WriteView(const FitCommand& c, const mm::MorphableModel& model, const mm::FitResult& fit,
               const std::vector<mm::FitView>& views, const mm::ExtractedTexture& texture, const std::string& sha,
               std::size_t i) {
  const mm::FitRecordSource source{c.model_path, sha,
                                   "mm-fit " + c.method + ", " + std::to_string(views.size()) + " image(s)"};
  const mm::FitFile file = mm::MakeFitRecord(fit, static_cast<int>(i), views[i].image.cols, views[i].image.rows,
                                             c.no_texture ? nullptr : &texture, source);
  mm::WriteFitFile(file, OutputOf(c, i));
  const std::string prefix = views.size() == 1 ? c.pictures : c.pictures + "." + std::to_string(i);
  const mm::Coefficients coeffs = fit.CoefficientsOf(static_cast<int>(i));
  mm::WritePngAtomically(mm::DrawFaceOverImage(model, coeffs, fit.views[i].render, views[i].image),
                         prefix + "-overlay.png");
  if (!c.no_texture) {
    mm::WritePngAtomically(mm::DrawFaceOverImage(model, coeffs, fit.views[i].render, views[i].image, &texture.albedo),
                           prefix + "-texture.png");
  }
  mm::WritePngAtomically(mm::DrawFeaturePoints(model, fit, static_cast<int>(i), views[i].image),
                         prefix + "-points.png");
  mm::WritePngAtomically(mm::DrawResidual(model, coeffs, fit.views[i].render, views[i].image),
                         prefix + "-residual.png");
  mm::WritePngAtomically(mm::DrawStageStrip(model, fit, static_cast<int>(i), views[i].image), prefix + "-stages.png");
  mm::WritePngAtomically(
      mm::DrawFitSummary(model, fit, static_cast<int>(i), views[i].image, c.no_texture ? nullptr : &texture.albedo),
      prefix + "-summary.png");
  std::cout << "wrote " << OutputOf(c, i) << " and " << prefix
            << "-{overlay,texture,points,residual,stages,summary}.png\n";
}

int main(int argc, char** argv) {
  return mm::cli::RunMain("mm-fit", argc, argv, [](const std::vector<std::string>& args) {
    FitCommand c;
    mm::cli::Parser parser("mm-fit", kUsage, kDescription, kFooter);
    Parse(parser, c);
    if (!parser.Parse(args)) return mm::cli::kExitOk;
    CheckCommand(parser, c);
    mm::FitOptions& options = c.options;
    options.method = mm::ParseFitMethod(c.method);
    options.seed = c.seed;
    mm::cli::CheckUsage([&] { options.Check(); });
    // Fail before the work when an output cannot be written.
    for (std::size_t i = 0; i < c.images.size(); ++i) mm::CheckOutputWritable(OutputOf(c, i));
    for (const std::string* path : {&c.mesh, &c.report}) {
      if (!path->empty()) mm::CheckOutputWritable(*path);
    }
    mm::MorphableModel model = mm::MorphableModel::Load(c.model_path);
    if (!c.landmark_map.empty()) ApplyLandmarkMap(c.landmark_map, &model);
    const std::vector<mm::FitView> views = LoadViews(c);
    mm::cli::Progress progress;
    const mm::FitResult fit = mm::FitModel(model, views, options, [&](const mm::FitProgress& p) {
      if (c.quiet) return;
      std::ostringstream line;
      line << "mm-fit: stage " << p.stage + 1 << "/" << p.num_stages << " " << p.stage_name << ", iteration "
           << p.iteration << "/" << p.iterations << ", E " << std::fixed << std::setprecision(1) << p.cost
           << ", feature points " << std::setprecision(2) << p.feature_error_px << " px";
      progress.Update(line.str());
    });
    progress.Done();

    std::vector<mm::TextureView> texture_views;
    for (std::size_t i = 0; i < views.size(); ++i) {
      texture_views.push_back({fit.CoefficientsOf(static_cast<int>(i)), fit.views[i].render, views[i].image});
    }
    mm::ExtractedTexture texture;
    if (!c.no_texture) texture = mm::ExtractTexture(model, texture_views);

    const std::string sha = mm::Sha256FileHex(c.model_path);
    for (std::size_t i = 0; i < views.size(); ++i) WriteView(c, model, fit, views, texture, sha, i);
    if (!c.mesh.empty()) {
      mm::Instance instance = model.ComputeInstance(fit.CoefficientsOf(0));
      if (!c.no_texture) instance.albedo = texture.albedo;
      mm::WriteInstanceMesh(instance, model.triangles(), c.mesh);
    }
    PrintReport(fit);
    if (!c.report.empty()) mm::WriteFileAtomically(c.report, ReportJson(fit).dump(2) + "\n");
    return mm::cli::kExitOk;
  });
}
