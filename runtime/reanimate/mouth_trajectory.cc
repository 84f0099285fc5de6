#include "runtime/reanimate/mouth_trajectory.h"

#include <algorithm>
#include <cmath>

#include "formats/error.h"
#include "formats/options.h"
#include "runtime/model/morphable_model.h"

namespace mm {
namespace {

constexpr double kPi = 3.14159265358979323846;

void CheckClass(const OptionChecker& check, const char* field, const DominanceClass& c) {
  const bool ok = std::isfinite(c.magnitude) && c.magnitude > 0 && std::isfinite(c.anticipation_per_ms) &&
                  c.anticipation_per_ms > 0 && std::isfinite(c.carryover_per_ms) && c.carryover_per_ms > 0;
  check.Require(ok, field, c.magnitude, "magnitude, anticipation_per_ms and carryover_per_ms must be finite and > 0");
}

bool IsClosure(const std::string& label) { return label == "PP" || label == "FF"; }
bool IsConsonant(const std::string& label) {
  return label == "TH" || label == "DD" || label == "kk" || label == "CH" || label == "SS" || label == "nn" ||
         label == "RR";
}
bool IsRest(const std::string& label) { return label == "sil" || label == "rest" || label == "closed"; }

}  // namespace

const char* MouthInterpolationName(MouthInterpolation method) {
  return method == MouthInterpolation::kKeyframes ? "keyframes" : "dominance";
}

MouthInterpolation ParseMouthInterpolation(const std::string& name) {
  if (name == "keyframes") return MouthInterpolation::kKeyframes;
  if (name == "dominance" || name == "coarticulation") return MouthInterpolation::kDominance;
  throw OptionsError("interpolation \"" + name + "\": must be keyframes or dominance");
}

void MouthTrajectoryOptions::Check() const {
  const OptionChecker check("MouthTrajectoryOptions");
  check.Require(std::isfinite(min_key_spacing_ms) && min_key_spacing_ms >= 0, "min_key_spacing_ms", min_key_spacing_ms,
                "must be finite and >= 0");
  check.Require(std::isfinite(dominance_exponent) && dominance_exponent >= 0.5 && dominance_exponent <= 4,
                "dominance_exponent", dominance_exponent, "must be in 0.5..4");
  CheckClass(check, "closure", closure);
  CheckClass(check, "consonant", consonant);
  CheckClass(check, "vowel", vowel);
  CheckClass(check, "rest", rest);
}

MouthTrajectory::MouthTrajectory(std::vector<MouthTarget> targets, const MouthTrajectoryOptions& options)
    : options_(options) {
  options_.Check();
  if (targets.empty()) throw OptionsError("MouthTrajectory: no mouth targets (nothing to animate)");
  const Eigen::Index size = targets.front().gamma.size();
  for (const MouthTarget& t : targets) {
    if (t.gamma.size() != size) {
      throw OptionsError("MouthTrajectory: target \"" + t.label + "\" has " + std::to_string(t.gamma.size()) +
                         " expression coefficients, the first has " + std::to_string(size));
    }
    if (!std::isfinite(t.key_ms) || !std::isfinite(t.start_ms) || !std::isfinite(t.end_ms) || !t.gamma.allFinite()) {
      throw OptionsError("MouthTrajectory: target \"" + t.label + "\" has a non-finite time or coefficient");
    }
  }
  std::stable_sort(targets.begin(), targets.end(),
                   [](const MouthTarget& a, const MouthTarget& b) { return a.key_ms < b.key_ms; });
  // Merge keys closer than the spacing into the later one: its target wins (a stop's closure that the lead
  // moved onto the previous phoneme's key, say).
  for (MouthTarget& t : targets) {
    if (!targets_.empty() && t.key_ms - targets_.back().key_ms < options_.min_key_spacing_ms) {
      targets_.back() = std::move(t);
    } else {
      targets_.push_back(std::move(t));
    }
  }
}

const DominanceClass& MouthTrajectory::ClassOf(const std::string& label) const {
  if (IsClosure(label)) return options_.closure;
  if (IsConsonant(label)) return options_.consonant;
  if (IsRest(label)) return options_.rest;
  return options_.vowel;
}

Eigen::VectorXf MouthTrajectory::At(double time_ms) const {
  Eigen::VectorXf gamma;
  At(time_ms, &gamma);
  return gamma;
}

void MouthTrajectory::At(double time_ms, Eigen::VectorXf* gamma) const {
  const auto n = static_cast<std::ptrdiff_t>(targets_.size());
  if (options_.method == MouthInterpolation::kKeyframes || n == 1) {
    if (time_ms <= targets_.front().key_ms) {
      *gamma = targets_.front().gamma;
      return;
    }
    if (time_ms >= targets_.back().key_ms) {
      *gamma = targets_.back().gamma;
      return;
    }
    const auto next = std::upper_bound(targets_.begin(), targets_.end(), time_ms,
                                       [](double t, const MouthTarget& k) { return t < k.key_ms; });
    const MouthTarget& b = *next;
    const MouthTarget& a = *(next - 1);
    const double s = (time_ms - a.key_ms) / (b.key_ms - a.key_ms);
    const auto w = static_cast<float>(0.5 * (1.0 - std::cos(kPi * s)));
    *gamma = a.gamma + w * (b.gamma - a.gamma);
    return;
  }
  // Dominance blend; the sum is over the keys whose dominance is not negligible (exp(-30) < 1e-13).
  gamma->setZero(targets_.front().gamma.size());
  double total = 0;
  for (const MouthTarget& k : targets_) {
    const DominanceClass& c = ClassOf(k.label);
    const double dt = time_ms - k.key_ms;
    const double theta = dt < 0 ? c.anticipation_per_ms : c.carryover_per_ms;
    const double exponent = theta * std::pow(std::abs(dt), options_.dominance_exponent);
    if (exponent > 30) continue;
    const double d = c.magnitude * std::exp(-exponent);
    *gamma += static_cast<float>(d) * k.gamma;
    total += d;
  }
  if (total <= 0) {
    // Far from every key (a long pause with no rest targets): the nearest key.
    const auto nearest =
        std::min_element(targets_.begin(), targets_.end(), [&](const MouthTarget& a, const MouthTarget& b) {
          return std::abs(a.key_ms - time_ms) < std::abs(b.key_ms - time_ms);
        });
    *gamma = nearest->gamma;
    return;
  }
  *gamma /= static_cast<float>(total);
}

std::vector<Eigen::VectorXf> MouthTrajectory::Mouths() const {
  std::vector<Eigen::VectorXf> mouths;
  mouths.reserve(targets_.size());
  for (const MouthTarget& t : targets_) mouths.push_back(t.gamma);
  return mouths;
}

Eigen::VectorXf NeutralMouth(const MorphableModel& model) {
  const std::vector<std::string> labels = model.ExpressionLabels();
  for (const char* name : {"closed", "sil"}) {
    if (std::find(labels.begin(), labels.end(), name) != labels.end()) return model.ExpressionCoefficients(name);
  }
  return Eigen::VectorXf::Zero(model.num_expression());
}

Eigen::VectorXf ExpressionMouth(const MorphableModel& model, const std::string& label, double amount) {
  if (!std::isfinite(amount)) throw OptionsError("amount " + std::to_string(amount) + ": must be finite");
  const Eigen::VectorXf neutral = NeutralMouth(model);
  const Eigen::VectorXf& example = model.ExpressionCoefficients(label);
  return neutral + static_cast<float>(amount) * (example - neutral);
}

}  // namespace mm
