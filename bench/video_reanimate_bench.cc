// Video reanimation (issue 16, seed paper section 4): output frames per second at 640 x 480 on one core,
// per stage (decoding, the tracked faces, the new faces, compositing, revealed background, encoding). Run:
//   taskset -c 0 build/bin/mm_video_reanimate_bench [MODEL.h5 [FRAMES [SUBFRAMES [MIN_BLUR_PX]]]]
// MODEL.h5 defaults to out/model.h5 (the README's main job's model). The clip: the model's mean face
// talking and moving (tests/runtime/reanimate/video_clip.h) for FRAMES frames (default 125, 5 s at
// 25 fps), written as an H.264 MP4 first and read back, its track the truth (but for the mouth: its first 4
// components, as mm-track tracks them); the new mouths: an espeak-ng
// sentence's keyframe trajectory, 4 sub-frames per frame (as mm-reanimate). Also measured for
// comparison: one StillReanimator per frame (its fit: the frame's track; no continuation), which is what
// reusing the still version as it is would cost.
#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <string>

#include "formats/wav.h"
#include "runtime/model/morphable_model.h"
#include "runtime/reanimate/mouth_trajectory.h"
#include "runtime/reanimate/speech_animation.h"
#include "runtime/reanimate/still_reanimator.h"
#include "runtime/reanimate/video_reanimator.h"
#include "runtime/speech/text_to_speech.h"
#include "runtime/speech/visemes.h"
#include "runtime/video/movie_writer.h"
#include "runtime/video/video_reader.h"
#include "tests/runtime/reanimate/video_clip.h"

namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

// CPU seconds of this process (all its threads: OpenCV's decoder may use several) and of its waited-for
// children (the ffmpeg encoders).
double ProcessCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}
double ChildrenCpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_CHILDREN, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

constexpr const char* kSentence = "Hello. I am not saying what I said before; these are new words for my old face.";
constexpr int kWidth = 640, kHeight = 480;

struct Setup {
  std::string model_path = "out/model.h5";
  int num_frames = 125;
  int supersampling = 4;            // sub-frames per output frame (mm-reanimate's --supersampling)
  double min_blur_motion_px = 0.5;  // StillReanimationOptions::min_blur_motion_px
};

// The sentence's mouths at every sub-frame of its frames (at most `max_frames`), its audio written to `wav`.
std::vector<std::vector<Eigen::VectorXf>> SentenceMouths(const mm::MorphableModel& model, double fps, int supersampling,
                                                         int max_frames, const std::string& wav, double* duration_ms) {
  const mm::SynthesizedSpeech speech = mm::SynthesizeText(kSentence);
  mm::WriteWav(speech.audio, wav);
  *duration_ms = 1000.0 * static_cast<double>(speech.audio.samples.size()) / speech.audio.sample_rate_hz;
  mm::SpeechAnimationOptions options;
  options.fps = fps;
  options.supersampling = supersampling;
  const std::vector<mm::TimedViseme> visemes = mm::TimedVisemes(mm::PhonemesToVisemes(speech.phonemes));
  const mm::MouthTrajectory trajectory(
      mm::SpeechMouthTargets(model, visemes, mm::NeutralMouth(model), *duration_ms, options), options.trajectory);
  const int frames = std::min(max_frames, mm::FrameCount(*duration_ms, options.fps));
  std::vector<std::vector<Eigen::VectorXf>> gammas(static_cast<std::size_t>(frames));
  for (int f = 0; f < frames; ++f) {
    for (double t : mm::SubframeTimesMs(f, options.fps, options.supersampling)) {
      gammas[static_cast<std::size_t>(f)].push_back(trajectory.At(t));
    }
  }
  return gammas;
}

struct Measured {
  double decode_s = 0, encode_s = 0, wall_s = 0;
};

// Decode, reanimate, encode, as mm-reanimate does.
Measured DecodeReanimateEncode(const std::string& input, const std::string& output, const std::string& wav,
                               int num_frames, const std::vector<std::vector<Eigen::VectorXf>>& gammas,
                               const mm::MovieOptions& movie_options, mm::VideoReanimator* reanimator) {
  Measured m;
  const double children0 = ChildrenCpuSeconds();
  const auto t0 = Clock::now();
  {
    mm::VideoReader video(input);
    mm::MovieWriter movie(output, kWidth, kHeight, movie_options);
    cv::Mat in, out;
    for (int f = 0; f < static_cast<int>(gammas.size()); ++f) {
      while (!reanimator->CanRender(f)) {
        const double d0 = ProcessCpuSeconds();
        const bool more = reanimator->frames_added() < num_frames && video.Read(&in);
        m.decode_s += ProcessCpuSeconds() - d0;
        if (more) {
          reanimator->AddFrame(in);
        } else {
          reanimator->EndOfVideo();
        }
      }
      reanimator->Render(f, gammas[static_cast<std::size_t>(f)], &out);
      const double e0 = ProcessCpuSeconds();
      movie.AddFrame(out);
      m.encode_s += ProcessCpuSeconds() - e0;
    }
    const double e0 = ProcessCpuSeconds();
    movie.Finish(wav);
    m.encode_s += ProcessCpuSeconds() - e0;
  }
  m.wall_s = Seconds(t0, Clock::now());
  m.encode_s += ChildrenCpuSeconds() - children0;  // the encoder and the muxer
  return m;
}

// One StillReanimator per frame (construction, then its RenderBlurred) for `frames` frames: CPU seconds.
double StillPerFrame(const mm::MorphableModel& model, const mm::testing::SyntheticClip& clip,
                     const std::vector<std::vector<Eigen::VectorXf>>& gammas, int frames) {
  mm::StillReanimationOptions still_options;
  still_options.continue_background = false;
  cv::Mat out;
  double still_s = 0;
  for (int f = 0; f < frames; ++f) {
    const double s0 = ProcessCpuSeconds();
    mm::FitFile fit;
    fit.shape_coefficients = clip.track.shape_coefficients;
    fit.color_coefficients = clip.track.color_coefficients;
    fit.expression_coefficients = clip.track.frames[static_cast<std::size_t>(f)].expression;
    fit.render = clip.track.FrameRender(f);
    mm::StillReanimator still(model, fit, clip.frames[static_cast<std::size_t>(f)], still_options);
    still.RenderBlurred(gammas[static_cast<std::size_t>(f)], &out);
    still_s += ProcessCpuSeconds() - s0;
  }
  return still_s;
}

void PrintTable(const Setup& setup, int frames, const Measured& m, const mm::VideoReanimator& reanimator,
                int still_frames, double still_s) {
  const mm::VideoReanimator::Timings& t = reanimator.timings();
  const double reanimate_s = t.tracked_render_s + t.render_s + t.compose_s + t.background_s;
  auto row = [&](const char* stage, double s) {
    std::printf("| %s | %.3f s | %.2f ms |\n", stage, s, 1000 * s / frames);
  };
  std::printf("| stage (CPU time, one core) | time | per output frame |\n|---|---|---|\n");
  row("decoding (VideoReader)", m.decode_s);
  row("tracked faces (instance, render, mask; once per input frame)", t.tracked_render_s);
  char label[160];
  std::snprintf(label, sizeof label, "new faces (%d renders for %d frames of %d sub-frames, %.2g px apart)",
                t.subframes, frames, setup.supersampling, setup.min_blur_motion_px);
  row(label, t.render_s);
  row("compositing (colour transfer, edges, motion blur)", t.compose_s);
  row("revealed background (neighbours, continuation)", t.background_s);
  row("encoding (ffmpeg: H.264 superfast, 1 thread, + AAC mux)", m.encode_s);
  std::printf("| reanimation alone | %.3f s | %.2f ms = %.1f fps |\n", reanimate_s, 1000 * reanimate_s / frames,
              frames / reanimate_s);
  const double cpu_s = m.decode_s + reanimate_s + m.encode_s;
  std::printf("| end to end: decode + reanimate + encode | %.3f s | %.2f ms = %.1f fps |\n", cpu_s,
              1000 * cpu_s / frames, frames / cpu_s);
  std::printf("| (the same, wall clock: includes waiting for the shared core) | %.3f s | %.2f ms = %.1f fps |\n",
              m.wall_s, 1000 * m.wall_s / frames, frames / m.wall_s);
  if (still_frames > 0) {
    std::printf("| for comparison: one StillReanimator per frame (%d frames) | %.3f s | %.2f ms = %.1f fps |\n",
                still_frames, still_s, 1000 * still_s / still_frames, still_frames / still_s);
  }
}

}  // namespace

int main(int argc, char** argv) {
  try {
    Setup setup;
    if (argc > 1) setup.model_path = argv[1];
    if (argc > 2) setup.num_frames = std::stoi(argv[2]);
    if (argc > 3) setup.supersampling = std::stoi(argv[3]);
    if (argc > 4) setup.min_blur_motion_px = std::stod(argv[4]);
    if (!std::filesystem::exists(setup.model_path)) {
      std::printf("mm_video_reanimate_bench: %s absent (tools/run.sh demo builds it); nothing measured\n",
                  setup.model_path.c_str());
      return 0;
    }
    const mm::MorphableModel model = mm::MorphableModel::Load(setup.model_path);
    mm::testing::SyntheticClip clip =
        mm::testing::MakeSyntheticClip(model, kWidth, kHeight, setup.num_frames, setup.num_frames);
    // The track as mm-track writes it: the first 4 mouth components per frame (section 4.1), zeros beyond.
    clip.track.num_tracked_expression = std::min(4, model.num_expression());
    for (mm::TrackFrame& frame : clip.track.frames) {
      frame.expression.tail(frame.expression.size() - clip.track.num_tracked_expression).setZero();
    }
    const std::string dir = std::filesystem::temp_directory_path() / "mm_video_reanimate_bench";
    std::filesystem::create_directories(dir);
    const std::string input = dir + "/input.mp4", output = dir + "/output.mp4", wav = dir + "/speech.wav";
    mm::MovieOptions movie_options;
    movie_options.fps = clip.track.fps;
    movie_options.threads = 1;
    movie_options.preset = "superfast";  // as mm-reanimate
    {
      mm::MovieWriter movie(input, kWidth, kHeight, movie_options);
      for (const cv::Mat& frame : clip.frames) movie.AddFrame(frame);
      movie.Finish("");
    }
    double duration_ms = 0;
    const std::vector<std::vector<Eigen::VectorXf>> gammas =
        SentenceMouths(model, clip.track.fps, setup.supersampling, setup.num_frames, wav, &duration_ms);
    const auto frames = static_cast<int>(gammas.size());

    mm::VideoReanimationOptions reanimation;
    reanimation.still.min_blur_motion_px = setup.min_blur_motion_px;
    reanimation.neck_damping_mm = 60;  // as mm-reanimate
    mm::VideoReanimator reanimator(model, clip.track, reanimation);
    const Measured m = DecodeReanimateEncode(input, output, wav, setup.num_frames, gammas, movie_options, &reanimator);
    const int still_frames = std::getenv("MM_BENCH_NO_STILL") != nullptr ? 0 : std::min(frames, 25);
    const double still_s = StillPerFrame(model, clip, gammas, still_frames);
    std::filesystem::remove_all(dir);

    std::printf(
        "clip: %d x %d, %d frames at %.0f fps (%d rendered: the sentence lasts %.2f s), model %d vertices, %d "
        "triangles, of which frames may show %d and %d\n",
        kWidth, kHeight, setup.num_frames, clip.track.fps, frames, duration_ms / 1000, model.num_vertices(),
        model.num_triangles(), reanimator.num_mesh_vertices(), reanimator.num_mesh_triangles());
    PrintTable(setup, frames, m, reanimator, still_frames, still_s);
    rusage self{};
    getrusage(RUSAGE_SELF, &self);
    std::printf("peak resident memory of this process: %.0f MB (the ffmpeg children apart)\n",
                static_cast<double>(self.ru_maxrss) / 1024);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mm_video_reanimate_bench: %s\n", e.what());
    return 1;
  }
}
