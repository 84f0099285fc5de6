// Writes a model file made from the ICT-FaceKit subset (../shared/data/ict-facekit; real face shapes,
// MIT licence) for the documentation images of the renderer: mm-render then renders it (docs/PERFORMANCE.md
// lists the commands). Usage: mm_make_doc_model OUTPUT.h5
#include <iostream>

#include "formats/model_file.h"
#include "tests/runtime/ict_facekit.h"
#include "tools/cli.h"

int main(int argc, char** argv) {
  return mm::cli::RunMain("mm_make_doc_model", argc, argv, [](const std::vector<std::string>& args) {
    if (args.size() != 1 || mm::cli::IsHelp(args[0])) {
      std::cout << "Usage: mm_make_doc_model OUTPUT.h5\n";
      return args.size() == 1 ? mm::cli::kExitOk : mm::cli::kExitUsage;
    }
    if (!mm::ict::Available()) throw std::runtime_error(mm::ict::Directory() + ": ICT-FaceKit subset not found");
    mm::ModelFile f = mm::ict::MakeModel(10, {"jawOpen", "mouthClose", "mouthSmile_L", "mouthSmile_R", "mouthFunnel",
                                              "mouthPucker", "mouthStretch_L", "mouthStretch_R"});
    mm::ict::CompleteExtension(&f);
    mm::WriteModelFile(f, args[0]);
    std::cout << "mm_make_doc_model: wrote " << args[0] << " (" << f.shape.num_vertices() << " vertices, "
              << f.shape.cells.cols() << " triangles)\n";
    return mm::cli::kExitOk;
  });
}
