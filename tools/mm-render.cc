// mm-render MODEL.h5: render an instance of eq. (5) with the imaging model of section 3.1 to PNG, and
// optionally export it as a coloured PLY or OBJ mesh, or as glTF 2.0 binary with the model's morph targets.
#include <cmath>
#include <cstdint>
#include <functional>
#include <iostream>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/fit_file.h"
#include "formats/sha256.h"
#include "formats/units.h"
#include "runtime/model/gltf_export.h"
#include "runtime/model/instance_io.h"
#include "runtime/model/morphable_model.h"
#include "runtime/render/rasterizer.h"
#include "tools/cli.h"

namespace {

constexpr const char* kUsage = "Usage: mm-render MODEL.h5 [options]";
constexpr const char* kDescription =
    R"(Renders an instance S(alpha, gamma), T(beta) of the model (our model files and Basel Face Model files)
with a perspective camera, Phong shading (ambient + one parallel light) and the colour transform of the
seed paper's section 3.1, and writes it as PNG. The same coefficients and options give identical images.)";
constexpr const char* kFooter = "Exit status: 0 on success, 1 on bad input, 2 on bad usage.";

constexpr double kDegree = mm::kPi / 180.0;

// The camera, pose, light and colour options: they override the fit file, so they are applied after it.
struct Overrides {
  std::optional<double> pitch_deg, yaw_deg, roll_deg, focal, specular, shininess, contrast;
  std::optional<Eigen::Vector3d> translation, ambient, directional, light_direction, gains, offsets, background;
  std::optional<Eigen::Vector2d> principal_point;
};

struct RenderCommand {
  std::vector<std::string> positionals;
  std::string model_path, output = "render.png", mesh_path, coefficients_path, fit_path, save_path, expression;
  bool neutral = false, no_texture = false;
  std::optional<std::uint64_t> seed;
  double random_scale = 1.0;
  std::optional<int> width, height;
  mm::RenderOptions options;
  Overrides overrides;
};

// "x,y,z" (n = 3) or "x,y" (n = 2) into an optional Eigen vector.
template <int N>
std::function<void(const std::vector<double>&)> SetVector(std::optional<Eigen::Matrix<double, N, 1>>* target) {
  return [target](const std::vector<double>& v) {
    Eigen::Matrix<double, N, 1> m;
    for (int i = 0; i < N; ++i) m[i] = v[static_cast<std::size_t>(i)];
    *target = m;
  };
}

void AddCoefficientOptions(mm::cli::Parser& parser, RenderCommand& c) {
  parser.Group("Coefficients (default: the mean face)");
  parser.Text("--coefficients", &c.coefficients_path, "FILE.json",
              R"({"shape": [...], "color": [...], "expression": [...]} (missing = zeros))");
  parser.Int("--random-seed", &c.seed, mm::cli::IntegersFrom(0, 1e9), "N",
             "draw alpha, beta, gamma from the prior (reproducible for N)");
  parser.Number("--random-scale", &c.random_scale, "S", "scale of the random draw in standard deviations (default 1)");
  parser.Text("--fit", &c.fit_path, "FILE.h5",
              "coefficients, pose, light, camera, image size and extracted texture of a fit file");
  parser.Flag("--neutral", &c.neutral, "set gamma = 0 (section 3.2)");
  parser.Flag("--model-color", &c.no_texture, "with --fit: the model's colour (beta), not the fit's extracted texture");
  parser.Text("--expression", &c.expression, "LABEL", "use the model's expression example LABEL as gamma");
  parser.Text("--save-coefficients", &c.save_path, "F.json", "write the coefficients used (- for standard output)");
}

void AddCameraOptions(mm::cli::Parser& parser, RenderCommand& c) {
  Overrides& o = c.overrides;
  parser.Group("Camera and pose (defaults: frontal, the instance framed to fill 80% of the image)");
  parser.Int("--width", &c.width, mm::cli::IntegersFrom(-1e9, 1e9), "N",
             "image width in pixels (default 640, or the fit file's)");
  parser.Int("--height", &c.height, mm::cli::IntegersFrom(-1e9, 1e9), "N",
             "image height in pixels (default 480, or the fit file's)");
  parser.Number("--pitch", &o.pitch_deg, "DEG", "rotation about x; R = Rz(roll) Ry(yaw) Rx(pitch)");
  parser.Number("--yaw", &o.yaw_deg, "DEG", "rotation about y");
  parser.Number("--roll", &o.roll_deg, "DEG", "rotation about z");
  parser.Numbers("--translation", 3, SetVector<3>(&o.translation), "X,Y,Z",
                 "model origin in the camera frame, mm (camera looks down -z)");
  parser.Number("--focal", &o.focal, "PX", "focal length in pixels (default 1000)");
  parser.Numbers("--principal-point", 2, SetVector<2>(&o.principal_point), "X,Y",
                 "offset from the image centre, pixels");
}

void AddLightOptions(mm::cli::Parser& parser, RenderCommand& c) {
  Overrides& o = c.overrides;
  parser.Group("Light and colour");
  parser.Numbers("--ambient", 3, SetVector<3>(&o.ambient), "R,G,B", "(default 0.6,0.6,0.6)");
  parser.Numbers("--directional", 3, SetVector<3>(&o.directional), "R,G,B", "(default 0.4,0.4,0.4)");
  parser.Numbers("--light-direction", 3, SetVector<3>(&o.light_direction), "X,Y,Z",
                 "towards the light, camera frame (default 0,0,1)");
  parser.Number("--specular", &o.specular, "K", "Phong k_s (default 0.1)");
  parser.Number("--shininess", &o.shininess, "N", "Phong exponent (default 20)");
  parser.Number("--contrast", &o.contrast, "C", "colour contrast c of section 3.1 (default 1)");
  parser.Numbers("--gains", 3, SetVector<3>(&o.gains), "R,G,B", "colour gains (default 1,1,1)");
  parser.Numbers("--offsets", 3, SetVector<3>(&o.offsets), "R,G,B", "colour offsets (default 0,0,0)");
  parser.Numbers("--background", 3, SetVector<3>(&o.background), "R,G,B", "colour of uncovered pixels (default 0,0,0)");
  parser.Int("--antialias", &c.options.antialias, mm::cli::IntegersFrom(-1e9, 1e9), "N",
             "N x N samples per pixel: 1 (off), 3, 5 or 7 (default 3)");
}

void AddOutputOptions(mm::cli::Parser& parser, RenderCommand& c) {
  parser.Group("Output");
  parser.Text("-o,--output", &c.output, "FILE.png", "(default render.png; - for standard output)");
  parser.Text("--mesh", &c.mesh_path, "FILE.ply|FILE.obj|FILE.glb",
              "also export the instance mesh with per-vertex colours (.glb: glTF 2.0 binary\nwith the "
              "expression examples and components as morph targets, as mm-export)");
  parser.Positionals("MODEL.h5", &c.positionals);
}

bool EndsWith(const std::string& text, const std::string& suffix) {
  return text.size() >= suffix.size() && text.compare(text.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// The checks of the command line as a whole (bad usage, before anything is read or written).
void CheckCommand(const mm::cli::Parser& parser, RenderCommand& c) {
  if (c.positionals.empty()) throw parser.Error("no MODEL.h5 given");
  c.model_path = c.positionals[0];
  if (c.positionals.size() > 1) {
    throw parser.Error("more than one MODEL given (\"" + c.model_path + "\", \"" + c.positionals[1] + "\")");
  }
  if (!EndsWith(c.output, ".png") && c.output != "-") {
    throw parser.Error("--output: \"" + c.output + "\" must end in .png (or be - for standard output)");
  }
  if (!c.mesh_path.empty() && !EndsWith(c.mesh_path, ".ply") && !EndsWith(c.mesh_path, ".obj") &&
      !EndsWith(c.mesh_path, ".glb")) {
    throw parser.Error("--mesh: \"" + c.mesh_path + "\" must end in .ply, .obj or .glb");
  }
  if (mm::IsStandardOutput(c.output) + mm::IsStandardOutput(c.save_path) > 1) {
    throw parser.Error("only one output can be - (standard output)");
  }
  if (c.seed.has_value() + !c.coefficients_path.empty() + !c.fit_path.empty() > 1) {
    throw parser.Error("--random-seed, --coefficients and --fit are alternatives: give at most one");
  }
  if (!c.expression.empty() && c.neutral) throw parser.Error("--neutral and --expression exclude each other");
  if (c.width) c.options.width = *c.width;
  if (c.height) c.options.height = *c.height;
}

// The pose, light and colour options over the defaults or the fit file's.
void ApplyOverrides(const Overrides& o, mm::RenderParameters* params, mm::RenderOptions* options,
                    bool* have_translation) {
  if (o.pitch_deg) params->rotation_rad[0] = *o.pitch_deg * kDegree;
  if (o.yaw_deg) params->rotation_rad[1] = *o.yaw_deg * kDegree;
  if (o.roll_deg) params->rotation_rad[2] = *o.roll_deg * kDegree;
  if (o.translation) {
    params->translation_mm = *o.translation;
    *have_translation = true;
  }
  if (o.focal) params->focal_length_px = *o.focal;
  if (o.principal_point) params->principal_point_px = *o.principal_point;
  if (o.ambient) params->ambient_rgb = *o.ambient;
  if (o.directional) params->directional_rgb = *o.directional;
  if (o.light_direction) params->light_direction = *o.light_direction;
  if (o.specular) params->specular = *o.specular;
  if (o.shininess) params->shininess = *o.shininess;
  if (o.contrast) params->color_contrast = *o.contrast;
  if (o.gains) params->gains = *o.gains;
  if (o.offsets) params->offsets = *o.offsets;
  if (o.background) options->background_rgb = o.background->cast<float>();
}

}  // namespace

int main(int argc, char** argv) {
  return mm::cli::RunMain("mm-render", argc, argv, [](const std::vector<std::string>& args) {
    RenderCommand c;
    c.options.antialias = 3;
    mm::cli::Parser parser("mm-render", kUsage, kDescription, kFooter);
    AddCoefficientOptions(parser, c);
    AddCameraOptions(parser, c);
    AddLightOptions(parser, c);
    AddOutputOptions(parser, c);
    if (!parser.Parse(args)) return mm::cli::kExitOk;
    CheckCommand(parser, c);
    const std::string& model_path = c.model_path;
    const std::string& output = c.output;
    const std::string& mesh_path = c.mesh_path;
    const std::string& fit_path = c.fit_path;
    mm::RenderOptions& options = c.options;
    mm::RenderParameters params;
    bool have_translation = false;

    // Every output can be written (a directory, a device node or a FIFO is refused) before any work.
    for (const std::string* path : {&c.output, &c.mesh_path, &c.save_path}) {
      if (!path->empty()) mm::CheckOutputWritable(*path);
    }
    const mm::MorphableModel model = mm::MorphableModel::Load(model_path);
    mm::Coefficients coefficients;
    Eigen::VectorXf extracted_texture;  // the fit's texture (section 3.1), r, g, b per vertex
    if (c.seed) coefficients = model.RandomCoefficients(*c.seed, static_cast<float>(c.random_scale));
    if (!c.coefficients_path.empty()) coefficients = mm::ReadCoefficientsJson(c.coefficients_path);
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
      if (!c.no_texture && fit.extracted_texture.size() == 3 * model.num_vertices()) {
        extracted_texture = fit.extracted_texture;
      }
      have_translation = true;
      if (!c.width && fit.image_width > 0) options.width = fit.image_width;
      if (!c.height && fit.image_height > 0) options.height = fit.image_height;
    }
    if (c.neutral) coefficients = model.Neutral(coefficients);
    if (!c.expression.empty()) coefficients = model.WithExpression(coefficients, c.expression);
    model.CheckCoefficients(coefficients);

    ApplyOverrides(c.overrides, &params, &options, &have_translation);
    options.Check();
    mm::CheckRenderParameters(params);

    mm::Instance instance = model.ComputeInstance(coefficients);
    if (extracted_texture.size() > 0) {
      instance.albedo = Eigen::Map<const Eigen::Matrix3Xf>(extracted_texture.data(), 3, model.num_vertices());
    }
    if (!have_translation) params = mm::FrameVertices(instance.vertices, params, options.width, options.height);
    mm::Renderer renderer;
    mm::RenderedImage image;
    renderer.Render(model, instance, params, options, &image);
    std::size_t covered = 0;
    for (std::uint8_t m : image.mask) covered += m;
    if (covered == 0) {
      // A blank image is never what a user of mm-render means (the camera inside or behind the head, or the
      // face outside the image): nothing is written.
      std::ostringstream message;
      message << "the face covers none of the " << options.width << " x " << options.height << " pixels (translation "
              << params.translation_mm.x() << "," << params.translation_mm.y() << "," << params.translation_mm.z()
              << " mm, focal length " << params.focal_length_px << " px); nothing written";
      throw std::runtime_error(message.str());
    }
    mm::WritePngAtomically(image.ToBgr8(), output);
    if (EndsWith(mesh_path, ".glb")) {
      mm::GltfExportOptions gltf;
      gltf.generator = mm::cli::VersionLine("mm-render");
      mm::WriteGlb(model, instance, gltf, mesh_path);
    } else if (!mesh_path.empty()) {
      mm::WriteInstanceMesh(instance, model.triangles(), mesh_path);
    }
    if (!c.save_path.empty()) mm::WriteCoefficientsJson(coefficients, c.save_path);

    // With a PNG or a file on standard output, the summary goes to stderr.
    const bool piped =
        mm::IsStandardOutput(output) || mm::IsStandardOutput(mesh_path) || mm::IsStandardOutput(c.save_path);
    std::ostream& log = piped ? std::cerr : std::cout;
    log << "mm-render: " << model_path << ": " << model.num_vertices() << " vertices, " << model.num_triangles()
        << " triangles; wrote " << output << " (" << options.width << " x " << options.height << ", " << covered
        << " face pixels, translation " << params.translation_mm.transpose() << " mm)";
    if (!mesh_path.empty()) log << " and " << mesh_path;
    log << "\n";
    return mm::cli::kExitOk;
  });
}
