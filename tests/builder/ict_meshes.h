// The ICT-FaceKit meshes as the builder tests use them (test data only, ../shared/data/ict-facekit; the
// tests skip where it is absent): the folder, the vertex ranges of its README, and a loader that keeps
// the parts a laser scanner would see.
#pragma once

#include <string>

#include "builder/core/mesh.h"
#include "builder/core/mesh_io.h"

namespace mm::test {

inline const std::string kIctDir = std::string(MM_SOURCE_ROOT) + "/../shared/data/ict-facekit/FaceXModel";

// The narrow face area (skin and lips; eyeballs, mouth socket and teeth come later), and everything up
// to the eyeballs: the lacrimal fluid, eye blend, occlusion and eyelash shells after them would hide the
// eyes from the scanner as no laser would see them.
constexpr int kNarrowFaceEnd = 6706;
constexpr int kKeepEnd = 24591;

// FaceXModel/<name>.obj.gz without the triangles of the shells (vertices are kept: same topology).
inline TriMesh LoadIct(const std::string& name) {
  const TriMesh full = ReadMesh(kIctDir + "/" + name + ".obj.gz");
  TriMesh mesh = full;
  mesh.triangles.clear();
  mesh.triangle_texcoords.clear();
  for (std::size_t f = 0; f < full.triangles.size(); ++f) {
    if (full.triangles[f].maxCoeff() < kKeepEnd) {
      mesh.triangles.push_back(full.triangles[f]);
      if (!full.triangle_texcoords.empty()) mesh.triangle_texcoords.push_back(full.triangle_texcoords[f]);
    }
  }
  return mesh;
}

}  // namespace mm::test
