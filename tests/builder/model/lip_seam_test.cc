// LipSeam (builder/model/lip_seam.h) on a mouth with known geometry: two straight lip edges g mm apart
// between two corners, and lip vertices above and below them at known distances.
#include "builder/model/lip_seam.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace mm {
namespace {

struct Mouth {
  Eigen::Matrix3Xf points;
  std::vector<int> loop;          // left corner, upper edge left to right, right corner, lower edge right to left
  std::vector<int> upper, lower;  // the edges' vertex ids
  std::vector<int> above_3mm;     // 3 mm above each upper edge vertex
  std::vector<int> far;           // 10 mm above and below: beyond the radius
  int left = -1, right = -1;
};

// Edges at y = +-gap/2 from x = -24 to 24 mm in 1 mm steps (the lower one shifted by `lower_offset_mm` in x,
// so its vertices sit between the upper ones), corners at (+-25, 0, 0).
Mouth MakeMouth(float gap_mm, float lower_offset_mm) {
  std::vector<Eigen::Vector3f> p;
  Mouth m;
  auto add = [&](float x, float y) {
    p.emplace_back(x, y, 0.0f);
    return static_cast<int>(p.size()) - 1;
  };
  m.left = add(-25, 0);
  m.loop.push_back(m.left);
  for (int i = -24; i <= 24; ++i) {
    m.upper.push_back(add(static_cast<float>(i), gap_mm / 2));
    m.loop.push_back(m.upper.back());
  }
  m.right = add(25, 0);
  m.loop.push_back(m.right);
  for (int i = 24; i >= -24; --i) {
    const float x = std::min(24.5f, static_cast<float>(i) + lower_offset_mm);
    m.lower.push_back(add(x, -gap_mm / 2));
    m.loop.push_back(m.lower.back());
  }
  for (int i = -24; i <= 24; ++i) {
    m.above_3mm.push_back(add(static_cast<float>(i), gap_mm / 2 + 3));
    m.far.push_back(add(static_cast<float>(i), gap_mm / 2 + 10));
    m.far.push_back(add(static_cast<float>(i), -gap_mm / 2 - 10));
  }
  m.points.resize(3, static_cast<Eigen::Index>(p.size()));
  for (size_t i = 0; i < p.size(); ++i) m.points.col(static_cast<Eigen::Index>(i)) = p[i];
  return m;
}

TEST(LipSeam, BringsTheEdgesTogetherAndTheLipsAroundThemAlong) {
  for (const float offset : {0.0f, 0.5f}) {
    const Mouth m = MakeMouth(4.0f, offset);
    const LipSeam seam(m.loop, m.points, {}, 6.0);
    Eigen::Matrix3Xf face = m.points;
    const double gap = seam.Close(&face);
    // Without the offset the edges are 4 mm apart everywhere. With it, the outermost vertices of one edge
    // face the other edge's last segment towards the corner, which is not straight: only |x| <= 23.5 mm
    // has an exact answer there.
    if (offset == 0.0f) {
      EXPECT_NEAR(gap, 4.0, 1e-4);
    }
    const auto exact = [&](int v) { return std::abs(m.points(0, v)) <= 23.5f + 1e-4f; };
    // Both edges on the middle line y = 0, not moved along it (mm).
    for (const std::vector<int>* edge : {&m.upper, &m.lower}) {
      for (int v : *edge) {
        if (offset != 0.0f && !exact(v)) continue;
        EXPECT_NEAR(face(1, v), 0.0f, 1e-4f) << "offset " << offset << ", vertex " << v;
        EXPECT_NEAR(face(0, v), m.points(0, v), 1e-5f);
        EXPECT_NEAR(face(2, v), 0.0f, 1e-6f);
      }
    }
    // The corners stay; 3 mm from the edge (half the radius) the smoothstep weight is 1/2 of the edge's
    // 2 mm shift; beyond the radius nothing moves.
    EXPECT_EQ(face.col(m.left), m.points.col(m.left));
    EXPECT_EQ(face.col(m.right), m.points.col(m.right));
    for (int v : m.above_3mm) {
      if (offset == 0.0f || exact(v)) {
        EXPECT_NEAR(face(1, v) - m.points(1, v), -1.0f, 1e-4f) << "vertex " << v;
      }
    }
    for (int v : m.far) EXPECT_EQ(face.col(v), m.points.col(v)) << "vertex " << v;
  }
}

TEST(LipSeam, ClosedLipsStayClosedAndAnEmptySeamChangesNothing) {
  const Mouth open = MakeMouth(4.0f, 0.0f);
  const LipSeam seam(open.loop, open.points, {}, 6.0);
  // A face whose lips already meet: nothing to close, nothing moves.
  Mouth closed = MakeMouth(0.0f, 0.0f);
  Eigen::Matrix3Xf face = closed.points;
  EXPECT_NEAR(seam.Close(&face), 0.0, 1e-6);
  EXPECT_LT((face - closed.points).cwiseAbs().maxCoeff(), 1e-6f);
  // Radius 0 or a loop of fewer than 4 vertices: an empty seam.
  for (const LipSeam& none : {LipSeam(open.loop, open.points, {}, 0.0),
                              LipSeam({open.left, open.upper[0], open.right}, open.points, {}, 6.0)}) {
    EXPECT_TRUE(none.empty());
    Eigen::Matrix3Xf same = open.points;
    EXPECT_EQ(none.Close(&same), 0.0);
    EXPECT_EQ(same, open.points);
  }
  // Vertices `keep` leaves out do not follow.
  std::vector<std::uint8_t> keep(static_cast<size_t>(open.points.cols()), 1);
  for (int v : open.above_3mm) keep[static_cast<size_t>(v)] = 0;
  const LipSeam kept(open.loop, open.points, keep, 6.0);
  Eigen::Matrix3Xf moved = open.points;
  kept.Close(&moved);
  for (int v : open.above_3mm) EXPECT_EQ(moved.col(v), open.points.col(v));
  EXPECT_EQ(kept.num_followers(), seam.num_followers() - static_cast<int>(open.above_3mm.size()));
}

}  // namespace
}  // namespace mm
