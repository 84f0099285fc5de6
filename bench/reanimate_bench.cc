// Speech reanimation of a still (issue 15): output frames per second at 640 x 480 with 4 sub-frames per
// frame, on one core, per stage (speech, keyframes, rendering, compositing, encoding). Run:
//   taskset -c 0 build/bin/mm_reanimate_bench [MODEL.h5 [FIT.h5 IMAGE]]
// MODEL.h5 defaults to out/model.h5 (the README's main job's model). Without FIT and IMAGE the scene is
// the model's mean face rendered at 640 x 480 (face about 260 px tall) over a textured background, its
// "fit" the rendering's own parameters; with them, that fitted image at its own size (the Mona Lisa:
// out/fit/mona.h5 out/real-inputs/mona.png).
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "formats/fit_file.h"
#include "formats/wav.h"
#include "runtime/model/instance_io.h"
#include "runtime/model/morphable_model.h"
#include "runtime/reanimate/mouth_trajectory.h"
#include "runtime/reanimate/speech_animation.h"
#include "runtime/reanimate/still_reanimator.h"
#include "runtime/render/rasterizer.h"
#include "runtime/speech/phoneme_sets.h"
#include "runtime/speech/text_to_speech.h"
#include "runtime/speech/visemes.h"
#include "runtime/video/movie_writer.h"
#include "tests/runtime/fit/fit_scene.h"

namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

constexpr const char* kSentence =
    "Hello. I am the Mona Lisa, and I have been smiling quietly for more than five hundred years.";

// The mean face at 640 x 480 over a textured background, and its fit.
void SyntheticScene(const mm::MorphableModel& model, mm::FitFile* fit, cv::Mat* image) {
  mm::Coefficients mean;
  mean.expression = mm::NeutralMouth(model);
  const mm::Instance instance = model.ComputeInstance(mean);
  mm::RenderParameters p;
  p.rotation_rad = Eigen::Vector3d(0.05, -0.2, 0.02);
  p.light_direction = Eigen::Vector3d(-0.3, 0.4, 0.87).normalized();
  p = mm::FrameVertices(instance.vertices, p, 640, 480, 0.75);
  const cv::Mat background = mm::testing::TexturedBackground(640, 480, 3);
  *image = mm::testing::RenderScene(model, instance.vertices, instance.albedo, p, background, 0.01, 1).image;
  fit->shape_coefficients = Eigen::VectorXd::Zero(model.num_shape());
  fit->color_coefficients = Eigen::VectorXd::Zero(model.num_color());
  fit->expression_coefficients = mean.expression.cast<double>();
  fit->render = p;
  fit->image_width = 640;
  fit->image_height = 480;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const std::string model_path = argc > 1 ? argv[1] : "out/model.h5";
    if (!std::filesystem::exists(model_path)) {
      std::printf("mm_reanimate_bench: %s absent (tools/run.sh demo builds it); nothing measured\n",
                  model_path.c_str());
      return 0;
    }
    const mm::MorphableModel model = mm::MorphableModel::Load(model_path);
    mm::FitFile fit;
    cv::Mat image;
    std::string scene = "the mean face, 640 x 480";
    if (argc > 3) {
      fit = mm::ReadFitFile(argv[2]);
      image = mm::ReadImageFile(argv[3]);
      scene = std::string(argv[3]) + " (" + std::to_string(image.cols) + " x " + std::to_string(image.rows) + ")";
    } else {
      SyntheticScene(model, &fit, &image);
    }

    const auto t0 = Clock::now();
    const mm::SynthesizedSpeech speech = mm::SynthesizeText(kSentence);
    const auto t1 = Clock::now();
    const double duration_ms = 1000.0 * static_cast<double>(speech.audio.samples.size()) / speech.audio.sample_rate_hz;

    mm::SpeechAnimationOptions options;
    const std::vector<mm::TimedViseme> visemes = mm::TimedVisemes(mm::PhonemesToVisemes(speech.phonemes));
    const auto t2 = Clock::now();
    mm::StillReanimator reanimator(model, fit, image);
    const auto t3 = Clock::now();
    const mm::MouthTrajectory trajectory(
        mm::SpeechMouthTargets(model, visemes, reanimator.fitted_gamma(), duration_ms, options), options.trajectory);
    reanimator.SetMotionRange(trajectory.Mouths());
    const int frames = mm::FrameCount(duration_ms, options.fps);
    std::vector<std::vector<Eigen::VectorXf>> gammas(static_cast<std::size_t>(frames));
    for (int f = 0; f < frames; ++f) {
      for (double t : mm::SubframeTimesMs(f, options.fps, options.supersampling)) {
        gammas[static_cast<std::size_t>(f)].push_back(trajectory.At(t));
      }
    }
    const auto t4 = Clock::now();

    const std::string dir = std::filesystem::temp_directory_path() / "mm_reanimate_bench";
    std::filesystem::create_directories(dir);
    const std::string wav = dir + "/speech.wav", mp4 = dir + "/speech.mp4";
    mm::WriteWav(speech.audio, wav);
    mm::MovieOptions movie_options;
    movie_options.fps = options.fps;
    movie_options.threads = 1;
    movie_options.preset = "superfast";  // as mm-reanimate
    double encode_s = 0;
    {
      mm::MovieWriter movie(mp4, image.cols, image.rows, movie_options);
      cv::Mat frame;
      for (int f = 0; f < frames; ++f) {
        reanimator.RenderBlurred(gammas[static_cast<std::size_t>(f)], &frame);
        const auto e0 = Clock::now();
        movie.AddFrame(frame);
        encode_s += Seconds(e0, Clock::now());
      }
      const auto e0 = Clock::now();
      movie.Finish(wav);
      encode_s += Seconds(e0, Clock::now());
    }
    const mm::StillReanimator::Timings& timings = reanimator.timings();
    const double total = timings.render_s + timings.compose_s + encode_s;
    std::printf("moving: %d of %d vertices, region %d x %d px\n", reanimator.num_moving_vertices(),
                model.num_vertices(), reanimator.region().width, reanimator.region().height);
    std::printf("scene: %s, %d vertices; sentence %.2f s, %d frames at %.0f fps x %d sub-frames\n", scene.c_str(),
                model.num_vertices(), duration_ms / 1000, frames, options.fps, options.supersampling);
    std::printf("| stage | time | per output frame |\n|---|---|---|\n");
    std::printf("| speech (espeak-ng: audio and phonemes) | %.3f s | |\n", Seconds(t0, t1));
    std::printf("| visemes + keyframes (targets, trajectory at every sub-frame) | %.3f s | %.3f ms |\n",
                Seconds(t1, t2) + Seconds(t3, t4), 1000 * (Seconds(t1, t2) + Seconds(t3, t4)) / frames);
    std::printf("| set-up (original render, background continuation) | %.3f s | |\n", Seconds(t2, t3));
    std::printf("| rendering (%d renders) | %.3f s | %.2f ms |\n", timings.subframes, timings.render_s,
                1000 * timings.render_s / frames);
    std::printf("| compositing (image detail, edges, motion blur) | %.3f s | %.2f ms |\n", timings.compose_s,
                1000 * timings.compose_s / frames);
    std::printf("| encoding (H.264 + AAC mux) | %.3f s | %.2f ms |\n", encode_s, 1000 * encode_s / frames);
    std::printf("| frames: rendering + compositing + encoding | %.3f s | %.2f ms = %.1f fps (real time: %.0f fps) |\n",
                total, 1000 * total / frames, frames / total, options.fps);
    std::filesystem::remove_all(dir);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mm_reanimate_bench: %s\n", e.what());
    return 1;
  }
}
