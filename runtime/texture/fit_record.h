// The fit file (formats/fit_file.h, schemas/fit.md) of one fitted image: a FitResult's coefficients and
// rendering parameters for that view, the image's size, the feature points used and, when given, the
// extracted texture. What mm-fit writes; library users (and the Python bindings) write the same file.
#pragma once

#include <string>

#include "formats/fit_file.h"
#include "runtime/fit/fitter.h"
#include "runtime/texture/texture_extraction.h"

namespace mm {

struct FitRecordSource {
  std::string model_path;    // recorded as /model/path
  std::string model_sha256;  // Sha256FileHex(model_path) (formats/sha256.h); 64 lower-case hex digits
  std::string message;       // human-readable detail, e.g. "mm-fit gauss-newton, 1 image(s)"
};

// View `view` of `fit` for an image of width x height px. `texture` (may be null: no /texture group) is
// the ExtractTexture result of the same fit. The light direction is normalised; image_cost is E_I per
// pixel (3 x the RMS colour difference squared). Throws OptionsError for a view out of range or a texture
// whose colours and validity flags differ in number (WriteFitFile checks both against the model's
// vertex count).
FitFile MakeFitRecord(const FitResult& fit, int view, int width_px, int height_px, const ExtractedTexture* texture,
                      const FitRecordSource& source);

}  // namespace mm
