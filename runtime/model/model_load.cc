// Kept apart from morphable_model.cc so that programs that build models in memory do not pull in the
// file reader.
#include "formats/model_file.h"
#include "runtime/model/morphable_model.h"

namespace mm {

MorphableModel MorphableModel::Load(const std::string& path) { return MorphableModel(ReadModelFile(path), path); }

}  // namespace mm
