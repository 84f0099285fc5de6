// Reading scan meshes: Wavefront OBJ (positions, optional "v x y z r g b" vertex colours, texture
// coordinates and a map_Kd texture from the .mtl) and PLY (ASCII or binary little-endian; vertex colours
// red/green/blue, texture coordinates s/t, u/v or texture_u/texture_v, "comment TextureFile"), each also
// gzip-compressed (name ending in .gz, decompressed with gzip -dc). Polygons are fan-triangulated.
// Positions are returned as stored (no unit conversion).
#pragma once

#include <cstddef>
#include <string>

#include "builder/core/mesh.h"

namespace mm {

// Faces ReadMesh dropped: repeats of another face's three vertices (in any order) and faces that use one
// vertex twice. They add no surface (a hostile file repeating one face 20,000 times slowed ingest 20-fold).
struct MeshReadReport {
  std::size_t duplicate_faces = 0;
  std::size_t degenerate_faces = 0;
};

// Throws FormatError naming the file, the item and what was found (also when no face is left).
TriMesh ReadMesh(const std::string& path, MeshReadReport* report = nullptr);

// Writes a PLY (binary little-endian) with vertex colours when present, atomically.
void WritePly(const TriMesh& mesh, const std::string& path);

}  // namespace mm
