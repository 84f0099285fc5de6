// Tracking speed and accuracy (issue 16): a synthetic clip with known truth (tests/runtime/track/truth:
// 640 x 480, 25 fps, a model instance turning, moving and speaking over a photograph, with noise) tracked
// from one key frame with its true feature points, on the calling thread (pin it: taskset -c 0).
// Prints the time per stage, the tracking rate, the peak memory and the errors against the truth.
//
//   build/bin/mm_track_bench MODEL.h5 [FRAMES] [BACKGROUND.png] [disrupt | keys3]
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "runtime/track/frame_tracker.h"
#include "runtime/track/video_tracker.h"
#include "tests/runtime/track/truth/synthetic_clip.h"
#include "tests/runtime/track/truth/track_errors.h"

namespace {

double PeakMemoryMb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: mm_track_bench MODEL.h5 [FRAMES] [BACKGROUND.png]\n");
    return 2;
  }
  try {
    const mm::MorphableModel model = mm::MorphableModel::Load(argv[1]);
    mm::track_truth::SyntheticClipOptions o;
    o.frames = argc > 2 ? std::stoi(argv[2]) : 300;
    if (argc > 3) o.background_path = argv[3];
    if (argc > 4 && std::string(argv[4]) == "disrupt") {  // the test's 10 black frames and 20-frame cut
      o.black = {100, 10};
      o.cut = {200, 20};
    }
    const std::string dir = std::filesystem::temp_directory_path() / "mm_track_bench";
    std::filesystem::create_directories(dir);
    const auto t0 = std::chrono::steady_clock::now();
    mm::track_truth::SyntheticClipRenderer renderer(model, o);
    const mm::track_truth::ClipTruth truth = mm::track_truth::WriteClipVideo(&renderer, dir + "/clip.mp4");
    const double make_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    mm::VideoTrackOptions options;
    options.key_frames = {0};
    if (argc > 4 && std::string(argv[4]) == "keys3") {
      // Three key frames, the paper's Figure 9 setting: frame 0 and the most turned to either side.
      int lo = 0, hi = 0;
      for (int f = 0; f < truth.num_frames(); ++f) {
        if (truth.frames[f].render.rotation_rad.y() < truth.frames[lo].render.rotation_rad.y()) lo = f;
        if (truth.frames[f].render.rotation_rad.y() > truth.frames[hi].render.rotation_rad.y()) hi = f;
      }
      options.key_frames = {0, lo, hi};
      std::sort(options.key_frames.begin(), options.key_frames.end());
      options.key_frames.erase(std::unique(options.key_frames.begin(), options.key_frames.end()),
                               options.key_frames.end());
    }
    for (int key : options.key_frames) {
      const mm::Instance person = model.ComputeInstance(renderer.PersonAt(key));
      std::vector<mm::FitFeaturePoint> points;
      for (int id = 17; id < 68; ++id) {
        const int v = model.ibug68_vertices()[id];
        if (v < 0) continue;
        mm::FitFeaturePoint p;
        p.ibug_id = id;
        p.image_px = mm::track_truth::ProjectPoint(truth.frames[key].render, o.width, o.height,
                                                   person.vertices.col(v).cast<double>());
        points.push_back(p);
      }
      options.key_frame_points.push_back(points);
    }
    const mm::VideoTrackResult r = mm::TrackVideo(model, truth.video_path, options);
    const mm::track_truth::TrackErrors e = mm::track_truth::EvaluateTrack(model, truth, r.track.frames);
    const mm::VideoTrackTimings& t = r.timings;
    std::printf("clip: %d frames, %d x %d, made in %.1f s (not part of tracking)\n", truth.num_frames(), o.width,
                o.height, make_s);
    std::printf("| stage | seconds |\n|---|---|\n");
    std::printf("| reading (and keeping the key frame) | %.2f |\n", t.read_s);
    std::printf("| key frames (feature points given) | %.2f |\n", t.key_frames_s);
    std::printf("| reconstruction (fit + texture) | %.2f |\n", t.reconstruction_s);
    std::printf("| tracking, %d frames (decoding included) | %.2f |\n", t.frames, t.tracking_s);
    std::printf("| of which re-initialisations and drift checks (%d) | %.2f |\n", t.reinitializations, t.reinit_s);
    std::printf("mouth retries (fast mouths tracked again from example mouths): %d frames\n", t.mouth_retries);
    std::printf("tracking rate: %.1f frames/s; peak resident memory %.0f MB\n", t.frames / t.tracking_s,
                PeakMemoryMb());
    std::printf("errors: %s\n", e.Summary().c_str());
    if (std::getenv("MM_TRACK_BENCH_MOUTH")) {
      for (std::size_t f = 0; f < r.track.frames.size(); f += 5) {
        std::printf("mouth %zu: true %+.2f %+.2f %+.2f %+.2f  tracked %+.2f %+.2f %+.2f %+.2f (sigmas)\n", f,
                    truth.frames[f].gamma[0] / model.expression_stddev()[0],
                    truth.frames[f].gamma[1] / model.expression_stddev()[1],
                    truth.frames[f].gamma[2] / model.expression_stddev()[2],
                    truth.frames[f].gamma[3] / model.expression_stddev()[3],
                    r.track.frames[f].expression[0] / model.expression_stddev()[0],
                    r.track.frames[f].expression[1] / model.expression_stddev()[1],
                    r.track.frames[f].expression[2] / model.expression_stddev()[2],
                    r.track.frames[f].expression[3] / model.expression_stddev()[3]);
      }
    }
    if (const char* probe = std::getenv("MM_TRACK_BENCH_PROBE")) {
      // One frame tracked again from its true pose with the mouth at rest and at the truth.
      const int f = std::atoi(probe);
      mm::Coefficients identity;
      identity.shape = r.track.shape_coefficients.cast<float>();
      identity.color = r.track.color_coefficients.cast<float>();
      const Eigen::Matrix3Xf albedo =
          Eigen::Map<const Eigen::Matrix3Xf>(r.track.extracted_texture.data(), 3, model.num_vertices());
      const mm::MorphableModel personal = model.Personalized(identity, &albedo, 4);
      mm::FrameTracker tracker(personal, r.track.render, options.tracker);
      cv::Mat image;
      renderer.RenderFrame(f, &image, nullptr);
      mm::TrackPose start;
      start.rotation_rad = truth.frames[f].render.rotation_rad;
      start.translation_mm = r.track.frames[f].translation_mm;
      start.mouth = Eigen::VectorXd::Zero(4);
      for (int variant = 0; variant < 2; ++variant) {
        if (variant == 1) start.mouth = truth.frames[f].gamma.head(4).cast<double>();
        const mm::FrameTrackResult p = tracker.Track(image, start);
        std::printf("probe %d from %s: tracked %+.2f %+.2f %+.2f %+.2f, true %+.2f (sigmas), cost %.4f\n", f,
                    variant == 0 ? "rest" : "truth", p.pose.mouth[0] / model.expression_stddev()[0],
                    p.pose.mouth[1] / model.expression_stddev()[1], p.pose.mouth[2] / model.expression_stddev()[2],
                    p.pose.mouth[3] / model.expression_stddev()[3],
                    truth.frames[f].gamma[0] / model.expression_stddev()[0], p.image_cost);
      }
    }
    for (std::size_t f = 0; f < r.track.frames.size(); ++f) {
      const mm::TrackFrame& frame = r.track.frames[f];
      if (frame.status != mm::TrackStatus::kOk || !frame.note.empty()) {
        std::printf("frame %zu: %s, %s (rotation error %.2f deg, image cost %.4f)\n", f,
                    mm::TrackStatusName(frame.status), frame.note.c_str(), e.rotation_deg[f], frame.image_cost);
      }
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mm_track_bench: %s\n", e.what());
    return 1;
  }
}
