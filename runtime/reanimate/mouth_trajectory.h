// A trajectory of mouth configurations gamma(t) from timed mouth targets (seed paper section 4.2): "keyframe
// interpolation with cosine-shaped acceleration and deceleration", plus, beyond the paper, coarticulation
// with dominance functions (Cohen and Massaro 1993), selectable.
//
// The targets are the model's labelled expression examples (the viseme scans of section 2.1, stored by
// label in the model) or any gamma; their times come from the speech stage (phoneme times mapped to
// visemes). Times are milliseconds from the start of the utterance's audio.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace mm {

class MorphableModel;

// One target of the trajectory: the mouth configuration `gamma` is reached at key_ms. start_ms..end_ms is
// the segment (phoneme) it belongs to; the dominance functions use its length.
struct MouthTarget {
  double key_ms = 0;
  double start_ms = 0;
  double end_ms = 0;
  std::string label;      // viseme or expression label (for reports and dominance classes), "rest" for the rest pose
  Eigen::VectorXf gamma;  // #K_expression
};

enum class MouthInterpolation {
  // The paper: between consecutive keys, g(t) = g_k + (g_{k+1} - g_k) (1 - cos(pi s)) / 2 with
  // s = (t - t_k) / (t_{k+1} - t_k): every target is reached exactly at its key, with zero velocity
  // there (cosine-shaped acceleration and deceleration).
  kKeyframes,
  // Cohen-Massaro coarticulation: g(t) = sum_k D_k(t) g_k / sum_k D_k(t) with dominance
  // D_k(t) = a_k exp(-theta_k |t - t_k|^c); theta is smaller before the key (anticipation) than after.
  // Lip closures (PP) and the labiodentals (FF) dominate strongly and briefly, so they still close;
  // vowels dominate weakly and widely, so neighbouring consonants colour them.
  kDominance,
};
const char* MouthInterpolationName(MouthInterpolation method);        // "keyframes", "dominance"
MouthInterpolation ParseMouthInterpolation(const std::string& name);  // throws OptionsError

struct DominanceClass {
  double magnitude = 1;            // a_k, > 0
  double anticipation_per_ms = 0;  // theta before the key, 1/ms^c, > 0
  double carryover_per_ms = 0;     // theta after the key, 1/ms^c, > 0
};

struct MouthTrajectoryOptions {
  MouthInterpolation method = MouthInterpolation::kKeyframes;
  // Keys closer than this are merged into the later one (a key pair 0 ms apart has no interpolation).
  double min_key_spacing_ms = 10;
  // Dominance exponent c and the classes (see MouthInterpolation::kDominance). Defaults: closures
  // a = 60, narrow (theta 0.07 / 0.08 per ms); other consonants a = 1, narrower than vowels; vowels a = 1, wide; rest a
  // = 0.8.
  double dominance_exponent = 1.0;
  DominanceClass closure{60.0, 0.07, 0.08};     // PP, FF
  DominanceClass consonant{1.0, 0.035, 0.045};  // TH DD kk CH SS nn RR
  DominanceClass vowel{1.0, 0.018, 0.022};      // aa E ih oh ou and other labels
  DominanceClass rest{0.8, 0.02, 0.02};         // sil, rest
  void Check() const;
};

class MouthTrajectory {
 public:
  // `targets` in any order (sorted by key_ms here); at least one; all gammas of one size. Throws
  // OptionsError for invalid options, an empty list, mismatched sizes or non-finite values.
  MouthTrajectory(std::vector<MouthTarget> targets, const MouthTrajectoryOptions& options = MouthTrajectoryOptions());

  // gamma at time t (ms); before the first key the first target, after the last the last.
  Eigen::VectorXf At(double time_ms) const;
  void At(double time_ms, Eigen::VectorXf* gamma) const;

  const std::vector<MouthTarget>& targets() const { return targets_; }  // sorted, merged
  // The targets' gammas: every mouth of the trajectory is a convex combination of them (for
  // StillReanimator::SetMotionRange).
  std::vector<Eigen::VectorXf> Mouths() const;
  double begin_ms() const { return targets_.front().key_ms; }
  double end_ms() const { return targets_.back().key_ms; }

 private:
  const DominanceClass& ClassOf(const std::string& label) const;
  std::vector<MouthTarget> targets_;
  MouthTrajectoryOptions options_;
};

// The model's closed, neutral mouth: its expression example "closed" (or "sil") when it has one, else
// gamma = 0. Our models centre the expression PCA on the mean of the expression scans, so gamma = 0 is a
// half-open mean mouth there; Basel files centre on their neutral face.
Eigen::VectorXf NeutralMouth(const MorphableModel& model);

// The gamma of a labelled example (throws OptionsError naming the label and the model's labels) blended
// from the neutral mouth: neutral + amount (example - neutral).
Eigen::VectorXf ExpressionMouth(const MorphableModel& model, const std::string& label, double amount = 1.0);

}  // namespace mm
