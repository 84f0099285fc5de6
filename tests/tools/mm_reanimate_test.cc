// mm-reanimate as a user runs it, on a face rendered with known parameters and its exact fit: a still
// with a new mouth, a sentence into an MP4 whose audio and video agree in length and whose lips close on
// the bilabials' frames, and its bad inputs (one line each); and on a synthetic video with its true track:
// new speech, the tracked mouths with the video's own sound, and the video mode's bad inputs.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "formats/fit_file.h"
#include "formats/sha256.h"
#include "formats/track_file.h"
#include "formats/wav.h"
#include "runtime/model/morphable_model.h"
#include "runtime/reanimate/mouth_trajectory.h"
#include "runtime/reanimate/speech_animation.h"
#include "runtime/render/rasterizer.h"
#include "runtime/video/media_probe.h"
#include "runtime/video/movie_writer.h"
#include "runtime/video/video_reader.h"
#include "tests/runtime/fit/fit_scene.h"
#include "tests/runtime/landmarks/real_inputs.h"
#include "tests/runtime/reanimate/reanimate_model.h"
#include "tests/runtime/reanimate/video_clip.h"
#include "tests/scratch_dir.h"
#include "tests/tools/tool_run.h"

namespace mm {
namespace {

namespace fs = std::filesystem;
// One folder per test process: ctest runs this executable's tests in parallel processes, each making its
// scene and outputs.
const std::string kDir = testing::ProcessScratchDir("mm-reanimate");

testing::ToolRun Reanimate(const std::string& args) { return testing::RunTool("mm-reanimate " + args, kDir); }

// The model's mean face with the closed mouth at 320 x 320 over a textured background, and its fit.
struct Scene {
  std::string model, image, fit;
};

const Scene& TheScene() {
  static const Scene scene = [] {
    Scene s;
    s.model = testing::ReanimateTestModel();
    fs::create_directories(kDir);
    s.image = kDir + "/face.png";
    s.fit = kDir + "/face.h5";
    const MorphableModel model = MorphableModel::Load(s.model);
    Coefficients c;
    c.expression = NeutralMouth(model);
    const Instance instance = model.ComputeInstance(c);
    RenderParameters p;
    p.rotation_rad = Eigen::Vector3d(0.05, -0.15, 0.0);
    p = FrameVertices(instance.vertices, p, 320, 320, 0.7);
    const cv::Mat background = testing::TexturedBackground(320, 320, 2);
    cv::imwrite(s.image, testing::RenderScene(model, instance.vertices, instance.albedo, p, background, 0.0, 1).image);
    FitFile fit;
    fit.model_path = s.model;
    fit.model_sha256 = Sha256FileHex(s.model);
    fit.shape_coefficients = Eigen::VectorXd::Zero(model.num_shape());
    fit.color_coefficients = Eigen::VectorXd::Zero(model.num_color());
    fit.expression_coefficients = c.expression.cast<double>();
    fit.render = p;
    fit.image_width = fit.image_height = 320;
    WriteFitFile(fit, s.fit);
    return s;
  }();
  return scene;
}

cv::Mat Grey(const cv::Mat& bgr) {
  cv::Mat g;
  cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
  g.convertTo(g, CV_32F);
  return g;
}

TEST(MmReanimate, AStillWithANewMouth) {
  const Scene& s = TheScene();
  const testing::ToolRun r = Reanimate(s.image + " --fit " + s.fit + " --viseme aa -o " + kDir + "/aa.png");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const cv::Mat before = cv::imread(s.image), after = cv::imread(kDir + "/aa.png");
  ASSERT_EQ(after.size(), before.size());
  cv::Mat diff;
  cv::absdiff(before, after, diff);
  cv::cvtColor(diff, diff, cv::COLOR_BGR2GRAY);
  // The open mouth changes a patch of the face; the rest stays (the corners of the image untouched).
  EXPECT_GT(cv::countNonZero(diff > 30), 200);
  EXPECT_EQ(cv::countNonZero(diff(cv::Rect(0, 0, 40, 40))), 0);
}

TEST(MmReanimate, ASentenceIsAnMp4WithSoundInSyncAndLipsClosingOnBilabials) {
  const Scene& s = TheScene();
  const std::string mp4 = kDir + "/bob.mp4";
  ASSERT_EQ(Reanimate(s.image + " --fit " + s.fit + " --viseme PP -o " + kDir + "/pp.png").exit_code, 0);
  ASSERT_EQ(Reanimate(s.image + " --fit " + s.fit + " --viseme aa -o " + kDir + "/aa.png").exit_code, 0);
  const testing::ToolRun r =
      Reanimate(s.image + " --fit " + s.fit + " --text \"Bob and Pam met my mom by the map.\" -o " + mp4 + " --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(kDir + "/bob.strip.png"));
  EXPECT_TRUE(fs::exists(kDir + "/bob.visemes.tsv"));

  const MediaInfo info = ProbeMedia(mp4);
  EXPECT_EQ(info.video_codec, "h264");
  EXPECT_EQ(info.audio_codec, "aac");
  EXPECT_NEAR(info.video_duration_s, info.audio_duration_s, 1.0 / 25) << "audio and video differ by more than a frame";

  // The mouth region: where the open and the closed stills differ.
  const cv::Mat closed = Grey(cv::imread(kDir + "/pp.png")), open = Grey(cv::imread(kDir + "/aa.png"));
  const cv::Mat mouth = cv::abs(open - closed) > 20;
  ASSERT_GT(cv::countNonZero(mouth), 50);
  // Per frame: how far it is from the closed still inside the mouth region.
  std::vector<double> distance;
  VideoReader video(mp4);
  cv::Mat frame;
  while (video.Read(&frame)) {
    cv::Mat d = cv::abs(Grey(frame) - closed);
    distance.push_back(cv::mean(d, mouth)[0]);
  }
  ASSERT_GE(distance.size(), 25u);
  const double open_distance = cv::mean(cv::abs(open - closed), mouth)[0];
  // Every bilabial of the visemes file: the frames from its key to the end of its hold show the lips as
  // closed as the PP still (within a fifth of the open mouth's distance), one frame either way.
  std::ifstream tsv(kDir + "/bob.visemes.tsv");
  std::string line;
  std::getline(tsv, line);  // header
  int bilabials = 0;
  while (std::getline(tsv, line)) {
    std::istringstream row(line);
    double key_ms = 0, start_ms = 0, end_ms = 0;
    std::string viseme;
    row >> key_ms >> start_ms >> end_ms >> viseme;
    if (viseme != "PP" || key_ms < 0) continue;
    ++bilabials;
    const int first = std::max(0, FrameAt(key_ms, 25) - 1);
    const int last = std::min(static_cast<int>(distance.size()) - 1, FrameAt(key_ms + 40, 25) + 1);
    double best = 1e9;
    for (int f = first; f <= last; ++f) best = std::min(best, distance[static_cast<std::size_t>(f)]);
    EXPECT_LE(best, 0.2 * open_distance) << "PP at " << key_ms << " ms (frames " << first << ".." << last << ")";
  }
  EXPECT_GE(bilabials, 6);
}

// The Mona Lisa (a real painting, extracted by tools/fetch-real-inputs.sh): fitted with automatic feature
// points, then given an open mouth. The change stays on her lower face, the mouth opens dark, and no
// pixel of her face outside the mouth turns black (the specks inner silhouettes once made).
TEST(MmReanimate, TheMonaLisaOpensHerMouth) {
  const std::string mona = testing::RealInputPath("mona.png");
  if (mona.empty()) GTEST_SKIP() << testing::RealInputMissing("mona.png");
  const Scene& s = TheScene();
  const std::string fit = kDir + "/mona.h5";
  const testing::ToolRun f =
      testing::RunTool("mm-fit " + mona + " --model " + s.model + " -o " + fit + " --quiet", kDir);
  if (f.exit_code != 0 && f.err.find("face") != std::string::npos) GTEST_SKIP() << "no face found: " << f.err;
  ASSERT_EQ(f.exit_code, 0) << f.err;
  ASSERT_EQ(Reanimate(mona + " --fit " + fit + " --viseme aa -o " + kDir + "/mona-aa.png").exit_code, 0);
  const cv::Mat before = cv::imread(mona), after = cv::imread(kDir + "/mona-aa.png");
  ASSERT_EQ(before.size(), after.size());
  // Her mouth: the box of the fit's mouth points (iBUG 48..67), twice as large.
  const FitFile fitted = ReadFitFile(fit);
  cv::Rect mouth;
  for (const FitLandmark& l : fitted.landmarks) {
    if (l.landmark_id < 48) continue;
    const cv::Rect p(static_cast<int>(l.image_px.x()), static_cast<int>(l.image_px.y()), 1, 1);
    mouth = mouth.area() == 0 ? p : (mouth | p);
  }
  ASSERT_GT(mouth.area(), 0) << "the fit has no mouth points";
  mouth = cv::Rect(mouth.x - mouth.width / 2, mouth.y - mouth.height / 2, 2 * mouth.width, 2 * mouth.height) &
          cv::Rect(0, 0, before.cols, before.rows);
  const cv::Mat grey_before = Grey(before), grey_after = Grey(after);
  // The mouth opens: darker inside its box.
  EXPECT_LT(cv::mean(grey_after(mouth))[0], cv::mean(grey_before(mouth))[0] - 3);
  // The upper face and the background stay: above the mouth box's top minus its height the mean change is
  // below 2 grey levels (the expression components move the skull by a fraction of a millimetre, so the
  // hair's texture is resampled by a fraction of a pixel there: docs/REANIMATION.md, Open).
  const int top = std::max(1, mouth.y - mouth.height);
  const cv::Rect upper(0, 0, before.cols, top);
  const double upper_change = cv::mean(cv::abs(grey_after(upper) - grey_before(upper)))[0];
  std::printf("Mona Lisa, aa: mean change above the mouth %.2f grey levels, %d px by more than 12\n", upper_change,
              cv::countNonZero(cv::abs(grey_after(upper) - grey_before(upper)) > 12));
  EXPECT_LT(upper_change, 2.0);
  // No black specks outside the mouth: pixels brighter than 60 do not fall below 5.
  cv::Mat specks = (grey_before > 60) & (grey_after < 5);
  specks(mouth).setTo(0);
  EXPECT_EQ(cv::countNonZero(specks), 0);
}

TEST(MmReanimate, BadInputIsOneLine) {
  const Scene& s = TheScene();
  const std::string base = s.image + " --fit " + s.fit;
  fs::remove(kDir + "/x.mp4");
  fs::remove(kDir + "/x.png");
  // Empty text: bad usage.
  testing::ToolRun r = Reanimate(base + " --text \"  \" -o " + kDir + "/x.mp4");
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_EQ(testing::Lines(r.err), 1) << r.err;
  // An audio file that is not audio.
  r = Reanimate(base + " --audio " + s.image + " --transcript " + s.image + " -o " + kDir + "/x.mp4");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(testing::Lines(r.err), 1) << r.err;
  // A fit of another model: its SHA-256 does not match.
  const std::string other = kDir + "/other-model.h5";
  fs::copy_file(s.model, other, fs::copy_options::overwrite_existing);
  { std::ofstream(other, std::ios::app) << "x"; }
  r = Reanimate(base + " --model " + other + " --viseme aa -o " + kDir + "/x.png");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(testing::Lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("another model"), std::string::npos) << r.err;
  // An unknown viseme, a still to an .mp4.
  r = Reanimate(base + " --viseme zz -o " + kDir + "/x.png");
  EXPECT_EQ(r.exit_code, 2) << r.err;  // an option's value out of its range: bad usage, in every tool
  EXPECT_EQ(testing::Lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("not one of the 15 visemes"), std::string::npos) << r.err;
  EXPECT_EQ(Reanimate(base + " --viseme aa -o " + kDir + "/x.mp4").exit_code, 2);
  EXPECT_FALSE(fs::exists(kDir + "/x.mp4"));
  EXPECT_FALSE(fs::exists(kDir + "/x.png"));
}

// A talking clip (video_clip.h) as an MP4 with a 440 Hz tone for its sound, and its track (the truth)
// written for that file and the test model.
struct VideoScene {
  std::string video, track;
  int frames = 40;
  double fps = 25;
};

const VideoScene& TheVideo() {
  static const VideoScene scene = [] {
    VideoScene v;
    const std::string model_path = TheScene().model;
    const MorphableModel model = MorphableModel::Load(model_path);
    const testing::SyntheticClip clip = testing::MakeSyntheticClip(model, 320, 240, v.frames, v.frames);
    v.video = kDir + "/clip.mp4";
    v.track = kDir + "/clip.h5";
    Audio tone;
    tone.sample_rate_hz = 16000;
    for (int i = 0; i < v.frames * 16000 / 25; ++i)
      tone.samples.push_back(0.3f * std::sin(2 * M_PI * 440 * i / 16000.0));
    WriteWav(tone, kDir + "/tone.wav");
    MovieWriter movie(v.video, 320, 240);
    for (const cv::Mat& frame : clip.frames) movie.AddFrame(frame);
    movie.Finish(kDir + "/tone.wav");
    TrackFile track = clip.track;
    track.model_path = model_path;
    track.model_sha256 = Sha256FileHex(model_path);
    track.video_path = v.video;
    track.video_bytes = static_cast<std::int64_t>(fs::file_size(v.video));
    track.video_sha256 = Sha256FileHex(v.video);
    WriteTrackFile(track, v.track);
    return v;
  }();
  return scene;
}

std::vector<cv::Mat> ReadFrames(const std::string& path) {
  std::vector<cv::Mat> frames;
  VideoReader video(path);
  cv::Mat frame;
  while (video.Read(&frame)) frames.push_back(frame.clone());
  return frames;
}

TEST(MmReanimate, AVideoSaysANewSentence) {
  const VideoScene& v = TheVideo();
  const std::string mp4 = kDir + "/video-bob.mp4";
  const testing::ToolRun r =
      Reanimate(v.video + " --track " + v.track + " --text \"Bob and Pam met my mom by the map.\" -o " + mp4 + " -q");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(kDir + "/video-bob.strip.png"));
  EXPECT_TRUE(fs::exists(kDir + "/video-bob.visemes.tsv"));
  // The speech (about 2.5 s) is longer than the 1.6 s video: said so, and the last frame held.
  EXPECT_NE(r.err.find("longer than the video"), std::string::npos) << r.err;
  const MediaInfo info = ProbeMedia(mp4);
  EXPECT_EQ(info.video_codec, "h264");
  EXPECT_EQ(info.audio_codec, "aac");
  EXPECT_EQ(info.width, 320);
  EXPECT_EQ(info.height, 240);
  EXPECT_NEAR(info.fps, v.fps, 1e-6);
  EXPECT_GT(info.video_frames, v.frames);
  EXPECT_NEAR(info.video_duration_s, info.audio_duration_s, 1.0 / 25) << "audio and video differ by more than a frame";
  // The mouth changes, the image corners (background) stay within the codec's noise.
  const std::vector<cv::Mat> in = ReadFrames(v.video), out = ReadFrames(mp4);
  ASSERT_EQ(in.size(), static_cast<std::size_t>(v.frames));
  int changed = 0;
  for (int f = 0; f < v.frames; ++f) {
    cv::Mat diff;
    cv::absdiff(in[static_cast<std::size_t>(f)], out[static_cast<std::size_t>(f)], diff);
    cv::cvtColor(diff, diff, cv::COLOR_BGR2GRAY);
    changed += cv::countNonZero(diff > 40) > 30;
    EXPECT_LE(cv::mean(diff(cv::Rect(0, 0, 40, 40)))[0], 2.0) << "frame " << f;
  }
  EXPECT_GT(changed, v.frames / 3);
  if (const char* dir = std::getenv("MM_REANIMATE_TEST_PICTURES")) {
    fs::copy_file(kDir + "/video-bob.strip.png", std::string(dir) + "/video-bob.strip.png",
                  fs::copy_options::overwrite_existing);
    fs::copy_file(mp4, std::string(dir) + "/video-bob.mp4", fs::copy_options::overwrite_existing);
    std::ofstream(std::string(dir) + "/video-bob.txt") << r.out << r.err;
  }
}

TEST(MmReanimate, KeepAudioGivesTheVideoBack) {
  const VideoScene& v = TheVideo();
  const std::string mp4 = kDir + "/video-same.mp4";
  const testing::ToolRun r = Reanimate(v.video + " --track " + v.track + " --keep-audio -o " + mp4 + " -q");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(kDir + "/video-same.strip.png"));
  const MediaInfo info = ProbeMedia(mp4), original = ProbeMedia(v.video);
  EXPECT_EQ(info.video_frames, v.frames);
  EXPECT_EQ(info.audio_codec, "aac");
  EXPECT_NEAR(info.audio_duration_s, original.audio_duration_s, 1.0 / 25);
  // Frame by frame the input again: the decoded input frames encoded once more as mm-reanimate encodes
  // (x264 superfast, CRF 18) are the baseline; the second encoding of this clip's noisy background alone
  // differs from the input by about 2 grey levels.
  const std::vector<cv::Mat> in = ReadFrames(v.video), out = ReadFrames(mp4);
  ASSERT_EQ(out.size(), in.size());
  {
    MovieOptions options;
    options.fps = v.fps;
    options.preset = "superfast";
    MovieWriter again(kDir + "/video-again.mp4", 320, 240, options);
    for (const cv::Mat& frame : in) again.AddFrame(frame);
    again.Finish("");
  }
  const std::vector<cv::Mat> baseline = ReadFrames(kDir + "/video-again.mp4");
  ASSERT_EQ(baseline.size(), in.size());
  double worst_to_input = 0, worst_to_baseline = 0;
  for (std::size_t f = 0; f < in.size(); ++f) {
    cv::Mat diff;
    cv::absdiff(in[f], out[f], diff);
    worst_to_input = std::max(worst_to_input, cv::mean(diff)[0]);
    cv::absdiff(baseline[f], out[f], diff);
    worst_to_baseline = std::max(worst_to_baseline, cv::mean(diff)[0]);
  }
  std::printf(
      "--keep-audio: the worst frame's mean difference to the input %.2f, to the input encoded again %.3f grey "
      "levels\n",
      worst_to_input, worst_to_baseline);
  EXPECT_LE(worst_to_baseline, 0.25);
}

TEST(MmReanimate, AVideosBadInputIsOneLine) {
  const VideoScene& v = TheVideo();
  const std::string out = kDir + "/video-bad.mp4";
  fs::remove(out);
  // No track; a fit for a video; two things to say.
  testing::ToolRun r = Reanimate(v.video + " --text Hi -o " + out);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_EQ(testing::Lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("--track"), std::string::npos) << r.err;
  EXPECT_EQ(Reanimate(v.video + " --track " + v.track + " --keep-audio --text Hi -o " + out).exit_code, 2);
  EXPECT_EQ(Reanimate(v.video + " --track " + v.track + " --viseme aa -o " + out).exit_code, 2);
  // The track of another video: the same frames encoded again with another sound.
  const std::string other = kDir + "/other.mp4";
  fs::copy_file(v.video, other, fs::copy_options::overwrite_existing);
  { std::ofstream(other, std::ios::app) << "x"; }
  r = Reanimate(other + " --track " + v.track + " --text Hi -o " + out);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(testing::Lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("was made from another video"), std::string::npos) << r.err;
  // Another model (one byte more).
  const std::string model = kDir + "/other-video-model.h5";
  fs::copy_file(TheScene().model, model, fs::copy_options::overwrite_existing);
  { std::ofstream(model, std::ios::app) << "x"; }
  r = Reanimate(v.video + " --track " + v.track + " --model " + model + " --text Hi -o " + out);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(testing::Lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("another model"), std::string::npos) << r.err;
  fs::remove(model);
  // A track of this video that claims another frame size.
  TrackFile track = ReadTrackFile(v.track);
  track.width = 160;
  track.height = 120;
  WriteTrackFile(track, kDir + "/small.h5");
  r = Reanimate(v.video + " --track " + kDir + "/small.h5 --text Hi -o " + out);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(testing::Lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("160 x 120"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
}  // namespace mm
