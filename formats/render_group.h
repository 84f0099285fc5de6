// The /render group that the fit and the track files share (schemas/fit.md, schemas/track.md): the
// imaging model's parameters (RenderParameters, eq. 8's rho) as HDF5 datasets. Internal to mm_formats:
// the readers call it after the schema checks.
#pragma once

#include "formats/fit_file.h"
#include "formats/hdf5_io.h"

namespace mm {

RenderParameters ReadRenderGroup(const h5::File& file);
void WriteRenderGroup(h5::File& file, const RenderParameters& render);

}  // namespace mm
