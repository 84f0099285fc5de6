// The reference surface of seed paper section 2.2: a mesh on the reference scan's (h, phi) grid, one
// vertex per `step` pixels where the scan has data; every vertex keeps its (row, col) position so that the
// flow (section 2.3) maps it onto any other scan, giving that scan's shape and texture vectors S_i, T_i
// (eqs. 2 and 3).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "builder/correspondence/optical_flow.h"
#include "formats/scan.h"

namespace mm {

struct ReferenceMeshOptions {
  int step_px = 2;  // grid spacing in scan pixels (1 = every pixel). Range >= 1.
  // Scan rows used, [row_begin, row_end) in pixels; row_end = -1: to the last row. Range: row_begin >= 0,
  // row_end -1 or > row_begin.
  int row_begin = 0, row_end = -1;
  void Check() const;  // throws OptionsError "ReferenceMeshOptions.field = value: rule"
};

struct ReferenceMesh {
  Eigen::Matrix2Xf pixel;                    // 2 by #N: (row, col) of each vertex on the reference scan
  Eigen::Matrix3Xi triangles;                // 3 by #T, counter-clockwise seen from outside
  std::vector<std::vector<int>> neighbours;  // #N lists (mesh edges)
  int step_px = 1;                           // grid spacing of the vertices (ReferenceMeshOptions::step_px)
  int num_vertices() const { return static_cast<int>(pixel.cols()); }
};

// Vertices on valid pixels of `reference`; a grid cell becomes two triangles when its 4 corners exist.
ReferenceMesh MakeReferenceMesh(const CylindricalScan& reference, const ReferenceMeshOptions& options = {});

// Shape and texture vectors of `scan` in the reference's vertex order (eqs. 2, 3): vertex k at reference
// pixel p_k sees scan position p_k + flow(p_k). Vertices whose position has no data are filled from their
// neighbours (their displacement from `fill_base` is the average of the neighbours', iterated), and
// flagged in `measured`. `fill_base` (#3N) is usually the reference's own shape; empty = no base (zeros).
struct FaceVectors {
  Eigen::VectorXf shape_mm;            // #3N x,y,z
  Eigen::VectorXf color;               // #3N r,g,b
  std::vector<std::uint8_t> measured;  // #N 1 = sampled from the scan, 0 = filled in
  Eigen::Matrix2Xf scan_pixel;         // 2 by #N: (row, col) on the scan each vertex maps to (bilinear flow)
  double measured_fraction = 0;
};
FaceVectors SampleFaceVectors(const ReferenceMesh& mesh, const CylindricalScan& scan, const ScanFlow& flow,
                              const FaceVectors* fill_base = nullptr);
// The same for vertices at other positions `pixel` (2 by #N) of the flow's source image, with the mesh's
// neighbourhoods for the filling (bootstrapping: the vertices where the approximation shows them).
FaceVectors SampleFaceVectorsAt(const Eigen::Matrix2Xf& pixel, const std::vector<std::vector<int>>& neighbours,
                                const CylindricalScan& scan, const ScanFlow& flow,
                                const FaceVectors* fill_base = nullptr);

// The identity flow (zero displacement): the reference's own vectors.
ScanFlow ZeroFlow(int height, int width);

}  // namespace mm
