// The mouth trajectory of section 4.2 against its definition: keyframes reach each target exactly at its
// key with zero velocity (cosine-shaped acceleration and deceleration), dominance blending keeps lip
// closures closed, keys closer than the spacing merge, bad input is refused with one line.
#include "runtime/reanimate/mouth_trajectory.h"

#include <gtest/gtest.h>

#include "formats/error.h"

namespace mm {
namespace {

MouthTarget Target(double key_ms, const std::string& label, std::initializer_list<float> gamma) {
  MouthTarget t;
  t.key_ms = key_ms;
  t.start_ms = key_ms - 20;
  t.end_ms = key_ms + 20;
  t.label = label;
  t.gamma = Eigen::VectorXf(static_cast<Eigen::Index>(gamma.size()));
  int i = 0;
  for (float g : gamma) t.gamma[i++] = g;
  return t;
}

TEST(MouthTrajectoryTest, KeyframesReachEveryTargetAtItsKeyWithZeroVelocity) {
  const MouthTrajectory trajectory(
      {Target(300, "aa", {1, -2}), Target(0, "sil", {0, 0}), Target(450, "PP", {-1, 0.5f})});
  ASSERT_EQ(trajectory.targets().size(), 3u);
  EXPECT_EQ(trajectory.targets()[0].label, "sil");  // sorted by time
  for (const MouthTarget& t : trajectory.targets()) {
    EXPECT_LT((trajectory.At(t.key_ms) - t.gamma).norm(), 1e-6f) << t.label;
    // Velocity at the key: central difference over +-0.5 ms, against the mean slope of the segment.
    const Eigen::VectorXf slope = (trajectory.At(t.key_ms + 0.5) - trajectory.At(t.key_ms - 0.5)) / 1.0f;
    EXPECT_LT(slope.norm(), 1e-4f) << t.label;
  }
  // Half-way between two keys the cosine gives exactly the mean, with the largest velocity (pi/2 times the
  // mean slope).
  const Eigen::VectorXf mid = trajectory.At(150);
  EXPECT_NEAR(mid[0], 0.5f, 1e-6f);
  EXPECT_NEAR(mid[1], -1.0f, 1e-6f);
  const float speed = (trajectory.At(150.5)[0] - trajectory.At(149.5)[0]) / 1.0f;
  EXPECT_NEAR(speed, 3.14159265f / 2 * (1.0f / 300), 1e-5f);
  // Monotonic between keys, constant outside.
  float previous = -1;
  for (double t = 0; t <= 300; t += 5) {
    const float v = trajectory.At(t)[0];
    EXPECT_GE(v, previous - 1e-6f);
    previous = v;
  }
  EXPECT_EQ(trajectory.At(-100), trajectory.At(0));
  EXPECT_EQ(trajectory.At(1000), trajectory.At(450));
}

TEST(MouthTrajectoryTest, DominanceKeepsClosuresClosedAndBlendsVowels) {
  MouthTrajectoryOptions options;
  options.method = MouthInterpolation::kDominance;
  // A closure between two open vowels 80 ms either side (a fast "ama").
  const MouthTrajectory trajectory({Target(0, "aa", {1, 0}), Target(80, "PP", {-1, 0}), Target(160, "aa", {1, 0})},
                                   options);
  // At its key the closure is within 5 % of the vowel-to-closure distance of its own target.
  EXPECT_LT(std::abs(trajectory.At(80)[0] - (-1.0f)), 0.05f * 2);
  // A vowel alone with weak neighbours is coloured by them: it does not reach its target exactly...
  EXPECT_GT(std::abs(trajectory.At(0)[0] - 1.0f), 1e-3f);
  // ...but stays on its side.
  EXPECT_GT(trajectory.At(0)[0], 0.5f);
  // The blend is a convex combination: never beyond the targets.
  for (double t = -200; t <= 400; t += 7) {
    const float v = trajectory.At(t)[0];
    EXPECT_GE(v, -1.0f - 1e-6f);
    EXPECT_LE(v, 1.0f + 1e-6f);
  }
}

TEST(MouthTrajectoryTest, KeysCloserThanTheSpacingMergeIntoTheLater) {
  const MouthTrajectory trajectory({Target(100, "aa", {1}), Target(104, "PP", {-1}), Target(200, "sil", {0})});
  ASSERT_EQ(trajectory.targets().size(), 2u);
  EXPECT_EQ(trajectory.targets()[0].label, "PP");
}

TEST(MouthTrajectoryTest, BadInputIsRefusedWithOneLine) {
  EXPECT_THROW(MouthTrajectory({}), OptionsError);
  EXPECT_THROW(MouthTrajectory({Target(0, "aa", {1, 2}), Target(50, "PP", {1})}), OptionsError);
  EXPECT_THROW(MouthTrajectory({Target(std::nan(""), "aa", {1})}), OptionsError);
  MouthTrajectoryOptions options;
  options.closure.magnitude = 0;
  try {
    options.Check();
    FAIL() << "a zero dominance magnitude was accepted";
  } catch (const OptionsError& e) {
    EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("closure"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ParseMouthInterpolation("linear"), OptionsError);
  EXPECT_EQ(ParseMouthInterpolation("dominance"), MouthInterpolation::kDominance);
}

}  // namespace
}  // namespace mm
