// Reading scan meshes: Wavefront OBJ (positions, optional "v x y z r g b" vertex colours, texture
// coordinates and a map_Kd texture from the .mtl) and PLY (ASCII or binary little-endian; vertex colours
// red/green/blue, texture coordinates s/t, u/v or texture_u/texture_v, "comment TextureFile"), each also
// gzip-compressed (name ending in .gz, decompressed with gzip -dc). Polygons are fan-triangulated.
// Positions are returned as stored (no unit conversion).
#pragma once

#include <string>

#include "builder/core/mesh.h"

namespace mm {

// Throws FormatError naming the file, the item and what was found.
TriMesh ReadMesh(const std::string& path);

// Writes a PLY (binary little-endian) with vertex colours when present, atomically.
void WritePly(const TriMesh& mesh, const std::string& path);

}  // namespace mm
