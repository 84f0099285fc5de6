// A texture painted in UV space for the ICT-FaceKit face meshes (../shared/data/ict-facekit, test data
// only): the kit has shapes but no albedo, and the correspondence of seed paper section 2.3 matches colour
// as well as radius (eq. 4), so scans ingested from it need colour structure like the paper's subjects:
// lips red like lipstick, dark brows, marker spots on cheeks and forehead (section 2.1: the expression
// subject wore them), and some skin-tone variation. Everything is placed from the kit's 68 landmark
// vertices (iBUG order, README), so it follows the face in every identity and expression.
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "builder/core/mesh.h"

namespace mm {

struct IctTextureOptions {
  int size_px = 2048;  // side of the square image, pixels. Range 256..8192.
  // Skin-tone variation: relative brightness blotches (std. dev. of the multiplier) at two scales, large
  // (about a tenth of the UV square, like uneven complexion) and small (about 1/150 of it, a few mm on the
  // face, like freckles and pores). Range 0..0.5 each.
  double large_variation = 0.06;
  double small_variation = 0.04;
  unsigned variation_seed = 1;  // seed of the blotch pattern (any value)
  bool markers = true;          // white and black spots on cheeks and forehead
  void Check() const;           // throws OptionsError (formats/options.h)
};

// The vertex -> UV map of `mesh` (one UV per vertex, taken from the first face corner that uses it; 296 of
// the kit's 6706 narrow-face vertices lie on UV seams, none of the landmarks used here). (-1, -1) for
// vertices no face uses. Throws std::invalid_argument when the
// mesh has no texture coordinates.
std::vector<Eigen::Vector2f> VertexUv(const TriMesh& mesh);

// The texture (CV_8UC3, BGR, sRGB, as cv::imread gives it) for the ICT UV layout. Throws
// std::invalid_argument when the mesh has no texture coordinates or too few vertices for the landmarks,
// OptionsError for invalid options.
cv::Mat PaintIctTexture(const TriMesh& mesh, const IctTextureOptions& options = {});

}  // namespace mm
