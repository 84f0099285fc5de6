#include "tests/runtime/track/truth/track_errors.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <numeric>
#include <sstream>

#include "formats/error.h"
#include "formats/options.h"
#include "formats/units.h"
#include "runtime/fit/fit_terms.h"
#include "runtime/render/camera.h"

namespace mm::track_truth {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double Mean(const std::vector<double>& v) {
  return v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
}

}  // namespace

void TrackErrorOptions::Check() const {
  const OptionChecker check("TrackErrorOptions");
  check.Require(recovered_deg > 0, "recovered_deg", recovered_deg, "must be > 0");
  check.Require(recovered_mm > 0, "recovered_mm", recovered_mm, "must be > 0");
  check.Require(hold_frames >= 1, "hold_frames", hold_frames, "must be >= 1");
  check.Require(drift_frames >= 1, "drift_frames", drift_frames, "must be >= 1");
  check.Require(gamma_components >= 1, "gamma_components", gamma_components, "must be >= 1");
}

double Pearson(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size() || a.size() < 2) return 0;
  const double ma = Mean(a), mb = Mean(b);
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  // Constant series (up to rounding) correlate with nothing.
  if (saa <= 1e-24 * a.size() || sbb <= 1e-24 * b.size()) return 0;
  return sab / std::sqrt(saa * sbb);
}

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  const auto rank = static_cast<std::size_t>(std::ceil(p / 100.0 * static_cast<double>(values.size())));
  return values[std::clamp<std::size_t>(rank, 1, values.size()) - 1];
}

Eigen::Vector3d FaceCentre(const MorphableModel& model, const ClipTruth& truth) {
  Coefficients c = truth.identity;
  c.expression = truth.rest_gamma;
  model.CheckCoefficients(c);
  const Eigen::Matrix3Xf v = model.ComputeInstance(c).vertices;
  std::vector<std::uint8_t> region = FaceRegion(model);
  if (region.empty()) region.assign(static_cast<std::size_t>(model.num_vertices()), 1);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int n = 0;
  for (int i = 0; i < model.num_vertices(); ++i) {
    if (region[static_cast<std::size_t>(i)]) sum += v.col(i).cast<double>(), ++n;
  }
  return sum / n;
}

std::vector<TrackFrame> TrueTrack(const ClipTruth& truth) {
  std::vector<TrackFrame> track;
  for (const ClipFrameTruth& f : truth.frames) {
    TrackFrame t;
    t.status = f.kind == FrameKind::kFace
                   ? TrackStatus::kOk
                   : (f.kind == FrameKind::kBlack ? TrackStatus::kLost : TrackStatus::kReinitialized);
    t.note = f.kind == FrameKind::kFace ? "" : FrameKindName(f.kind);
    t.rotation_rad = f.render.rotation_rad;
    t.translation_mm = f.render.translation_mm;
    t.expression = f.gamma.cast<double>();
    track.push_back(std::move(t));
  }
  return track;
}

TrackErrors EvaluateTrack(const MorphableModel& model, const ClipTruth& truth, const std::vector<TrackFrame>& estimates,
                          const TrackErrorOptions& options) {
  options.Check();
  const int n = truth.num_frames();
  if (static_cast<int>(estimates.size()) != n) {
    throw OptionsError("EvaluateTrack: " + std::to_string(estimates.size()) + " estimates for a clip of " +
                       std::to_string(n) + " frames");
  }
  const Eigen::Vector3d centre = FaceCentre(model, truth);
  TrackErrors e;
  e.rotation_deg.assign(static_cast<std::size_t>(n), kNaN);
  e.position_mm = e.lateral_mm = e.depth_mm = e.rotation_deg;
  std::vector<double> rot, pos, lat, dep;
  const int k = options.gamma_components;
  std::vector<std::vector<double>> gamma_est(static_cast<std::size_t>(k)), gamma_true(static_cast<std::size_t>(k));
  for (int f = 0; f < n; ++f) {
    const TrackFrame& est = estimates[static_cast<std::size_t>(f)];
    e.estimates_ok += est.status == TrackStatus::kOk;
    e.estimates_reinitialized += est.status == TrackStatus::kReinitialized;
    e.estimates_lost += est.status == TrackStatus::kLost;
    const ClipFrameTruth& t = truth.frames[static_cast<std::size_t>(f)];
    if (t.kind != FrameKind::kFace) continue;
    const Eigen::Matrix3d r_true = RotationFromAngles<double>(t.render.rotation_rad);
    const Eigen::Matrix3d r_est = RotationFromAngles<double>(est.rotation_rad);
    const double angle = RadiansToDegrees(Eigen::AngleAxisd(r_est * r_true.transpose()).angle());
    const Eigen::Vector3d d = (r_est * centre + est.translation_mm) - (r_true * centre + t.render.translation_mm);
    const auto i = static_cast<std::size_t>(f);
    e.rotation_deg[i] = angle;
    e.position_mm[i] = d.norm();
    e.lateral_mm[i] = d.head<2>().norm();
    e.depth_mm[i] = std::abs(d.z());
    rot.push_back(angle);
    pos.push_back(d.norm());
    lat.push_back(e.lateral_mm[i]);
    dep.push_back(e.depth_mm[i]);
    for (int c = 0; c < k; ++c) {
      gamma_true[static_cast<std::size_t>(c)].push_back(c < t.gamma.size() ? t.gamma[c] : 0.0);
      gamma_est[static_cast<std::size_t>(c)].push_back(c < est.expression.size() ? est.expression[c] : 0.0);
    }
  }
  e.face_frames = static_cast<int>(rot.size());
  e.rotation_p90_deg = Percentile(rot, 90);
  e.position_p90_mm = Percentile(pos, 90);
  e.lateral_p90_mm = Percentile(lat, 90);
  e.depth_p90_mm = Percentile(dep, 90);
  e.rotation_max_deg = rot.empty() ? 0 : *std::max_element(rot.begin(), rot.end());
  e.position_max_mm = pos.empty() ? 0 : *std::max_element(pos.begin(), pos.end());
  const auto m = std::min<std::size_t>(static_cast<std::size_t>(options.drift_frames), rot.size());
  auto head = [&](const std::vector<double>& v) { return Mean(std::vector<double>(v.begin(), v.begin() + m)); };
  auto tail = [&](const std::vector<double>& v) { return Mean(std::vector<double>(v.end() - m, v.end())); };
  e.rotation_first_deg = head(rot);
  e.rotation_last_deg = tail(rot);
  e.position_first_mm = head(pos);
  e.position_last_mm = tail(pos);
  for (int c = 0; c < k; ++c) {
    e.gamma_r.push_back(Pearson(gamma_est[static_cast<std::size_t>(c)], gamma_true[static_cast<std::size_t>(c)]));
  }

  std::vector<Recovery> ranges;
  if (truth.options.black.count > 0) ranges.push_back({FrameKind::kBlack, truth.options.black, -1, 0});
  if (truth.options.cut.count > 0) ranges.push_back({FrameKind::kCut, truth.options.cut, -1, 0});
  std::sort(ranges.begin(), ranges.end(),
            [](const Recovery& a, const Recovery& b) { return a.range.first < b.range.first; });
  auto within = [&](int f) {
    const auto i = static_cast<std::size_t>(f);
    return truth.frames[i].kind == FrameKind::kFace && e.rotation_deg[i] <= options.recovered_deg &&
           e.lateral_mm[i] <= options.recovered_mm;
  };
  for (Recovery& r : ranges) {
    for (int f = r.range.first; f < r.range.end(); ++f) {
      r.flagged_frames += estimates[static_cast<std::size_t>(f)].status != TrackStatus::kOk;
    }
    for (int start = r.range.end(); start < n && r.recovery_frames < 0; ++start) {
      bool held = true;
      for (int f = start; f < std::min(n, start + options.hold_frames) && held; ++f) held = within(f);
      if (held) r.recovery_frames = start - r.range.end();
    }
  }
  e.recoveries = ranges;
  return e;
}

std::string TrackErrors::Summary() const {
  std::ostringstream s;
  s << std::fixed << std::setprecision(2) << face_frames << " face frames: rotation p90 " << rotation_p90_deg
    << " deg (max " << rotation_max_deg << "), position p90 " << position_p90_mm << " mm (max " << position_max_mm
    << "; lateral p90 " << lateral_p90_mm << ", depth p90 " << depth_p90_mm << "); drift: rotation "
    << rotation_first_deg << " -> " << rotation_last_deg << " deg, position " << position_first_mm << " -> "
    << position_last_mm << " mm; gamma r";
  s << std::setprecision(3);
  for (double r : gamma_r) s << " " << r;
  s << "; estimates ok " << estimates_ok << ", reinitialized " << estimates_reinitialized << ", lost "
    << estimates_lost;
  for (const Recovery& r : recoveries) {
    s << "; " << FrameKindName(r.kind) << " " << r.range.first << "+" << r.range.count << ": recovered after "
      << r.recovery_frames << " frames, " << r.flagged_frames << "/" << r.range.count << " flagged";
  }
  return s.str();
}

}  // namespace mm::track_truth
