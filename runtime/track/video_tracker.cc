#include "runtime/track/video_tracker.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>

#include "formats/error.h"
#include "formats/options.h"
#include "formats/units.h"
#include "runtime/render/camera.h"
#include "runtime/video/video_reader.h"

namespace mm {

namespace {

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

double Median(std::deque<double> values) {
  if (values.empty()) return 0;
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

// The feature points dlib finds on `image` (inside the image), empty when it finds no face.
std::vector<FitFeaturePoint> DetectPoints(LandmarkDetector* detector, const cv::Mat& image, const std::string& name) {
  std::vector<FitFeaturePoint> points;
  const std::vector<DetectedFace> faces = detector->DetectAll(image, name);
  if (faces.empty()) return points;
  const Landmarks2D& l = faces.front().landmarks;
  for (std::size_t k = 0; k < l.points.size(); ++k) {
    const Eigen::Vector2d& p = l.points[k];
    if (p.x() < -0.5 || p.y() < -0.5 || p.x() > image.cols - 0.5 || p.y() > image.rows - 0.5) continue;
    FitFeaturePoint f;
    f.ibug_id = l.ids[k];
    f.image_px = p;
    points.push_back(f);
  }
  return points;
}

// Grey-level histogram (32 bins) of a frame, normalised, for cut detection.
cv::Mat GreyHistogram(const cv::Mat& bgr8) {
  cv::Mat grey, small;
  if (bgr8.channels() == 3)
    cv::cvtColor(bgr8, grey, cv::COLOR_BGR2GRAY);
  else
    grey = bgr8;
  cv::resize(grey, small, cv::Size(64, 48), 0, 0, cv::INTER_AREA);
  const int channels[] = {0};
  const int bins[] = {32};
  const float range[] = {0, 256};
  const float* ranges[] = {range};
  cv::Mat hist;
  cv::calcHist(&small, 1, channels, cv::Mat(), hist, 1, bins, ranges);
  cv::normalize(hist, hist, 1, 0, cv::NORM_L1);
  return hist;
}

struct Candidate {
  int frame = 0;
  cv::Mat image;
  std::vector<FitFeaturePoint> points;
  double yaw = 0;
};

class VideoTrackRun {
 public:
  VideoTrackRun(const MorphableModel& model, const std::string& path, const VideoTrackOptions& options,
                const VideoTrackCallback& progress)
      : model_(model), path_(path), options_(options), progress_(progress) {}

  VideoTrackResult Run();

 private:
  void ReadCandidates();
  void ChooseKeyFrames();
  void Reconstruct();
  void TrackAll();
  bool Acceptable(const FrameTrackResult& r) const;
  // The frame tracked again from the candidate mouths when its cost is high (VideoTrackOptions).
  void RetryMouth(const FitImagePyramid& pyramid, FrameTrackResult* r);
  void ChooseMouthCandidates();
  bool Reinitialize(const cv::Mat& frame, const FitImagePyramid& pyramid, int f, FrameTrackResult* out,
                    std::vector<FitFeaturePoint> points = {});
  // dlib's points on the frame when the tracked face has drifted from them (else empty); `error` gets
  // their distance in eye distances (-1 without a face).
  std::vector<FitFeaturePoint> Drifted(const cv::Mat& frame, int f, const TrackPose& pose, double* error);
  void Report(const std::string& stage, int frame, int frames, double fps) const {
    if (!progress_) return;
    VideoTrackProgress p;
    p.stage = stage;
    p.frame = frame;
    p.frames = frames;
    p.frames_per_second = fps;
    progress_(p);
  }
  LandmarkDetector& Detector() {
    if (!detector_) detector_ = std::make_unique<LandmarkDetector>(options_.landmarks);
    return *detector_;
  }

  const MorphableModel& model_;
  const std::string& path_;
  const VideoTrackOptions& options_;
  const VideoTrackCallback& progress_;
  VideoTrackResult result_;
  int num_frames_ = 0;
  std::vector<Candidate> candidates_;
  std::vector<Candidate> keys_;  // the chosen ones, ascending frame
  std::unique_ptr<LandmarkDetector> detector_;
  std::unique_ptr<MorphableModel> person_;
  std::unique_ptr<FrameTracker> tracker_, probe_tracker_;
  std::vector<Eigen::VectorXd> mouth_candidates_;
  int mouth_retries_ = 0;
  RenderParameters camera_;
  Eigen::VectorXd fixed_expression_;  // gamma's components beyond the tracked ones
  std::deque<double> recent_cost_, recent_visible_;
};

void VideoTrackRun::ReadCandidates() {
  const Clock::time_point t0 = Clock::now();
  VideoReader reader(path_);
  result_.track.video_path = path_;
  result_.track.width = reader.width();
  result_.track.height = reader.height();
  result_.track.fps = reader.fps();
  // Count the frames (the container's count is an estimate) and keep the candidates: every step-th.
  const int estimate = std::max(1, reader.frame_count());
  const int step = std::max(1, estimate / std::max(1, options_.key_frame_candidates));
  std::vector<int> wanted(options_.key_frames.begin(), options_.key_frames.end());
  cv::Mat frame;
  while (reader.Read(&frame)) {
    const int f = reader.frames_read() - 1;
    const bool given = std::find(wanted.begin(), wanted.end(), f) != wanted.end();
    if ((options_.key_frames.empty() && f % step == 0) || given) {
      Candidate c;
      c.frame = f;
      c.image = frame.clone();
      candidates_.push_back(c);
    }
    if (f % 25 == 0) Report("reading", f, estimate, 0);
  }
  num_frames_ = reader.frames_read();
  if (num_frames_ == 0) throw FormatError(path_, "video", "at least one frame FFmpeg can decode", "none");
  if (!(result_.track.fps > 0)) result_.track.fps = 25;
  for (int k : options_.key_frames) {
    if (k < 0 || k >= num_frames_) {
      throw OptionsError("key frame " + std::to_string(k) + ": the video has frames 0.." +
                         std::to_string(num_frames_ - 1));
    }
  }
  result_.timings.read_s = SecondsSince(t0);
}

void VideoTrackRun::ChooseKeyFrames() {
  const Clock::time_point t0 = Clock::now();
  if (!options_.key_frames.empty()) {
    for (std::size_t i = 0; i < options_.key_frames.size(); ++i) {
      for (Candidate& c : candidates_) {
        if (c.frame != options_.key_frames[i]) continue;
        if (i < options_.key_frame_points.size() && !options_.key_frame_points[i].empty()) {
          c.points = options_.key_frame_points[i];
        } else {
          c.points = DetectPoints(&Detector(), c.image, path_ + " frame " + std::to_string(c.frame));
          if (c.points.empty()) {
            throw FormatError(path_, "frame " + std::to_string(c.frame),
                              "a face for the key frame (or its feature points, --landmarks)", "none found");
          }
        }
        keys_.push_back(c);
      }
    }
  } else {
    std::vector<Candidate> found;
    int index = 0;
    for (Candidate& c : candidates_) {
      Report("key frames", index++, static_cast<int>(candidates_.size()), 0);
      c.points = DetectPoints(&Detector(), c.image, path_ + " frame " + std::to_string(c.frame));
      if (c.points.size() < 20) continue;
      c.yaw = LandmarkYawProxy(c.points);
      found.push_back(c);
    }
    if (found.empty()) {
      throw FormatError(path_, "key frames",
                        "a face in one of the " + std::to_string(candidates_.size()) + " frames examined", "none");
    }
    auto by_abs = [](const Candidate& a, const Candidate& b) { return std::abs(a.yaw) < std::abs(b.yaw); };
    const Candidate frontal = *std::min_element(found.begin(), found.end(), by_abs);
    keys_.push_back(frontal);
    // 30 degrees of yaw move the nose by about 0.35 eye-corner distances (LandmarkYawProxy).
    const double min_proxy = 0.35 * options_.key_min_yaw_difference_deg / 30.0;
    auto by_yaw = [](const Candidate& a, const Candidate& b) { return a.yaw < b.yaw; };
    const Candidate lo = *std::min_element(found.begin(), found.end(), by_yaw);
    const Candidate hi = *std::max_element(found.begin(), found.end(), by_yaw);
    for (const Candidate* c : {&lo, &hi}) {
      if (static_cast<int>(keys_.size()) >= options_.max_key_frames) break;
      if (std::abs(c->yaw - frontal.yaw) >= min_proxy) keys_.push_back(*c);
    }
  }
  std::sort(keys_.begin(), keys_.end(), [](const Candidate& a, const Candidate& b) { return a.frame < b.frame; });
  candidates_.clear();
  result_.timings.key_frames_s = SecondsSince(t0);
}

void VideoTrackRun::Reconstruct() {
  const Clock::time_point t0 = Clock::now();
  Report("reconstruction", 0, static_cast<int>(keys_.size()), 0);
  std::vector<FitView>& views = result_.key_views;
  for (const Candidate& k : keys_) {
    FitView v;
    v.image = k.image;
    v.points = k.points;
    v.name = path_ + " frame " + std::to_string(k.frame);
    views.push_back(v);
    result_.track.key_frames.push_back(k.frame);
  }
  result_.fit = FitModel(model_, views, options_.fit);
  std::vector<TextureView> texture_views;
  for (std::size_t v = 0; v < views.size(); ++v) {
    TextureView t;
    t.coefficients = result_.fit.CoefficientsOf(static_cast<int>(v));
    t.render = result_.fit.views[v].render;
    t.image = views[v].image;
    texture_views.push_back(t);
  }
  const ExtractedTexture texture = ExtractTexture(model_, texture_views, options_.texture);
  TrackFile& track = result_.track;
  track.shape_coefficients = result_.fit.shape.cast<double>();
  track.color_coefficients = result_.fit.color.cast<double>();
  track.extracted_texture = Eigen::Map<const Eigen::VectorXf>(texture.albedo.data(), texture.albedo.size());
  track.texture_valid = texture.valid;
  camera_ = result_.fit.views[0].render;
  track.render = camera_;
  track.num_tracked_expression = std::min(options_.num_tracked_expression, model_.num_expression());
  // The mouth components not tracked stay at 0 (keeping the first key frame's values instead made the
  // mouth's track worse on the synthetic clip: docs/TRACKING.md).
  Coefficients identity;
  identity.shape = result_.fit.shape;
  identity.color = result_.fit.color;
  fixed_expression_ = Eigen::VectorXd::Zero(model_.num_expression());
  person_ =
      std::make_unique<MorphableModel>(model_.Personalized(identity, &texture.albedo, track.num_tracked_expression));
  tracker_ = std::make_unique<FrameTracker>(*person_, camera_, options_.tracker);
  FrameTrackerOptions probe = options_.tracker;
  probe.stages = {{options_.tracker.stages.front().pyramid_level, 1, 300}};
  probe_tracker_ = std::make_unique<FrameTracker>(*person_, camera_, probe);
  ChooseMouthCandidates();
  result_.timings.reconstruction_s = SecondsSince(t0);
}

void VideoTrackRun::ChooseMouthCandidates() {
  // Farthest-point choice among the model's example mouths (the tracked components, in sigmas).
  const int k = person_->num_expression();
  if (k == 0 || options_.mouth_candidates == 0) return;
  std::vector<Eigen::VectorXd> all;
  for (const std::string& label : model_.ExpressionLabels()) {
    all.push_back(model_.ExpressionCoefficients(label).head(k).cast<double>());
  }
  auto distance = [&](const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
    return (a - b).cwiseQuotient(person_->expression_stddev().cast<double>()).norm();
  };
  std::vector<double> nearest(all.size(), 1e300);
  std::vector<Eigen::VectorXd> chosen = {Eigen::VectorXd::Zero(k)};
  while (static_cast<int>(mouth_candidates_.size()) < options_.mouth_candidates) {
    int best = -1;
    for (std::size_t i = 0; i < all.size(); ++i) {
      nearest[i] = std::min(nearest[i], distance(all[i], chosen.back()));
      if (nearest[i] > 0.5 && (best < 0 || nearest[i] > nearest[best])) best = static_cast<int>(i);
    }
    if (best < 0) break;
    chosen.push_back(all[best]);
    mouth_candidates_.push_back(all[best]);
  }
}

void VideoTrackRun::RetryMouth(const FitImagePyramid& pyramid, FrameTrackResult* r) {
  if (mouth_candidates_.empty() || recent_cost_.size() < 3 ||
      r->image_cost <= options_.mouth_retry_factor * std::max(options_.lost_cost_floor * 0.1, Median(recent_cost_))) {
    return;
  }
  ++mouth_retries_;
  TrackPose from = r->pose;
  double best_cost = 1e300;
  Eigen::VectorXd best_mouth;
  for (const Eigen::VectorXd& mouth : mouth_candidates_) {
    from.mouth = mouth;
    const FrameTrackResult probe = probe_tracker_->Track(pyramid, from);
    if (probe.image_cost < best_cost) best_cost = probe.image_cost, best_mouth = mouth;
  }
  from.mouth = best_mouth;
  const FrameTrackResult again = tracker_->Track(pyramid, from);
  if (again.image_cost < r->image_cost) *r = again;
}

bool VideoTrackRun::Acceptable(const FrameTrackResult& r) const {
  if (r.visible_face_pixels < options_.min_visible_face_pixels) return false;
  if (recent_cost_.size() >= 3) {
    if (r.image_cost > options_.lost_cost_factor * std::max(options_.lost_cost_floor, Median(recent_cost_)))
      return false;
    if (r.visible_face_pixels < options_.lost_visible_fraction * Median(recent_visible_)) return false;
  }
  return true;
}

// dlib's points on the frame, the pose from them (the person's own shape, the first fit's camera), then
// the frame tracked from that pose.
std::vector<FitFeaturePoint> VideoTrackRun::Drifted(const cv::Mat& frame, int f, const TrackPose& pose, double* error) {
  const Clock::time_point t0 = Clock::now();
  std::vector<FitFeaturePoint> points = DetectPoints(&Detector(), frame, path_ + " frame " + std::to_string(f));
  *error = -1;
  if (points.size() >= 20) {
    Coefficients c;
    c.expression = pose.mouth.cast<float>();
    const Instance instance = person_->ComputeInstance(c);
    *error = FeaturePointErrorOverEyeDistance(*person_, instance.vertices, tracker_->RenderOf(pose), frame.cols,
                                              frame.rows, points);
  }
  result_.timings.reinit_s += SecondsSince(t0);
  if (*error > options_.drift_eye_fraction) return points;
  return {};
}

bool VideoTrackRun::Reinitialize(const cv::Mat& frame, const FitImagePyramid& pyramid, int f, FrameTrackResult* out,
                                 std::vector<FitFeaturePoint> points) {
  const Clock::time_point t0 = Clock::now();
  if (!options_.reinitialize) return false;
  ++result_.timings.reinitializations;
  if (points.empty()) points = DetectPoints(&Detector(), frame, path_ + " frame " + std::to_string(f));
  bool ok = false;
  if (points.size() >= 20) {
    FitView view;
    view.image = frame;
    view.points = points;
    view.name = path_ + " frame " + std::to_string(f);
    FitOptions o = options_.fit;
    RenderParameters start = camera_;
    const RenderParameters standard = StandardStart(*person_, frame.cols, frame.rows, o);
    start.rotation_rad.setZero();
    start.translation_mm = standard.translation_mm;
    start.translation_mm.z() *= camera_.focal_length_px / standard.focal_length_px;
    view.start = start;
    FitStage pose;
    pose.name = "reinit-pose";
    pose.pyramid_level = 2;
    pose.iterations = 10;
    pose.fit_focal = false;
    pose.weight_image = 0;
    pose.weight_feature = 1;
    o.stages = {pose};
    const FitResult fit = FitModel(*person_, {view}, o);
    TrackPose from;
    from.rotation_rad = fit.views[0].render.rotation_rad;
    from.translation_mm = fit.views[0].render.translation_mm;
    from.mouth = Eigen::VectorXd::Zero(person_->num_expression());
    *out = tracker_->Track(pyramid, from);
    ok = Acceptable(*out);
  }
  result_.timings.reinit_s += SecondsSince(t0);
  return ok;
}

void VideoTrackRun::TrackAll() {
  const Clock::time_point t0 = Clock::now();
  TrackFile& track = result_.track;
  const int k = track.num_tracked_expression;
  // The key frames' poses from the reconstruction: where tracking starts, and the first costs.
  std::vector<TrackPose> key_poses;
  for (std::size_t v = 0; v < keys_.size(); ++v) {
    TrackPose p;
    p.rotation_rad = result_.fit.views[v].render.rotation_rad;
    p.translation_mm = result_.fit.views[v].render.translation_mm;
    p.mouth = result_.fit.views[v].expression.head(k).cast<double>();
    key_poses.push_back(p);
    const FrameTrackResult r = tracker_->Track(keys_[v].image, p);
    recent_cost_.push_back(r.image_cost);
    recent_visible_.push_back(r.visible_face_pixels);
  }
  VideoReader reader(path_);
  cv::Mat frame, previous_hist;
  TrackPose last_good = key_poses.front();
  bool have_good = false;
  double tracking_s = 0;
  for (int f = 0; reader.Read(&frame); ++f) {
    const Clock::time_point frame_start = Clock::now();
    TrackFrame out;
    const cv::Mat hist = GreyHistogram(frame);
    const bool cut = !previous_hist.empty() &&
                     cv::compareHist(previous_hist, hist, cv::HISTCMP_CORREL) < options_.cut_histogram_correlation;
    previous_hist = hist;
    const FitImagePyramid pyramid = tracker_->MakePyramid(frame);
    const auto key = std::find(track.key_frames.begin(), track.key_frames.end(), f);
    FrameTrackResult r;
    bool ok = false;
    std::string why;
    if (key != track.key_frames.end()) {
      r = tracker_->Track(pyramid, key_poses[key - track.key_frames.begin()]);
      ok = Acceptable(r);
    } else if (have_good && !cut) {
      r = tracker_->Track(pyramid, last_good);
      RetryMouth(pyramid, &r);
      ok = Acceptable(r);
      if (!ok) {
        why = r.visible_face_pixels < options_.min_visible_face_pixels ? "face left the image" : "cost jump";
      }
    } else {
      why = cut ? "cut" : (f == 0 ? "first frame" : "after lost frames");
    }
    std::vector<FitFeaturePoint> drift_points;
    std::optional<FrameTrackResult> tracked;  // when the drift check doubts a good-looking result
    if (ok && options_.reinitialize && options_.verify_every_frames > 0 && key == track.key_frames.end() &&
        (f % options_.verify_every_frames == 0 ||
         r.visible_face_pixels < options_.verify_visible_fraction * Median(recent_visible_))) {
      double error = 0;
      drift_points = Drifted(frame, f, r.pose, &error);
      if (!drift_points.empty()) {
        tracked = r;
        ok = false;
        std::ostringstream note;
        note << "drift: feature points " << std::lround(100 * error) << " % of the eye distance off";
        why = note.str();
      }
    }
    if (!ok) {
      if (Reinitialize(frame, pyramid, f, &r, drift_points)) {
        ok = true;
        out.status = TrackStatus::kReinitialized;
        out.note = why;
      } else if (tracked) {
        // dlib's points disagree, but a fit to them is no better by the image: keep the track (dlib's
        // points are themselves off on some faces).
        r = *tracked;
        ok = true;
        out.note = why + "; re-initialisation no better, track kept";
      } else if (have_good && cut) {
        // dlib found nothing usable: the last good pose may still be close (a short break).
        r = tracker_->Track(pyramid, last_good);
        if (Acceptable(r)) {
          ok = true;
          out.status = TrackStatus::kReinitialized;
          out.note = why + "; restarted from the last good frame";
        }
      } else if (!have_good && f == 0) {
        r = tracker_->Track(pyramid, key_poses.front());
        ok = Acceptable(r);
      }
    }
    if (!ok) {
      out.status = TrackStatus::kLost;
      out.note = (why.empty() ? std::string("not tracked") : why) + "; the person not found again";
      r.pose = last_good;
    }
    out.rotation_rad = r.pose.rotation_rad;
    out.translation_mm = r.pose.translation_mm;
    out.expression = fixed_expression_;
    out.expression.head(k) = r.pose.mouth.head(k);
    out.image_cost = r.image_cost;
    out.visible_face_pixels = r.visible_face_pixels;
    if (ok) {
      last_good = r.pose;
      have_good = true;
      recent_cost_.push_back(r.image_cost);
      recent_visible_.push_back(r.visible_face_pixels);
      while (static_cast<int>(recent_cost_.size()) > options_.history_frames) {
        recent_cost_.pop_front();
        recent_visible_.pop_front();
      }
    }
    track.frames.push_back(out);
    tracking_s += SecondsSince(frame_start);
    Report("tracking", f + 1, num_frames_, (f + 1) / std::max(1e-9, tracking_s));
  }
  result_.timings.frames = static_cast<int>(track.frames.size());
  result_.timings.mouth_retries = mouth_retries_;
  result_.timings.tracking_s = SecondsSince(t0);
}

VideoTrackResult VideoTrackRun::Run() {
  ReadCandidates();
  ChooseKeyFrames();
  Reconstruct();
  TrackAll();
  return std::move(result_);
}

}  // namespace

void VideoTrackOptions::Check() const {
  const OptionChecker check("VideoTrackOptions");
  check.Require(num_tracked_expression >= 0 && num_tracked_expression <= 1000, "num_tracked_expression",
                num_tracked_expression, "must be in 0..1000");
  check.Require(key_frames.size() <= 3, "key_frames", key_frames.size(), "must name at most 3 frames");
  check.Require(key_frame_points.size() <= key_frames.size(), "key_frame_points", key_frame_points.size(),
                "must not name more frames than key_frames");
  check.Require(std::is_sorted(key_frames.begin(), key_frames.end()) &&
                    std::adjacent_find(key_frames.begin(), key_frames.end()) == key_frames.end(),
                "key_frames", key_frames.size(), "must be ascending without repeats");
  check.Require(max_key_frames >= 1 && max_key_frames <= 3, "max_key_frames", max_key_frames, "must be in 1..3");
  check.Require(key_frame_candidates >= 1 && key_frame_candidates <= 1000, "key_frame_candidates", key_frame_candidates,
                "must be in 1..1000");
  check.Require(std::isfinite(key_min_yaw_difference_deg) && key_min_yaw_difference_deg >= 0,
                "key_min_yaw_difference_deg", key_min_yaw_difference_deg, "must be finite and >= 0");
  check.Nested("fit", fit);
  check.Nested("texture", texture);
  check.Nested("tracker", tracker);
  check.Nested("landmarks", landmarks);
  check.Require(std::isfinite(lost_cost_factor) && lost_cost_factor > 1, "lost_cost_factor", lost_cost_factor,
                "must be finite and > 1");
  check.Require(std::isfinite(lost_cost_floor) && lost_cost_floor >= 0, "lost_cost_floor", lost_cost_floor,
                "must be finite and >= 0");
  check.Require(lost_visible_fraction >= 0 && lost_visible_fraction < 1, "lost_visible_fraction", lost_visible_fraction,
                "must be in [0, 1)");
  check.Require(min_visible_face_pixels >= 0, "min_visible_face_pixels", min_visible_face_pixels, "must be >= 0");
  check.Require(cut_histogram_correlation >= -1 && cut_histogram_correlation <= 1, "cut_histogram_correlation",
                cut_histogram_correlation, "must be in -1..1");
  check.Require(history_frames >= 3, "history_frames", history_frames, "must be >= 3");
  check.Require(std::isfinite(mouth_retry_factor) && mouth_retry_factor >= 1, "mouth_retry_factor", mouth_retry_factor,
                "must be finite and >= 1");
  check.Require(mouth_candidates >= 0 && mouth_candidates <= 100, "mouth_candidates", mouth_candidates,
                "must be in 0..100");
  check.Require(verify_every_frames >= 0, "verify_every_frames", verify_every_frames, "must be >= 0");
  check.Require(verify_visible_fraction >= 0 && verify_visible_fraction <= 1, "verify_visible_fraction",
                verify_visible_fraction, "must be in [0, 1]");
  check.Require(std::isfinite(drift_eye_fraction) && drift_eye_fraction > 0, "drift_eye_fraction", drift_eye_fraction,
                "must be finite and > 0");
}

FitOptions VideoTrackOptions::KeyFrameFitOptions() {
  FitOptions o;
  o.shared_focal_length = true;
  o.sigma_offset = 0.02;
  o.sigma_contrast = 0.1;
  return o;
}

double LandmarkYawProxy(const std::vector<FitFeaturePoint>& points) {
  const Eigen::Vector2d* p[68] = {};
  for (const FitFeaturePoint& f : points) {
    if (f.ibug_id >= 0 && f.ibug_id < 68) p[f.ibug_id] = &f.image_px;
  }
  if (!p[30] || !p[36] || !p[45]) return 0;
  const double eye = (*p[45] - *p[36]).norm();
  if (eye <= 0) return 0;
  return (p[30]->x() - 0.5 * (p[36]->x() + p[45]->x())) / eye;
}

double FeaturePointErrorOverEyeDistance(const MorphableModel& model, const Eigen::Matrix3Xf& vertices,
                                        const RenderParameters& render, int width, int height,
                                        const std::vector<FitFeaturePoint>& points) {
  const Eigen::Vector2d* given[68] = {};
  for (const FitFeaturePoint& p : points) {
    if (p.ibug_id >= 0 && p.ibug_id < 68) given[p.ibug_id] = &p.image_px;
  }
  if (!given[36] || !given[45]) return -1;
  const double eye = (*given[45] - *given[36]).norm();
  const Eigen::Matrix3d r = RotationFromAngles<double>(render.rotation_rad);
  const Eigen::Vector2d c = ImageCenter(render, width, height);
  double sum = 0;
  int n = 0;
  for (int id = 17; id < 68; ++id) {
    const int v = model.ibug68_vertices()[id];
    if (!given[id] || v < 0) continue;
    const Eigen::Vector3d q = r * vertices.col(v).cast<double>() + render.translation_mm;
    if (!(-q.z() > 1e-6)) continue;
    const Eigen::Vector3d uvw = ProjectToImage<double>(q, render.focal_length_px, c.x(), c.y());
    sum += (uvw.head<2>() - *given[id]).norm();
    ++n;
  }
  if (n < 10 || !(eye > 0)) return -1;
  return sum / n / eye;
}

VideoTrackResult TrackVideo(const MorphableModel& model, const std::string& video_path,
                            const VideoTrackOptions& options, const VideoTrackCallback& progress) {
  options.Check();
  VideoTrackRun run(model, video_path, options, progress);
  return run.Run();
}

}  // namespace mm
