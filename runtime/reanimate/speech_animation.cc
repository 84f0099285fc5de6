#include "runtime/reanimate/speech_animation.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "formats/error.h"
#include "formats/options.h"
#include "runtime/model/morphable_model.h"
#include "runtime/speech/phoneme_sets.h"

namespace mm {

std::vector<TimedViseme> TimedVisemes(const std::vector<VisemeKey>& keys) {
  std::vector<TimedViseme> visemes;
  visemes.reserve(keys.size());
  for (const VisemeKey& k : keys) visemes.push_back({k.key_ms, k.start_ms, k.end_ms, VisemeName(k.viseme)});
  return visemes;
}

void SpeechAnimationOptions::Check() const {
  const OptionChecker check("SpeechAnimationOptions");
  check.Require(std::isfinite(fps) && fps >= 1 && fps <= 120, "fps", fps, "must be in 1..120");
  check.Require(supersampling >= 1 && supersampling <= 16, "supersampling", supersampling, "must be in 1..16");
  check.Require(std::isfinite(lead_in_ms) && lead_in_ms > 0, "lead_in_ms", lead_in_ms, "must be finite and > 0");
  check.Require(std::isfinite(closure_hold_ms) && closure_hold_ms >= 0 && closure_hold_ms <= 500, "closure_hold_ms",
                closure_hold_ms, "must be in 0..500");
  check.Nested("trajectory", trajectory);
}

std::vector<MouthTarget> SpeechMouthTargets(const MorphableModel& model, const std::vector<TimedViseme>& visemes,
                                            const Eigen::VectorXf& rest_gamma, double duration_ms,
                                            const SpeechAnimationOptions& options) {
  options.Check();
  if (rest_gamma.size() != model.num_expression()) {
    throw OptionsError("SpeechMouthTargets: the rest pose has " + std::to_string(rest_gamma.size()) +
                       " expression coefficients, the model " + std::to_string(model.num_expression()));
  }
  if (!std::isfinite(duration_ms) || duration_ms <= 0) {
    throw OptionsError("SpeechMouthTargets: duration " + std::to_string(duration_ms) + " ms: must be > 0");
  }
  auto rest = [&](double t) {
    MouthTarget m;
    m.key_ms = m.start_ms = m.end_ms = t;
    m.label = "rest";
    m.gamma = rest_gamma;
    return m;
  };
  std::vector<MouthTarget> targets;
  std::vector<const TimedViseme*> spoken;
  for (const TimedViseme& v : visemes) {
    if (v.label != "sil") spoken.push_back(&v);
  }
  const double first = spoken.empty() ? duration_ms : spoken.front()->key_ms;
  const double last = spoken.empty() ? 0 : spoken.back()->key_ms;
  targets.push_back(rest(std::min(0.0, first - options.lead_in_ms)));
  if (first - options.lead_in_ms > 0) targets.push_back(rest(first - options.lead_in_ms));
  for (const TimedViseme& v : visemes) {
    MouthTarget m;
    m.key_ms = v.key_ms;
    m.start_ms = v.start_ms;
    m.end_ms = v.end_ms;
    m.label = v.label;
    // Pauses inside the sentence go to the rest pose; the silences before the first and after the last
    // viseme are the lead-in and lead-out targets.
    if (v.label == "sil") {
      if (v.key_ms <= first || v.key_ms >= last) continue;
      m.gamma = rest_gamma;
    } else {
      m.gamma = model.ExpressionCoefficients(v.label);
    }
    targets.push_back(m);
    if (v.label == "PP" && options.closure_hold_ms > 0) {
      // The closure held until the burst, or half-way to the next key when that comes sooner.
      const auto self = static_cast<std::size_t>(&v - visemes.data());
      double hold = v.key_ms + options.closure_hold_ms;
      if (self + 1 < visemes.size()) hold = std::min(hold, 0.5 * (v.key_ms + visemes[self + 1].key_ms));
      if (hold - v.key_ms >= options.trajectory.min_key_spacing_ms) {
        m.key_ms = hold;
        targets.push_back(std::move(m));
      }
    }
  }
  if (!spoken.empty()) targets.push_back(rest(std::min(last + options.lead_in_ms, std::max(last, duration_ms))));
  if (targets.back().key_ms < duration_ms) targets.push_back(rest(duration_ms));
  return targets;
}

int FrameCount(double duration_ms, double fps) {
  return std::max(1, static_cast<int>(std::ceil(duration_ms * fps / 1000.0 - 1e-9)));
}

std::vector<double> SubframeTimesMs(int frame, double fps, int supersampling) {
  std::vector<double> times(static_cast<std::size_t>(supersampling));
  for (int s = 0; s < supersampling; ++s) {
    times[static_cast<std::size_t>(s)] = 1000.0 * (frame + (s + 0.5) / supersampling) / fps;
  }
  return times;
}

int FrameAt(double time_ms, double fps) { return static_cast<int>(std::floor(time_ms * fps / 1000.0)); }

LipGauge::LipGauge(const MorphableModel& model) {
  const int left = model.ibug68_vertices()[48], right = model.ibug68_vertices()[54];
  if (left < 0 || right < 0) throw OptionsError("LipGauge: the model does not know the mouth corners (iBUG 48, 54)");
  const auto& segments = model.vertex_segments();
  auto lip_or_inside = [&](int i) {
    if (segments.empty()) return false;
    const auto s = segments[static_cast<std::size_t>(i)];
    return s == static_cast<std::uint8_t>(Segment::kLips) || s == static_cast<std::uint8_t>(Segment::kMouthInterior);
  };
  Coefficients config;
  config.expression = NeutralMouth(model);
  const Eigen::Matrix3Xf v = model.ComputeInstance(config).vertices;
  // The lip vertices near the midline at the front, in the closed neutral mouth: its corner line's middle,
  // and the lips' front (largest z there): the contact lies within 10 mm of it.
  const auto corner_frame = [&](const Eigen::Matrix3Xf& x, Eigen::Vector3f* middle, Eigen::Vector3f* across) {
    *middle = 0.5f * (x.col(left) + x.col(right));
    *across = (x.col(right) - x.col(left)).normalized();
  };
  Eigen::Vector3f middle, across;
  corner_frame(v, &middle, &across);
  float front = -std::numeric_limits<float>::infinity();
  for (int i = 0; i < model.num_vertices(); ++i) {
    if (lip_or_inside(i) && std::abs((v.col(i) - middle).dot(across)) <= 4.0f) front = std::max(front, v(2, i));
  }
  std::vector<int> selected;
  for (int i = 0; i < model.num_vertices(); ++i) {
    if (lip_or_inside(i) && std::abs((v.col(i) - middle).dot(across)) <= 4.0f && v(2, i) >= front - 10.0f) {
      selected.push_back(i);
    }
  }
  // Upper and lower are told apart where the mouth is widest open: with closed lips the two edges meet on
  // the corner line, and which lip a vertex there belongs to shows only when they part. The configuration
  // is the labelled example (or the neutral mouth) in which the selected vertices spread most in height;
  // a vertex is upper when it lies above that configuration's corner line (the model's y is up).
  Eigen::Matrix3Xf open = v;
  const auto spread = [&](const Eigen::Matrix3Xf& x) {
    float lo = std::numeric_limits<float>::infinity(), hi = -lo;
    for (int i : selected) {
      lo = std::min(lo, x(1, i));
      hi = std::max(hi, x(1, i));
    }
    return hi - lo;
  };
  float widest = spread(open);
  for (const std::string& label : model.ExpressionLabels()) {
    config.expression = model.ExpressionCoefficients(label);
    Eigen::Matrix3Xf x = model.ComputeInstance(config).vertices;
    if (const float s = spread(x); s > widest) {
      widest = s;
      open = std::move(x);
    }
  }
  corner_frame(open, &middle, &across);
  for (int i : selected) ((open.col(i) - middle).y() > 0 ? upper_ : lower_).push_back(i);
  if (upper_.empty() || lower_.empty()) throw OptionsError("LipGauge: the model has no lip vertices at the midline");
}

double LipGauge::GapMm(const Eigen::Matrix3Xf& vertices) const {
  float best = std::numeric_limits<float>::infinity();
  for (int u : upper_) {
    for (int l : lower_) best = std::min(best, (vertices.col(u) - vertices.col(l)).squaredNorm());
  }
  return std::sqrt(static_cast<double>(best));
}

}  // namespace mm
