// mm-render MODEL.h5: render an instance of eq. (5) with the imaging model of section 3.1 to PNG, and
// optionally export it as a coloured PLY or OBJ mesh.
#include <cmath>
#include <cstdint>
#include <iostream>
#include <sstream>

#include "formats/error.h"
#include "formats/fit_file.h"
#include "formats/sha256.h"
#include "runtime/model/instance_io.h"
#include "runtime/model/morphable_model.h"
#include "runtime/render/rasterizer.h"
#include "tools/cli.h"

namespace {

constexpr const char* kUsage = R"(Usage: mm-render MODEL.h5 [options]

Renders an instance S(alpha, gamma), T(beta) of the model (our model files and Basel Face Model files)
with a perspective camera, Phong shading (ambient + one parallel light) and the colour transform of the
seed paper's section 3.1, and writes it as PNG. The same coefficients and options give identical images.

Coefficients (default: the mean face):
  --coefficients FILE.json   {"shape": [...], "color": [...], "expression": [...]} (missing = zeros)
  --random-seed N            draw alpha, beta, gamma from the prior (reproducible for N)
  --random-scale S           scale of the random draw in standard deviations (default 1)
  --fit FILE.h5              coefficients, pose, light, camera and image size of a fit file
  --neutral                  set gamma = 0 (section 3.2)
  --expression LABEL         use the model's expression example LABEL as gamma
  --save-coefficients F.json write the coefficients used

Camera and pose (defaults: frontal, the instance framed to fill 80% of the image):
  --width N, --height N      image size in pixels (default 640 x 480, or the fit file's)
  --pitch DEG, --yaw DEG, --roll DEG   rotation R = Rz(roll) Ry(yaw) Rx(pitch)
  --translation X,Y,Z        model origin in the camera frame, mm (camera looks down -z)
  --focal PX                 focal length in pixels (default 1000)
  --principal-point X,Y      offset from the image centre, pixels

Light and colour:
  --ambient R,G,B            (default 0.6,0.6,0.6)
  --directional R,G,B        (default 0.4,0.4,0.4)
  --light-direction X,Y,Z    towards the light, camera frame (default 0,0,1)
  --specular K, --shininess N, --contrast C
  --gains R,G,B, --offsets R,G,B
  --background R,G,B         colour of uncovered pixels (default 0,0,0)
  --antialias N              N x N samples per pixel: 1 (off), 3, 5 or 7 (default 3)

Output:
  -o, --output FILE.png      (default render.png)
  --mesh FILE.ply|FILE.obj   also export the instance mesh with per-vertex colours
  -h, --help                 show this help

Exit status: 0 on success, 1 on bad input, 2 on bad usage.
)";

int ParseInt(const std::string& option, const std::string& text) {
  const double v = mm::cli::ParseNumber(option, text);
  if (v != std::floor(v) || std::abs(v) > 1e9) {
    throw mm::cli::UsageError(option + ": expected an integer, found \"" + text + "\"");
  }
  return static_cast<int>(v);
}

template <int N>
Eigen::Matrix<double, N, 1> ParseVector(const std::string& option, const std::string& text) {
  Eigen::Matrix<double, N, 1> v;
  std::stringstream ss(text);
  std::string item;
  int i = 0;
  while (std::getline(ss, item, ',')) {
    if (i >= N) break;
    v[i++] = mm::cli::ParseNumber(option, item);
  }
  if (i != N || std::count(text.begin(), text.end(), ',') != N - 1) {
    throw mm::cli::UsageError(option + ": expected " + std::to_string(N) + " comma-separated numbers, found \"" + text +
                              "\"");
  }
  return v;
}

constexpr double kDegree = 3.14159265358979323846 / 180.0;

}  // namespace

int main(int argc, char** argv) {
  return mm::cli::RunMain("mm-render", argc, argv, [](const std::vector<std::string>& args) {
    std::string model_path, output = "render.png", mesh_path, coefficients_path, fit_path, save_path, expression;
    bool neutral = false, have_seed = false, have_translation = false, have_width = false, have_height = false;
    std::uint64_t seed = 0;
    double random_scale = 1.0;
    mm::RenderParameters params;
    mm::RenderOptions options;
    options.antialias = 3;
    // Options that override the fit file are applied after it is read.
    std::vector<std::pair<std::string, std::string>> overrides;
    for (std::size_t i = 0; i < args.size(); ++i) {
      const std::string& arg = args[i];
      if (mm::cli::IsHelp(arg)) {
        std::cout << kUsage;
        return mm::cli::kExitOk;
      }
      auto value = [&]() -> std::string {
        if (i + 1 >= args.size()) throw mm::cli::UsageError(arg + ": missing value");
        return args[++i];
      };
      if (arg == "-o" || arg == "--output") {
        output = value();
      } else if (arg == "--mesh") {
        mesh_path = value();
      } else if (arg == "--coefficients") {
        coefficients_path = value();
      } else if (arg == "--fit") {
        fit_path = value();
      } else if (arg == "--save-coefficients") {
        save_path = value();
      } else if (arg == "--expression") {
        expression = value();
      } else if (arg == "--neutral") {
        neutral = true;
      } else if (arg == "--random-seed") {
        const std::string v = value();
        const int s = ParseInt(arg, v);
        if (s < 0) throw mm::cli::UsageError(arg + ": expected a non-negative integer, found \"" + v + "\"");
        seed = static_cast<std::uint64_t>(s);
        have_seed = true;
      } else if (arg == "--random-scale") {
        random_scale = mm::cli::ParseNumber(arg, value());
      } else if (arg == "--width" || arg == "--height" || arg == "--antialias") {
        const int v = ParseInt(arg, value());
        if (arg == "--width") {
          options.width = v;
          have_width = true;
        } else if (arg == "--height") {
          options.height = v;
          have_height = true;
        } else {
          options.antialias = v;
        }
      } else if (arg == "--pitch" || arg == "--yaw" || arg == "--roll" || arg == "--translation" || arg == "--focal" ||
                 arg == "--principal-point" || arg == "--ambient" || arg == "--directional" ||
                 arg == "--light-direction" || arg == "--specular" || arg == "--shininess" || arg == "--contrast" ||
                 arg == "--gains" || arg == "--offsets" || arg == "--background") {
        overrides.emplace_back(arg, value());
      } else if (!arg.empty() && arg[0] == '-') {
        throw mm::cli::UsageError("unknown option " + arg);
      } else if (model_path.empty()) {
        model_path = arg;
      } else {
        throw mm::cli::UsageError("more than one MODEL given (\"" + model_path + "\", \"" + arg + "\")");
      }
    }
    if (model_path.empty()) throw mm::cli::UsageError("no MODEL.h5 given");
    auto ends_with = [](const std::string& text, const std::string& suffix) {
      return text.size() >= suffix.size() && text.compare(text.size() - suffix.size(), suffix.size(), suffix) == 0;
    };
    if (!ends_with(output, ".png")) throw mm::cli::UsageError("--output: \"" + output + "\" must end in .png");
    if (!mesh_path.empty() && !ends_with(mesh_path, ".ply") && !ends_with(mesh_path, ".obj")) {
      throw mm::cli::UsageError("--mesh: \"" + mesh_path + "\" must end in .ply or .obj");
    }
    if (have_seed + !coefficients_path.empty() + !fit_path.empty() > 1) {
      throw mm::cli::UsageError("--random-seed, --coefficients and --fit are alternatives: give at most one");
    }
    if (!expression.empty() && neutral) throw mm::cli::UsageError("--neutral and --expression exclude each other");

    const mm::MorphableModel model = mm::MorphableModel::Load(model_path);
    mm::Coefficients coefficients;
    if (have_seed) coefficients = model.RandomCoefficients(seed, static_cast<float>(random_scale));
    if (!coefficients_path.empty()) coefficients = mm::ReadCoefficientsJson(coefficients_path);
    if (!fit_path.empty()) {
      const mm::FitFile fit = mm::ReadFitFile(fit_path);
      if (!fit.model_sha256.empty()) {
        const std::string sha = mm::Sha256FileHex(model_path);
        if (sha != fit.model_sha256) {
          std::cerr << "mm-render: warning: " << fit_path << " was fitted with a model of SHA-256 " << fit.model_sha256
                    << " (" << fit.model_path << "), " << model_path << " has " << sha << "\n";
        }
      }
      coefficients.shape = fit.shape_coefficients.cast<float>();
      coefficients.color = fit.color_coefficients.cast<float>();
      coefficients.expression = fit.expression_coefficients.cast<float>();
      params = fit.render;
      have_translation = true;
      if (!have_width && fit.image_width > 0) options.width = fit.image_width;
      if (!have_height && fit.image_height > 0) options.height = fit.image_height;
    }
    if (neutral) coefficients = model.Neutral(coefficients);
    if (!expression.empty()) coefficients = model.WithExpression(coefficients, expression);
    model.CheckCoefficients(coefficients);

    for (const auto& [option, text] : overrides) {
      if (option == "--pitch") params.rotation_rad[0] = mm::cli::ParseNumber(option, text) * kDegree;
      if (option == "--yaw") params.rotation_rad[1] = mm::cli::ParseNumber(option, text) * kDegree;
      if (option == "--roll") params.rotation_rad[2] = mm::cli::ParseNumber(option, text) * kDegree;
      if (option == "--translation") {
        params.translation_mm = ParseVector<3>(option, text);
        have_translation = true;
      }
      if (option == "--focal") params.focal_length_px = mm::cli::ParseNumber(option, text);
      if (option == "--principal-point") params.principal_point_px = ParseVector<2>(option, text);
      if (option == "--ambient") params.ambient_rgb = ParseVector<3>(option, text);
      if (option == "--directional") params.directional_rgb = ParseVector<3>(option, text);
      if (option == "--light-direction") params.light_direction = ParseVector<3>(option, text);
      if (option == "--specular") params.specular = mm::cli::ParseNumber(option, text);
      if (option == "--shininess") params.shininess = mm::cli::ParseNumber(option, text);
      if (option == "--contrast") params.color_contrast = mm::cli::ParseNumber(option, text);
      if (option == "--gains") params.gains = ParseVector<3>(option, text);
      if (option == "--offsets") params.offsets = ParseVector<3>(option, text);
      if (option == "--background") options.background_rgb = ParseVector<3>(option, text).cast<float>();
    }
    options.Check();
    mm::CheckRenderParameters(params);

    const mm::Instance instance = model.ComputeInstance(coefficients);
    if (!have_translation) params = mm::FrameVertices(instance.vertices, params, options.width, options.height);
    mm::Renderer renderer;
    mm::RenderedImage image;
    renderer.Render(model, instance, params, options, &image);
    mm::WritePngAtomically(image.ToBgr8(), output);
    if (!mesh_path.empty()) mm::WriteInstanceMesh(instance, model.triangles(), mesh_path);
    if (!save_path.empty()) mm::WriteCoefficientsJson(coefficients, save_path);

    std::size_t covered = 0;
    for (std::uint8_t m : image.mask) covered += m;
    std::cout << "mm-render: " << model_path << ": " << model.num_vertices() << " vertices, " << model.num_triangles()
              << " triangles; wrote " << output << " (" << options.width << " x " << options.height << ", " << covered
              << " face pixels, translation " << params.translation_mm.transpose() << " mm)";
    if (!mesh_path.empty()) std::cout << " and " << mesh_path;
    std::cout << "\n";
    return mm::cli::kExitOk;
  });
}
