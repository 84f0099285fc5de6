// A face through a video (seed paper section 4, steps 1 and 2): the person reconstructed from one to three
// key frames by the multi-image fit of section 3.1 (shape and texture from all of them, section 4's
// Figure 9), then every frame tracked (section 4.1, runtime/track/frame_tracker.h) from the previous one.
//
// Beyond the paper: a frame whose fit is lost (its image cost jumps above lost_cost_factor times the
// median of the recent frames, the face leaves the image, or the picture changes at a cut) is
// re-initialised from automatic feature points instead of drifting, and says so in its status; a frame
// where that fails too is recorded as lost (the last good pose kept), never fatal.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "formats/track_file.h"
#include "runtime/fit/fit_options.h"
#include "runtime/fit/fitter.h"
#include "runtime/landmarks/landmark_detector.h"
#include "runtime/model/morphable_model.h"
#include "runtime/texture/texture_extraction.h"
#include "runtime/track/frame_tracker.h"

namespace mm {

struct VideoTrackOptions {
  // Mouth components tracked per frame (the first ones of gamma; the paper: the 4 most relevant).
  int num_tracked_expression = 4;
  // Key frames: given (0-based, with their feature points or empty for automatic ones), or chosen
  // automatically among key_frame_candidates evenly spaced frames: the most frontal face found, plus the
  // most turned to either side when it is turned by more than key_min_yaw_difference_deg from it (so one
  // to max_key_frames frames).
  std::vector<int> key_frames;
  std::vector<std::vector<FitFeaturePoint>> key_frame_points;  // per given key frame; empty: dlib's
  int max_key_frames = 3;                                      // 1..3
  int key_frame_candidates = 24;
  double key_min_yaw_difference_deg = 15;
  // The reconstruction (section 3.1): KeyFrameFitOptions.
  FitOptions fit = KeyFrameFitOptions();
  TextureOptions texture;
  FrameTrackerOptions tracker;
  LandmarkDetectorOptions landmarks;  // automatic feature points (key frames, re-initialisation)
  // False: no automatic feature points after the key frames (no dlib: no re-initialisation, no drift
  // check); a lost frame stays lost and the next starts from the last good one.
  bool reinitialize = true;
  // Lost frames.
  double lost_cost_factor = 3.0;  // image cost above this times the median of recent good frames
  // ... of at least this median (a mean squared colour difference per sample, colours 0..1): on clean
  // footage the cost is so small that an opening mouth (teeth and lips the key frames did not show)
  // multiplies it without the fit being lost.
  double lost_cost_floor = 0.002;
  double lost_visible_fraction = 0.4;      // visible face pixels below this fraction of the recent median
  int min_visible_face_pixels = 150;       // at full resolution
  double cut_histogram_correlation = 0.7;  // grey histograms of consecutive frames correlate less: a cut
  int history_frames = 25;                 // recent good frames for the medians
  // Fast mouths (beyond the paper: a viseme can swing the mouth from closed to open within two frames at
  // 25 fps, too far for the minimisation to follow from the previous frame): when a frame's image cost
  // exceeds mouth_retry_factor times the recent median, the frame is also tracked from up to
  // mouth_candidates of the model's example mouths (the most different ones), each first judged by one
  // coarse iteration, and the lowest cost wins. 0 candidates = never.
  double mouth_retry_factor = 1.5;
  int mouth_candidates = 6;
  // Drift (beyond the paper: E_I compares only the pixels the face covers, so a face that turns away
  // from the image's face can lower it): every verify_every_frames frames, and whenever the visible face
  // shrinks below verify_visible_fraction of the recent median, dlib's points are compared with the
  // tracked face's; a mean distance above drift_eye_fraction of the eye distance re-initialises the frame
  // from them. 0 = never.
  int verify_every_frames = 10;
  double verify_visible_fraction = 0.75;
  double drift_eye_fraction = 0.15;
  void Check() const;

  // The key frames come from one camera: one focal length for all of them, and the colour transform held
  // near the identity (colour offsets' sigma 0.02, the colour contrast's 0.1, against 0.2 and 0.5 for a
  // still): with a still's priors the webcam clip's fit explained its overexposed, yellow-lit face by a
  // colour contrast of 0.056, green and blue light 0 and offsets up to 0.89, which left a blotchy texture
  // to track (docs/TRACKING.md: real clip 14.8 -> 11.5 % of the eye distance, synthetic clip depth 35.4 ->
  // 21.0 mm).
  static FitOptions KeyFrameFitOptions();
};

struct VideoTrackProgress {
  std::string stage;  // "reading", "key frames", "reconstruction", "tracking"
  int frame = 0, frames = 0;
  double frames_per_second = 0;  // tracking
};
using VideoTrackCallback = std::function<void(const VideoTrackProgress&)>;

struct VideoTrackTimings {
  double read_s = 0, key_frames_s = 0, reconstruction_s = 0, tracking_s = 0, reinit_s = 0;
  int frames = 0, reinitializations = 0, mouth_retries = 0;
};

struct VideoTrackResult {
  TrackFile track;                 // model and video identity (paths, hashes) left for the caller
  FitResult fit;                   // the reconstruction (one view per key frame)
  std::vector<FitView> key_views;  // the key frames' images and feature points
  VideoTrackTimings timings;
};

// Throws FormatError for a video that cannot be read or holds no frame, or when no face is found in any
// of the frames examined for key frames; OptionsError for invalid options or key frames out of range.
VideoTrackResult TrackVideo(const MorphableModel& model, const std::string& video_path,
                            const VideoTrackOptions& options, const VideoTrackCallback& progress = {});

// A cheap measure of head yaw from 68 iBUG points: the nose tip's (30) offset from the middle of the outer
// eye corners (36, 45), over the eye-corner distance (0 frontal, about +-0.35 at 30 degrees). Positive when
// the nose is towards larger x.
double LandmarkYawProxy(const std::vector<FitFeaturePoint>& points);

// The mean distance between the given points (iBUG 17..67: brows, eyes, nose, mouth; the jaw line has no
// fixed vertex) and the model's vertices for them projected with `render` (vertices: 3 by #N, model frame),
// over the distance between the outer eye corners (36, 45) of the given points. -1 when fewer than 10 such
// points or no eye corners are known.
double FeaturePointErrorOverEyeDistance(const MorphableModel& model, const Eigen::Matrix3Xf& vertices,
                                        const RenderParameters& render, int width, int height,
                                        const std::vector<FitFeaturePoint>& points);

}  // namespace mm
