// Python bindings, part 2: automatic feature points (dlib), analysis-by-synthesis fitting of section 3.1
// (eqs. 6-8) to one or more images, illumination-corrected texture extraction, and the fit file of a view.
#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/stl.h>

#include <cmath>
#include <filesystem>
#include <memory>

#include "formats/error.h"
#include "formats/sha256.h"
#include "runtime/fit/fitter.h"
#include "runtime/landmarks/landmark_detector.h"
#include "runtime/python/arrays.h"
#include "runtime/python/bindings.h"
#include "runtime/texture/fit_record.h"
#include "runtime/texture/texture_extraction.h"

namespace mm::python {
namespace {

// The feature points of one view: None (automatic, dlib), a landmarks file (.pts or JSON), or a 68 x 2
// array of iBUG points in pixels (rows with NaN are left out).
std::vector<FitFeaturePoint> ViewPoints(const py::object& points, const cv::Mat& image, std::size_t view,
                                        std::unique_ptr<LandmarkDetector>* detector,
                                        const LandmarkDetectorOptions& detector_options, int face) {
  const std::string name = "image " + std::to_string(view);
  std::vector<FitFeaturePoint> out;
  if (points.is_none()) {
    if (!*detector) *detector = std::make_unique<LandmarkDetector>(detector_options);
    const DetectedFace found = (*detector)->Detect(image, name, face);
    for (std::size_t i = 0; i < found.landmarks.points.size(); ++i) {
      FitFeaturePoint f;
      f.ibug_id = found.landmarks.ids[i];
      f.image_px = found.landmarks.points[i];
      out.push_back(f);
    }
    return out;
  }
  if (py::isinstance<py::str>(points) || py::hasattr(points, "__fspath__")) {
    return ReadFeaturePoints(py::str(points).cast<std::string>(), image.cols, image.rows);
  }
  const Eigen::MatrixXd p = points.cast<Eigen::MatrixXd>();
  if (p.rows() != 68 || p.cols() != 2) {
    throw OptionsError("landmarks[" + std::to_string(view) + "]: expected a 68 x 2 array of iBUG points (px), found " +
                       std::to_string(p.rows()) + " x " + std::to_string(p.cols()));
  }
  for (int i = 0; i < 68; ++i) {
    if (!std::isfinite(p(i, 0)) || !std::isfinite(p(i, 1))) continue;
    FitFeaturePoint f;
    f.ibug_id = i;
    f.image_px = p.row(i).transpose();
    out.push_back(f);
  }
  return out;
}

void BindFitOptions(py::module_& m) {
  m.def(
      "detect_landmarks",
      [](const py::array& image, int face, int upsample, const std::string& predictor) {
        LandmarkDetectorOptions options;
        options.predictor_path = predictor;
        options.faces.upsample_steps = upsample;
        options.Check();
        const cv::Mat bgr = ImageFromNumpy(image, "image");
        LandmarkDetector detector(options);
        const DetectedFace found = detector.Detect(bgr, "image", face);
        Eigen::MatrixXd points = Eigen::MatrixXd::Constant(68, 2, NAN);
        for (std::size_t i = 0; i < found.landmarks.points.size(); ++i) {
          points.row(found.landmarks.ids[i]) = found.landmarks.points[i].transpose();
        }
        return points;
      },
      py::arg("image"), py::arg("face") = 0, py::arg("upsample") = 0, py::arg("predictor") = kDefaultShapePredictorPath,
      "the 68 iBUG feature points (68 x 2, px) of face `face` (0 = the largest) found by dlib; FormatError when there "
      "is "
      "none");

  py::class_<FitStage>(m, "FitStage", "One stage of the fitting schedule (coarse to fine).")
      .def(py::init<>())
      .def_readwrite("name", &FitStage::name)
      .def_readwrite("pyramid_level", &FitStage::pyramid_level)
      .def_readwrite("iterations", &FitStage::iterations)
      .def_readwrite("num_shape", &FitStage::num_shape)
      .def_readwrite("num_color", &FitStage::num_color)
      .def_readwrite("num_expression", &FitStage::num_expression)
      .def_readwrite("fit_pose", &FitStage::fit_pose)
      .def_readwrite("fit_focal", &FitStage::fit_focal)
      .def_readwrite("fit_light", &FitStage::fit_light)
      .def_readwrite("fit_color", &FitStage::fit_color)
      .def_readwrite("weight_image", &FitStage::weight_image)
      .def_readwrite("weight_feature", &FitStage::weight_feature)
      .def_readwrite("pixel_samples", &FitStage::pixel_samples);

  py::class_<FitOptions>(m, "FitOptions",
                         "Options of FitModel (runtime/fit/fit_options.h); `stages` is a list (a copy: assign a new "
                         "list to change it).")
      .def(py::init<>())
      .def_property(
          "method", [](const FitOptions& o) { return std::string(FitMethodName(o.method)); },
          [](FitOptions& o, const std::string& name) { o.method = ParseFitMethod(name); },
          "'gauss-newton' (default) or 'sgd' (the paper's stochastic gradient descent)")
      .def_readwrite("stages", &FitOptions::stages)
      .def_readwrite("sigma_image", &FitOptions::sigma_image)
      .def_readwrite("effective_pixels", &FitOptions::effective_pixels)
      .def_readwrite("huber_image", &FitOptions::huber_image)
      .def_readwrite("image_face_region_only", &FitOptions::image_face_region_only)
      .def_readwrite("sigma_feature_px", &FitOptions::sigma_feature_px)
      .def_readwrite("prior_scale", &FitOptions::prior_scale)
      .def_readwrite("start_focal_factor", &FitOptions::start_focal_factor)
      .def_readwrite("start_face_fill", &FitOptions::start_face_fill)
      .def_readwrite("shared_focal_length", &FitOptions::shared_focal_length)
      .def_readwrite("seed", &FitOptions::seed)
      .def("check", &FitOptions::Check);
}

void BindFitCall(py::module_& m) {
  py::class_<FitStageReport>(m, "FitStageReport")
      .def_readonly("name", &FitStageReport::name)
      .def_readonly("level_width", &FitStageReport::level_width)
      .def_readonly("level_height", &FitStageReport::level_height)
      .def_readonly("iterations", &FitStageReport::iterations)
      .def_readonly("seconds", &FitStageReport::seconds)
      .def_readonly("cost", &FitStageReport::cost)
      .def_readonly("feature_error_px", &FitStageReport::feature_error_px);

  py::class_<FitViewResult>(m, "FitViewResult")
      .def_readonly("expression", &FitViewResult::expression)
      .def_readonly("render", &FitViewResult::render)
      .def_readonly("landmarks", &FitViewResult::landmarks)
      .def_readonly("feature_error_px", &FitViewResult::feature_error_px)
      .def_readonly("image_rms", &FitViewResult::image_rms)
      .def_readonly("visible_face_pixels", &FitViewResult::visible_face_pixels);

  py::class_<FitResult>(m, "FitResult")
      .def_readonly("shape", &FitResult::shape)
      .def_readonly("color", &FitResult::color)
      .def_readonly("views", &FitResult::views)
      .def_readonly("stages", &FitResult::stages)
      .def_readonly("seconds", &FitResult::seconds)
      .def("coefficients", &FitResult::CoefficientsOf, py::arg("view") = 0);

  m.def(
      "fit",
      [](const MorphableModel& model, const py::list& images, const py::object& landmarks, const FitOptions& options,
         const std::function<void(int, int, std::string, int, int, double)>& progress, int face,
         const std::string& predictor) {
        if (images.empty()) throw OptionsError("images: expected at least one image");
        py::list points;
        if (landmarks.is_none()) {
          for (std::size_t i = 0; i < images.size(); ++i) points.append(py::none());
        } else {
          points = landmarks.cast<py::list>();
        }
        if (points.size() != images.size()) {
          throw OptionsError("landmarks: expected one entry per image (" + std::to_string(images.size()) + "), found " +
                             std::to_string(points.size()));
        }
        LandmarkDetectorOptions detector_options;
        detector_options.predictor_path = predictor;
        std::unique_ptr<LandmarkDetector> detector;
        std::vector<FitView> views(images.size());
        for (std::size_t i = 0; i < images.size(); ++i) {
          views[i].image = ImageFromNumpy(images[i].cast<py::array>(), "images[" + std::to_string(i) + "]");
          views[i].name = "image " + std::to_string(i);
          views[i].points = ViewPoints(points[i], views[i].image, i, &detector, detector_options, face);
        }
        FitCallback callback;
        if (progress) {
          callback = [&progress](const FitProgress& p) {
            py::gil_scoped_acquire acquire;
            progress(p.stage, p.num_stages, p.stage_name, p.iteration, p.iterations, p.cost);
          };
        }
        py::gil_scoped_release release;
        return FitModel(model, views, options, callback);
      },
      py::arg("model"), py::arg("images"), py::arg("landmarks") = py::none(), py::arg("options") = FitOptions(),
      py::arg("progress") = nullptr, py::arg("face") = 0, py::arg("predictor") = kDefaultShapePredictorPath,
      "Fits the model to images of one person (section 3.1). images: H x W x 3 uint8 r, g, b arrays. landmarks: None "
      "(automatic, dlib) or one entry per image: None, a landmarks file path, or a 68 x 2 array of iBUG points (px, "
      "NaN "
      "rows left out). progress(stage, num_stages, stage_name, iteration, iterations, cost) is called while it runs.");
}

void BindTexture(py::module_& m) {
  py::class_<ExtractedTexture>(m, "ExtractedTexture")
      .def_property_readonly("albedo", ColumnsView(&ExtractedTexture::albedo, true),
                             "N x 3 float32 r, g, b reflectance (a view)")
      .def_property_readonly("valid", VectorView(&ExtractedTexture::valid, false),
                             "N uint8, 1 where an image contributed (a view)")
      .def_property_readonly("weight", ColumnsView(&ExtractedTexture::weight, false),
                             "N float32, the summed weights of the images (0: the model's colour)");

  m.def(
      "extract_texture",
      [](const MorphableModel& model, const FitResult& fit, const py::list& images) {
        if (images.size() != fit.views.size()) {
          throw OptionsError("images: expected the fit's " + std::to_string(fit.views.size()) + " image(s), found " +
                             std::to_string(images.size()));
        }
        std::vector<TextureView> views;
        for (std::size_t i = 0; i < images.size(); ++i) {
          views.push_back({fit.CoefficientsOf(static_cast<int>(i)), fit.views[i].render,
                           ImageFromNumpy(images[i].cast<py::array>(), "images[" + std::to_string(i) + "]")});
        }
        py::gil_scoped_release release;
        return ExtractTexture(model, views);
      },
      py::arg("model"), py::arg("fit"), py::arg("images"),
      "the illumination-corrected texture of the fitted images (end of section 3.1)");

  m.def(
      "fit_record",
      [](const FitResult& fit, int view, int width, int height, const ExtractedTexture* texture,
         const std::string& model_path, std::string model_sha256, const std::string& message) {
        if (model_sha256.empty() && !model_path.empty() && std::filesystem::is_regular_file(model_path)) {
          model_sha256 = Sha256FileHex(model_path);
        }
        return MakeFitRecord(fit, view, width, height, texture, {model_path, model_sha256, message});
      },
      py::arg("fit"), py::arg("view"), py::arg("width"), py::arg("height"), py::arg("texture") = nullptr,
      py::arg("model_path") = "", py::arg("model_sha256") = "", py::arg("message") = "reanimate (Python)",
      "the FitFile of one view, as mm-fit writes it (the model's SHA-256 computed from model_path when not given)");
}

}  // namespace

void BindFit(py::module_& m) {
  BindFitOptions(m);
  BindFitCall(m);
  BindTexture(m);
}

}  // namespace mm::python
