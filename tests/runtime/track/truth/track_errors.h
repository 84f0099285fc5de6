// Error measures of a track against a synthetic clip's truth (issue 16's checks): per frame the rotation
// error and the face centre's position error (lateral and depth apart), their worst decile, drift (the
// first against the last frames), the correlation of the mouth coefficients with the truth, and recovery
// after black frames and cuts.
#pragma once

#include <string>
#include <vector>

#include "formats/track_file.h"
#include "runtime/model/morphable_model.h"
#include "tests/runtime/track/truth/synthetic_clip.h"

namespace mm::track_truth {

struct TrackErrorOptions {
  // After a black or cut interval the track counts as recovered at the first frame from which
  // `hold_frames` (>= 1) consecutive face frames are within both bounds (degrees, mm; > 0): the rotation
  // error and the lateral (x, y) position error. Not the depth: a monocular fit's focal length sets the
  // depth's scale for the whole clip (a constant offset, measured apart), which says nothing about
  // whether the tracker found the face again.
  double recovered_deg = 2, recovered_mm = 5;
  int hold_frames = 3;
  int drift_frames = 30;     // the first and the last this many face frames (>= 1)
  int gamma_components = 4;  // Pearson r of gamma_0 .. gamma_{n-1} (>= 1)
  void Check() const;        // throws OptionsError "TrackErrorOptions.FIELD = VALUE: RULE"
};

// Recovery after one interruption (the clip's black or cut range).
struct Recovery {
  FrameKind kind = FrameKind::kBlack;
  FrameRange range;
  // Frames after the range's end until the track is recovered (0 = at once); -1 when it never is (or no
  // frames follow).
  int recovery_frames = -1;
  int flagged_frames = 0;  // frames inside the range whose estimate's status is not kOk
  bool all_flagged() const { return flagged_frames == range.count; }
};

struct TrackErrors {
  // Per frame (#frames); NaN where the truth shows no face of the person (black and cut frames).
  // rotation_deg: angle of R_est R_true^T. position_mm: distance between the camera-frame positions of the
  // true face centre (ClipTruth::face_centre_mm, the true identity's face-region mean) under the estimated
  // and the true pose; lateral_mm its x, y part, depth_mm |z| (a monocular fit's depth is uncertain with
  // its focal length).
  std::vector<double> rotation_deg, position_mm, lateral_mm, depth_mm;
  int face_frames = 0;
  // Over the face frames: 90th percentile (nearest rank: the worst decile starts there) and the largest.
  double rotation_p90_deg = 0, position_p90_mm = 0, lateral_p90_mm = 0, depth_p90_mm = 0;
  double rotation_max_deg = 0, position_max_mm = 0;
  // Drift: means over the first and the last drift_frames face frames.
  double rotation_first_deg = 0, rotation_last_deg = 0, position_first_mm = 0, position_last_mm = 0;
  // Pearson r between estimated and true gamma_k over the face frames, k < gamma_components (0 when either
  // is constant; components the estimate lacks count as 0).
  std::vector<double> gamma_r;
  std::vector<Recovery> recoveries;  // in the order of the clip
  int estimates_ok = 0, estimates_reinitialized = 0, estimates_lost = 0;

  std::string Summary() const;  // one line with every figure
};

// Throws OptionsError when `estimates` does not have one entry per frame of the truth, or the truth does
// not fit the model.
TrackErrors EvaluateTrack(const MorphableModel& model, const ClipTruth& truth, const std::vector<TrackFrame>& estimates,
                          const TrackErrorOptions& options = TrackErrorOptions());

// The truth as a track: every frame's true pose and gamma; status kOk on face frames, kLost on black ones
// and kReinitialized on cut ones (the pose there is the person's, whom the frame does not show).
std::vector<TrackFrame> TrueTrack(const ClipTruth& truth);

// The true face centre (ClipTruth::face_centre_mm) from the model and the truth's identity.
Eigen::Vector3d FaceCentre(const MorphableModel& model, const ClipTruth& truth);

// Pearson correlation of two equally long series; 0 when either is constant or shorter than 2.
double Pearson(const std::vector<double>& a, const std::vector<double>& b);

// Nearest-rank percentile (0 < p <= 100) of the values; 0 when empty.
double Percentile(std::vector<double> values, double p);

}  // namespace mm::track_truth
