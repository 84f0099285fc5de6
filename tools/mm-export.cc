// mm-export MODEL.h5 -o model.glb: the model as a glTF 2.0 binary file, the mean face (or an instance) with
// the expression examples and components (and optionally the leading identity components) as morph targets,
// for Blender, three.js and other 3D tools (runtime/model/gltf_export.h).
#include <iostream>

#include "formats/atomic_file.h"
#include "runtime/model/gltf_export.h"
#include "runtime/model/instance_io.h"
#include "runtime/model/morphable_model.h"
#include "tools/cli.h"

namespace {

constexpr const char* kUsage = "Usage: mm-export MODEL.h5 -o MODEL.glb [options]";
constexpr const char* kDescription =
    R"(Writes the model (our model files and Basel Face Model files) as a glTF 2.0 binary file (.glb): the mean
face, or the instance of --coefficients, with normals and per-vertex colour, and morph targets named in
mesh.extras.targetNames: the model's labelled expression examples (weight 1 = the example), then
"expression_0".. and "identity_0".. for the components (weight 1 = +1 standard deviation). Metres, +Y up,
+Z out of the face: the model frame scaled from millimetres.)";
constexpr const char* kFooter = "Exit status: 0 on success, 1 on bad input, 2 on bad usage.";

bool EndsWith(const std::string& text, const std::string& suffix) {
  return text.size() >= suffix.size() && text.compare(text.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

int main(int argc, char** argv) {
  return mm::cli::RunMain("mm-export", argc, argv, [](const std::vector<std::string>& args) {
    std::vector<std::string> positionals;
    std::string output, coefficients_path;
    bool no_examples = false, no_normal_deltas = false;
    mm::GltfExportOptions options;
    mm::cli::Parser parser("mm-export", kUsage, kDescription, kFooter);
    parser.Text("-o,--output", &output, "FILE.glb", "the glTF binary file to write (- for standard output)");
    parser.Text("--coefficients", &coefficients_path, "FILE.json",
                R"(the base instance {"shape": [...], "color": [...], "expression": [...]} (default: the mean))");
    parser.Int("--expression-components", &options.expression_components, mm::cli::IntegersFrom(0), "K",
               "the leading K expression components as morph targets (default: all)");
    parser.Int("--identity-components", &options.identity_components, mm::cli::IntegersFrom(0), "K",
               "the leading K shape components as morph targets (default 0)");
    parser.Flag("--no-examples", &no_examples, "no morph targets for the labelled expression examples");
    parser.Flag("--no-normal-deltas", &no_normal_deltas, "morph targets move positions only");
    parser.Positionals("MODEL.h5", &positionals);
    if (!parser.Parse(args)) return mm::cli::kExitOk;
    if (positionals.empty()) throw parser.Error("no MODEL.h5 given");
    if (positionals.size() > 1) {
      throw parser.Error("more than one MODEL given (\"" + positionals[0] + "\", \"" + positionals[1] + "\")");
    }
    if (output.empty()) throw parser.Error("no output given (-o MODEL.glb)");
    if (!EndsWith(output, ".glb") && !mm::IsStandardOutput(output)) {
      throw parser.Error("--output: \"" + output + "\" must end in .glb (or be - for standard output)");
    }
    options.expression_examples = !no_examples;
    options.normal_deltas = !no_normal_deltas;
    options.generator = mm::cli::VersionLine("mm-export");

    mm::CheckOutputWritable(output);
    const mm::MorphableModel model = mm::MorphableModel::Load(positionals[0]);
    mm::Coefficients coefficients;
    if (!coefficients_path.empty()) coefficients = mm::ReadCoefficientsJson(coefficients_path);
    model.CheckCoefficients(coefficients);
    const mm::Instance instance = model.ComputeInstance(coefficients);
    const std::vector<mm::GltfMorphTarget> targets = mm::ModelMorphTargets(model, options);
    const std::string glb = mm::EncodeGlb(instance, model.triangles(), targets, options);
    mm::WriteFileAtomically(output, glb);

    std::ostream& log = mm::IsStandardOutput(output) ? std::cerr : std::cout;
    log << "mm-export: " << positionals[0] << ": " << model.num_vertices() << " vertices, " << model.num_triangles()
        << " triangles, " << targets.size() << " morph targets; wrote " << output << " (" << glb.size() << " bytes)\n";
    return mm::cli::kExitOk;
  });
}
