// The reanimate runtime used from another project (examples/downstream): load a model, draw a random face
// from its prior, render it and write a PNG; then fit the model to that picture by analysis by synthesis
// (seed paper section 3.1) and write the fit over the image.
//   reanimate-example MODEL.h5 OUT_DIR
// Writes OUT_DIR/random-face.png and OUT_DIR/fit-overlay.png and prints what it did.
#include <cstdio>
#include <exception>
#include <iostream>
#include <string>
#include <vector>

#include "formats/version.h"
#include "runtime/fit/fit_pictures.h"
#include "runtime/fit/fitter.h"
#include "runtime/model/instance_io.h"
#include "runtime/model/morphable_model.h"
#include "runtime/render/camera.h"
#include "runtime/render/rasterizer.h"

namespace {

// The feature points of eq. (7) for the rendered face: the model's iBUG-68 vertices projected with the
// camera it was rendered with (what a landmark detector would find on a photograph).
std::vector<mm::FitFeaturePoint> ProjectedFeaturePoints(const mm::MorphableModel& model, const mm::Instance& instance,
                                                        const mm::RenderParameters& render, int width, int height) {
  const Eigen::Matrix3d rotation = mm::RotationFromAngles<double>(render.rotation_rad);
  const Eigen::Vector2d center = mm::ImageCenter(render, width, height);
  std::vector<mm::FitFeaturePoint> points;
  for (int id = 0; id < 68; ++id) {
    const int vertex = model.ibug68_vertices()[static_cast<std::size_t>(id)];
    if (vertex < 0) continue;
    const Eigen::Vector3d q = rotation * instance.vertices.col(vertex).cast<double>() + render.translation_mm;
    const Eigen::Vector3d uvw = mm::ProjectToImage<double>(q, render.focal_length_px, center.x(), center.y());
    mm::FitFeaturePoint point;
    point.ibug_id = id;
    point.image_px = uvw.head<2>();
    points.push_back(point);
  }
  return points;
}

int Run(const std::string& model_path, const std::string& out_dir) {
  std::cout << "reanimate " << mm::ToolkitVersion() << " (git " << mm::GitCommit() << ")\n";
  const mm::MorphableModel model = mm::MorphableModel::Load(model_path);
  std::cout << model_path << ": " << model.num_vertices() << " vertices, " << model.num_ibug68_known()
            << " iBUG-68 points\n";

  // A random face: alpha, beta, gamma drawn from the prior (eq. 8), seed 7, framed in a 320 x 320 image.
  const mm::Coefficients face = model.RandomCoefficients(7);
  const mm::Instance instance = model.ComputeInstance(face);
  mm::RenderOptions options;
  options.width = 320;
  options.height = 320;
  options.antialias = 3;
  const mm::RenderParameters render =
      mm::FrameVertices(instance.vertices, mm::RenderParameters(), options.width, options.height);
  mm::Renderer renderer;
  mm::RenderedImage image;
  renderer.Render(model, instance, render, options, &image);
  const cv::Mat picture = image.ToBgr8();
  mm::WritePngAtomically(picture, out_dir + "/random-face.png");
  int face_pixels = 0;
  for (std::uint8_t m : image.mask) face_pixels += m;
  std::cout << "wrote " << out_dir << "/random-face.png (" << options.width << " x " << options.height << ", "
            << face_pixels << " face pixels)\n";

  // Fit the model to the picture: feature points first, then the image, coarse to fine.
  mm::FitView view;
  view.image = picture;
  view.points = ProjectedFeaturePoints(model, instance, render, options.width, options.height);
  view.name = "random-face.png";
  mm::FitOptions fit_options;
  fit_options.image_face_region_only = false;  // a render of the model itself: every face pixel counts
  fit_options.Check();
  const mm::FitResult fit = mm::FitModel(model, {view}, fit_options);
  const mm::FitViewResult& result = fit.views[0];
  mm::WritePngAtomically(mm::DrawFaceOverImage(model, fit.CoefficientsOf(0), result.render, picture),
                         out_dir + "/fit-overlay.png");
  std::printf("fit: %zu stages, feature points %.2f px off, colour RMS %.3f over %d pixels; wrote %s\n",
              fit.stages.size(), result.feature_error_px, result.image_rms, result.visible_face_pixels,
              (out_dir + "/fit-overlay.png").c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::cerr << "usage: reanimate-example MODEL.h5 OUT_DIR\n";
    return 2;
  }
  try {
    return Run(argv[1], argv[2]);
  } catch (const std::exception& e) {
    std::cerr << "reanimate-example: " << e.what() << "\n";
    return 1;
  }
}
