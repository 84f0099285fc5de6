// mm-track VIDEO --model MODEL.h5 [--frames 0,44,66] [--landmarks FILE...] -o TRACK.h5: a face through a
// video (seed paper section 4): the person from one to three key frames, then every frame's pose and mouth.
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/sha256.h"
#include "formats/track_file.h"
#include "runtime/fit/fit_pictures.h"
#include "runtime/model/instance_io.h"
#include "runtime/track/video_tracker.h"
#include "runtime/video/frame_strip.h"
#include "runtime/video/movie_writer.h"
#include "runtime/video/video_reader.h"
#include "tools/cli.h"

namespace {

constexpr const char* kUsage =
    "Usage: mm-track VIDEO --model MODEL.h5 [--frames F[,F,F]] [--landmarks FILE[,FILE...]] -o TRACK.h5 [options]";
constexpr const char* kDescription =
    R"(Tracks a face through a video (seed paper section 4). First the person's 3D face, shape and texture,
from one to three key frames by the multi-image fit of section 3.1 (by default the key frames are chosen
automatically: the most frontal face and the most turned ones, with automatic feature points; or the
frames given by --frames, with their feature points from --landmarks, one file per frame). Then every
frame is tracked (section 4.1): the person fixed, the camera and light of the first fit, per frame the
head's rotation and position and the first mouth components, minimising the image difference E_I and the
prior E_P about the previous frame, coarse to fine, without feature points. A frame whose fit is lost (a
cost jump, the face leaving the image, a cut) is started again from automatic feature points; a frame
where that fails is recorded as lost. Every frame's status is in the track file (schemas/track.md).
Automatic feature points use dlib's 68-point shape predictor (Debian package libdlib-data), trained on the
iBUG 300-W face data set, whose licence excludes commercial use; for commercial work give your own
feature points for the key frames and use --no-reinit.

Writes TRACK.h5, TRACK.strip.png (the tracked face over frames of the video) and TRACK.keys.png (the key
frames' fits); --overlay-video adds every frame with the tracked face as an MP4.)";
constexpr const char* kFooter = "Exit status: 0 on success, 1 on bad input, 2 on bad usage.";

struct TrackCommand {
  std::vector<std::string> positional, frames, landmarks;
  std::string model_path, output, overlay_video, predictor = mm::kDefaultShapePredictorPath;
  int upsample = -1, strip_frames = 8;
  bool quiet = false, no_reinit = false;
  mm::VideoTrackOptions options;
};

void Parse(mm::cli::Parser& parser, TrackCommand& c) {
  parser.Positionals("VIDEO", &c.positional);
  parser.Text("--model", &c.model_path, "MODEL.h5", "the morphable model (ours or a Basel Face Model file)");
  parser.Text("-o,--output", &c.output, "TRACK.h5", "the track file to write");
  parser.Group("Reconstruction");
  parser.List("--frames", &c.frames, "F[,F,F]", "key frames (0-based; 1 to 3), instead of the automatic choice");
  parser.List("--landmarks", &c.landmarks, "FILE[,FILE...]",
              "feature points of the key frames given by --frames, one file per frame (iBUG .pts or JSON)");
  parser.Int("--key-frames", &c.options.max_key_frames, mm::cli::IntegersFrom(1, 3), "N",
             "the most key frames the automatic choice takes (default 3)");
  parser.Int("--upsample", &c.upsample, mm::cli::IntegersFrom(0, 3), "N",
             "image doublings before face detection (default: 2 below 240 px, 1 below 480 px, else 0)");
  parser.Text("--predictor", &c.predictor, "FILE", "dlib's 68-point shape predictor");
  parser.Group("Tracking");
  parser.Int("--components", &c.options.num_tracked_expression, mm::cli::IntegersFrom(0, 1000), "K",
             "mouth components tracked per frame (default 4, the paper's)");
  parser.Number("--lost-cost-factor", &c.options.lost_cost_factor, "X",
                "a frame whose image cost exceeds X times the recent median is lost (default 3)");
  parser.Flag("--no-reinit", &c.no_reinit,
              "never use automatic feature points after the key frames (no re-initialisation, no drift check)");
  parser.Group("Output");
  parser.Text("--overlay-video", &c.overlay_video, "FILE.mp4", "every frame with the tracked face drawn over it");
  parser.Int("--strip-frames", &c.strip_frames, mm::cli::IntegersFrom(1, 64), "N",
             "frames in TRACK.strip.png (default 8)");
  parser.Flag("-q,--quiet", &c.quiet, "no progress line");
}

std::string Stem(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  return ext == ".h5" ? path.substr(0, path.size() - 3) : path;
}

void CheckCommand(const mm::cli::Parser& parser, TrackCommand& c) {
  if (c.positional.size() != 1) throw parser.Error("expected one VIDEO, found " + std::to_string(c.positional.size()));
  if (c.model_path.empty()) throw parser.Error("--model: required");
  if (c.output.empty()) throw parser.Error("-o: required");
  for (const std::string& f : c.frames) {
    const std::optional<double> v = mm::cli::ToInteger(f, mm::cli::IntegersFrom(0));
    if (!v) throw parser.Error("--frames: expected frame numbers >= 0, found \"" + f + "\"");
    c.options.key_frames.push_back(static_cast<int>(*v));
  }
  if (!c.landmarks.empty() && c.landmarks.size() != c.frames.size()) {
    throw parser.Error("--landmarks: " + std::to_string(c.landmarks.size()) + " files for " +
                       std::to_string(c.frames.size()) + " key frames (--frames)");
  }
  c.options.landmarks.predictor_path = c.predictor;
  c.options.reinitialize = !c.no_reinit;
}

// The tracked face (model colour replaced by the texture) over `frames` chosen evenly, captioned.
cv::Mat TrackStrip(const mm::MorphableModel& model, const mm::TrackFile& track, const std::string& video, int count) {
  const int n = static_cast<int>(track.frames.size());
  std::vector<int> chosen;
  for (int i = 0; i < count; ++i)
    chosen.push_back(count == 1 ? 0 : static_cast<int>(std::lround(i * (n - 1.0) / (count - 1))));
  Eigen::Matrix3Xf albedo;
  const bool textured = track.extracted_texture.size() == 3 * model.num_vertices();
  if (textured) albedo = Eigen::Map<const Eigen::Matrix3Xf>(track.extracted_texture.data(), 3, model.num_vertices());
  std::vector<cv::Mat> tiles;
  std::vector<std::string> captions;
  mm::VideoReader reader(video);
  cv::Mat frame;
  for (int f = 0; reader.Read(&frame) && !chosen.empty(); ++f) {
    if (std::find(chosen.begin(), chosen.end(), f) == chosen.end()) continue;
    const mm::TrackFrame& t = track.frames[f];
    mm::Coefficients c;
    c.shape = track.shape_coefficients.cast<float>();
    c.color = track.color_coefficients.cast<float>();
    c.expression = t.expression.cast<float>();
    cv::Mat tile = t.status == mm::TrackStatus::kLost
                       ? frame.clone()
                       : mm::DrawFaceOverImage(model, c, track.FrameRender(f), frame, textured ? &albedo : nullptr);
    cv::Mat side;
    cv::hconcat(frame, tile, side);
    tiles.push_back(side);
    std::ostringstream caption;
    caption << "frame " << f << "  " << mm::TrackStatusName(t.status);
    captions.push_back(caption.str());
    chosen.erase(std::remove(chosen.begin(), chosen.end(), f), chosen.end());
  }
  return mm::MakeFrameStrip(tiles, 2, 480, captions);
}

void WriteOverlayVideo(const mm::MorphableModel& model, const mm::TrackFile& track, const std::string& video,
                       const std::string& path) {
  Eigen::Matrix3Xf albedo;
  const bool textured = track.extracted_texture.size() == 3 * model.num_vertices();
  if (textured) albedo = Eigen::Map<const Eigen::Matrix3Xf>(track.extracted_texture.data(), 3, model.num_vertices());
  mm::MovieOptions mo;
  mo.fps = track.fps;
  mo.preset = "superfast";
  mm::MovieWriter writer(path, track.width, track.height, mo);
  mm::VideoReader reader(video);
  cv::Mat frame;
  for (int f = 0; reader.Read(&frame) && f < static_cast<int>(track.frames.size()); ++f) {
    const mm::TrackFrame& t = track.frames[f];
    if (t.status == mm::TrackStatus::kLost) {
      writer.AddFrame(frame);
      continue;
    }
    mm::Coefficients c;
    c.shape = track.shape_coefficients.cast<float>();
    c.color = track.color_coefficients.cast<float>();
    c.expression = t.expression.cast<float>();
    writer.AddFrame(mm::DrawFaceOverImage(model, c, track.FrameRender(f), frame, textured ? &albedo : nullptr));
  }
  writer.Finish("");
}

}  // namespace

int main(int argc, char** argv) {
  return mm::cli::RunMain("mm-track", argc, argv, [](const std::vector<std::string>& args) {
    TrackCommand c;
    mm::cli::Parser parser("mm-track", kUsage, kDescription, kFooter);
    Parse(parser, c);
    if (!parser.Parse(args)) return mm::cli::kExitOk;
    CheckCommand(parser, c);
    const std::string& video = c.positional[0];
    const mm::MorphableModel model = mm::MorphableModel::Load(c.model_path);
    {
      // Feature point files need the frame size; the detector's upsampling follows it.
      mm::VideoReader probe(video);
      for (const std::string& l : c.landmarks) {
        c.options.key_frame_points.push_back(mm::ReadFeaturePoints(l, probe.width(), probe.height()));
      }
      const int side = std::min(probe.width(), probe.height());
      c.options.landmarks.faces.upsample_steps = c.upsample >= 0 ? c.upsample : side < 240 ? 2 : side < 480 ? 1 : 0;
    }
    mm::cli::CheckUsage([&] { c.options.Check(); });
    // Fail before the work when an output cannot be written.
    for (const std::string* path : {&c.output, &c.overlay_video}) {
      if (!path->empty()) mm::CheckOutputWritable(*path);
    }

    mm::cli::Progress progress;
    mm::VideoTrackResult result = mm::TrackVideo(model, video, c.options, [&](const mm::VideoTrackProgress& p) {
      if (c.quiet) return;
      std::ostringstream line;
      line << "mm-track: " << p.stage << " " << p.frame << "/" << p.frames;
      if (p.frames_per_second > 0)
        line << ", " << std::fixed << std::setprecision(1) << p.frames_per_second << " frames/s";
      progress.Update(line.str());
    });
    progress.Done();
    mm::TrackFile& track = result.track;
    track.model_path = c.model_path;
    track.model_sha256 = mm::Sha256FileHex(c.model_path);
    track.video_bytes = static_cast<std::int64_t>(std::filesystem::file_size(video));
    track.video_sha256 = mm::Sha256FileHex(video);
    mm::WriteTrackFile(track, c.output);

    const std::string stem = Stem(c.output);
    mm::WritePngAtomically(TrackStrip(model, track, video, c.strip_frames), stem + ".strip.png");
    std::vector<cv::Mat> keys;
    for (std::size_t v = 0; v < result.key_views.size(); ++v) {
      keys.push_back(
          mm::DrawFitSummary(model, result.fit, static_cast<int>(v), result.key_views[v].image, nullptr, 240));
    }
    cv::Mat key_sheet;
    cv::vconcat(keys, key_sheet);
    mm::WritePngAtomically(key_sheet, stem + ".keys.png");
    if (!c.overlay_video.empty()) WriteOverlayVideo(model, track, video, c.overlay_video);

    int counts[3] = {0, 0, 0};
    for (const mm::TrackFrame& f : track.frames) ++counts[static_cast<int>(f.status)];
    const mm::VideoTrackTimings& t = result.timings;
    std::cout << "mm-track: " << track.frames.size() << " frames, key frames";
    for (int k : track.key_frames) std::cout << " " << k;
    std::cout << "; " << counts[0] << " ok, " << counts[1] << " reinitialized, " << counts[2] << " lost\n"
              << std::fixed << std::setprecision(2) << "mm-track: reading " << t.read_s << " s, key frames "
              << t.key_frames_s << " s, reconstruction " << t.reconstruction_s << " s, tracking " << t.tracking_s
              << " s (" << std::setprecision(1) << t.frames / std::max(1e-9, t.tracking_s) << " frames/s; "
              << t.reinitializations << " re-initialisations, " << std::setprecision(2) << t.reinit_s << " s)\n"
              << "wrote " << c.output << ", " << stem << ".strip.png, " << stem << ".keys.png"
              << (c.overlay_video.empty() ? "" : ", " + c.overlay_video) << "\n";
    return mm::cli::kExitOk;
  });
}
