// Closed lips (beyond the paper; ModelBuildOptions::lip_seam_radius_mm). The expression reference is
// lightly parted, so the face mesh has a hole at the mouth whose boundary, the inner lip edge, is two
// chains between the mouth corners. On a scan with closed lips the correspondence leaves the chains a few
// millimetres apart (the optical flow does not shrink the vanished opening to a line); LipSeam brings
// them together: every edge vertex halfway to the other chain at its lateral position, and the lips
// around it along with a weight that falls smoothly from 1 at the edge to 0 at the radius.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace mm {

class LipSeam {
 public:
  LipSeam() = default;
  // `loop`: the vertices of the inner lip edge in loop order (ids into `reference`, at least 4; fewer, or
  // radius_mm <= 0, gives an empty seam that changes nothing). The mouth corners are the loop's vertices
  // of smallest and largest x (lateral, mm); the vertices `keep` marks (all when empty) within radius_mm
  // of the loop in `reference` follow it.
  LipSeam(const std::vector<int>& loop, const Eigen::Matrix3Xf& reference, const std::vector<std::uint8_t>& keep,
          double radius_mm);

  bool empty() const { return loop_.empty(); }
  int num_followers() const { return static_cast<int>(near_vertex_.size()); }

  // Brings the chains together in `face` (same vertex order as the reference). Returns the mean distance
  // between the chains before (mm).
  double Close(Eigen::Matrix3Xf* face) const;

 private:
  // The position of chain `c` at lateral position x (linear between its vertices, clamped at its ends).
  Eigen::Vector3f ChainAt(const Eigen::Matrix3Xf& face, int c, float x) const;

  std::vector<int> loop_;                     // vertex ids of the lip loop, in loop order
  std::vector<float> loop_x_;                 // their lateral position in the reference (mm)
  std::vector<int> chain_of_;                 // per loop index: 0 or 1 (the corners: -1)
  std::vector<std::vector<int>> chains_{2};   // loop indices of each chain, by loop_x_, corners included
  std::vector<int> near_vertex_, near_loop_;  // vertex ids within the radius, their nearest loop index
  std::vector<float> near_weight_;            // 1 at the loop .. 0 at the radius (smoothstep)
};

}  // namespace mm
