#include "formats/track_file.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/hdf5_io.h"
#include "formats/render_group.h"
#include "formats/schema.h"

namespace mm {

namespace {

const nlohmann::json& Schema() { return EmbeddedSchema("track"); }
const nlohmann::json& Nodes() { return Schema()["hdf5"]["nodes"]; }

constexpr const char* kStatusNames[] = {"ok", "reinitialized", "lost"};
constexpr int kNumStatuses = 3;

// What the schema cannot say: at least one frame, the key frames, the tracked component count.
void CheckCrossRules(const h5::File& file, const SchemaDims& dims) {
  const std::int64_t num_frames = dims.at("F");
  if (num_frames < 1) file.Fail("/frames/status", "at least one frame (F >= 1)", "0 frames");
  const std::string key_path = "/tracking/key_frames";
  const std::vector<std::int64_t> keys = file.ReadInt64(key_path);
  if (keys.empty()) file.Fail(key_path, "at least one key frame (the person is reconstructed from them)", "none");
  for (std::size_t i = 0; i < keys.size(); ++i) {
    const std::string item = key_path + "[" + std::to_string(i) + "]";
    if (keys[i] < 0 || keys[i] >= num_frames) {
      file.Fail(item,
                "a frame index in [0, " + std::to_string(num_frames - 1) + "] (F = " + std::to_string(num_frames) + ")",
                std::to_string(keys[i]));
    }
    if (i > 0 && keys[i] <= keys[i - 1]) {
      file.Fail(item, "a frame after key frame " + std::to_string(keys[i - 1]) + " (ascending)",
                std::to_string(keys[i]));
    }
  }
  const std::string tracked_path = "/tracking/num_tracked_expression";
  const std::int64_t tracked = file.ReadIntScalar(tracked_path);
  const std::int64_t num_expression = dims.at("KE");
  if (tracked > num_expression) {
    file.Fail(tracked_path, "at most KE = " + std::to_string(num_expression) + " (the columns of /frames/expression)",
              std::to_string(tracked));
  }
}

void Check(const h5::File& file) {
  CheckFormatAndMajorVersion(file, kTrackFormat, "(a track file)", Schema()["version"]["major"].get<int>(),
                             {{kFitFormat, " (a fit file, not a track)"}});
  SchemaDims dims;
  CheckHdf5AgainstSchema(file, Nodes(), &dims);
  CheckExtraSchemaRules(file, Nodes());
  CheckCrossRules(file, dims);
}

Eigen::VectorXd ReadVector(const h5::File& file, const std::string& path) {
  const std::vector<double> v = file.ReadFloat64(path);
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

TrackFile ReadChecked(const h5::File& file) {
  TrackFile track;
  track.model_path = file.ReadString("/model/path");
  track.model_sha256 = file.ReadString("/model/sha256");
  track.video_path = file.ReadString("/video/path");
  track.video_bytes = file.ReadIntScalar("/video/bytes");
  track.video_sha256 = file.ReadString("/video/sha256");
  track.width = static_cast<int>(file.ReadIntScalar("/video/width"));
  track.height = static_cast<int>(file.ReadIntScalar("/video/height"));
  track.fps = file.ReadNumberScalar("/video/fps");
  track.shape_coefficients = ReadVector(file, "/person/coefficients/shape");
  track.color_coefficients = ReadVector(file, "/person/coefficients/color");
  if (file.Exists("/person/texture")) {
    const std::vector<float> rgb = file.ReadFloat32("/person/texture/rgb");
    track.extracted_texture = Eigen::Map<const Eigen::VectorXf>(rgb.data(), static_cast<Eigen::Index>(rgb.size()));
    for (std::int64_t v : file.ReadInt64("/person/texture/valid")) {
      track.texture_valid.push_back(static_cast<std::uint8_t>(v));
    }
  }
  track.render = ReadRenderGroup(file);
  for (std::int64_t k : file.ReadInt64("/tracking/key_frames")) track.key_frames.push_back(static_cast<int>(k));
  track.num_tracked_expression = static_cast<int>(file.ReadIntScalar("/tracking/num_tracked_expression"));
  const std::vector<std::int64_t> status = file.ReadInt64("/frames/status");
  const std::vector<std::string> notes = file.ReadStrings("/frames/notes");
  const std::vector<double> rotation = file.ReadFloat64("/frames/rotation_rad");
  const std::vector<double> translation = file.ReadFloat64("/frames/translation_mm");
  h5::DatasetInfo expression_info;
  const std::vector<double> expression = file.ReadFloat64("/frames/expression", &expression_info);
  const std::vector<double> cost = file.ReadFloat64("/frames/image_cost");
  const std::vector<std::int64_t> pixels = file.ReadInt64("/frames/visible_face_pixels");
  const std::size_t num_expression = static_cast<std::size_t>(expression_info.dims.at(1));
  track.frames.resize(status.size());
  for (std::size_t f = 0; f < status.size(); ++f) {
    TrackFrame& frame = track.frames[f];
    frame.status = static_cast<TrackStatus>(status[f]);
    frame.note = notes[f];
    frame.rotation_rad = Eigen::Vector3d(rotation[3 * f], rotation[3 * f + 1], rotation[3 * f + 2]);
    frame.translation_mm = Eigen::Vector3d(translation[3 * f], translation[3 * f + 1], translation[3 * f + 2]);
    frame.expression = Eigen::Map<const Eigen::VectorXd>(expression.data() + f * num_expression,
                                                         static_cast<Eigen::Index>(num_expression));
    frame.image_cost = cost[f];
    frame.visible_face_pixels = static_cast<int>(pixels[f]);
  }
  return track;
}

void WriteScalar(h5::File& f, const std::string& path, double v) { f.WriteFloat64(path, &v, {}); }
void WriteVector(h5::File& f, const std::string& path, const Eigen::VectorXd& v) {
  f.WriteFloat64(path, v.data(), {static_cast<std::int64_t>(v.size())});
}

// What cannot be written as the layout at all (a [F, KE] array needs the same KE in every frame; a
// fixed-length string ends at its first NUL byte): rejected before anything is written.
void CheckWritable(const TrackFile& track, const std::string& path) {
  for (std::size_t f = 0; f < track.frames.size(); ++f) {
    const TrackFrame& frame = track.frames[f];
    if (frame.expression.size() != track.frames[0].expression.size()) {
      throw FormatError(
          path, "/frames/expression",
          "the same KE in every frame (frame 0 has " + std::to_string(track.frames[0].expression.size()) + ")",
          "frame " + std::to_string(f) + " with " + std::to_string(frame.expression.size()));
    }
    if (frame.note.find('\0') != std::string::npos) {
      throw FormatError(path, "/frames/notes[" + std::to_string(f) + "]", "a note without NUL bytes",
                        "a NUL byte at offset " + std::to_string(frame.note.find('\0')));
    }
  }
}

}  // namespace

const char* TrackStatusName(TrackStatus status) {
  const int code = static_cast<int>(status);
  return code >= 0 && code < kNumStatuses ? kStatusNames[code] : "invalid";
}

TrackStatus ParseTrackStatus(const std::string& s) {
  for (int code = 0; code < kNumStatuses; ++code) {
    if (s == kStatusNames[code]) return static_cast<TrackStatus>(code);
  }
  throw FormatError("(track status)", "status", "ok, reinitialized or lost", QuotedExcerpt(s));
}

RenderParameters TrackFile::FrameRender(int f) const {
  if (f < 0 || f >= static_cast<int>(frames.size())) {
    throw std::out_of_range("TrackFile::FrameRender: frame " + std::to_string(f) + " of a track with " +
                            std::to_string(frames.size()) + " frames");
  }
  RenderParameters r = render;
  r.rotation_rad = frames[static_cast<std::size_t>(f)].rotation_rad;
  r.translation_mm = frames[static_cast<std::size_t>(f)].translation_mm;
  return r;
}

TrackFile ReadTrackFile(const std::string& path) {
  const h5::File file = h5::File::OpenRead(path);
  Check(file);
  return ReadChecked(file);
}

void ValidateTrackFile(const std::string& path) {
  const h5::File file = h5::File::OpenRead(path);
  Check(file);
}

void WriteTrackFile(const TrackFile& track, const std::string& path) {
  AtomicFile out(path);
  CheckWritable(track, path);
  {
    h5::File f = h5::File::Create(out.temp_path(), path);
    f.WriteString("/format", kTrackFormat);
    f.WriteInt32Scalar("/version/majorVersion", kTrackMajor);
    f.WriteInt32Scalar("/version/minorVersion", kTrackMinor);
    f.WriteString("/model/path", track.model_path);
    f.WriteString("/model/sha256", track.model_sha256);
    f.WriteString("/video/path", track.video_path);
    f.WriteInt64("/video/bytes", &track.video_bytes, {});
    f.WriteString("/video/sha256", track.video_sha256);
    f.WriteInt32Scalar("/video/width", track.width);
    f.WriteInt32Scalar("/video/height", track.height);
    WriteScalar(f, "/video/fps", track.fps);
    WriteVector(f, "/person/coefficients/shape", track.shape_coefficients);
    WriteVector(f, "/person/coefficients/color", track.color_coefficients);
    if (track.extracted_texture.size() > 0 || !track.texture_valid.empty()) {
      f.WriteFloat32("/person/texture/rgb", track.extracted_texture.data(),
                     {static_cast<std::int64_t>(track.extracted_texture.size())});
      f.WriteUInt8("/person/texture/valid", track.texture_valid.data(),
                   {static_cast<std::int64_t>(track.texture_valid.size())});
    }
    WriteRenderGroup(f, track.render);
    const std::vector<std::int32_t> keys(track.key_frames.begin(), track.key_frames.end());
    f.WriteInt32("/tracking/key_frames", keys.data(), {static_cast<std::int64_t>(keys.size())});
    f.WriteInt32Scalar("/tracking/num_tracked_expression", track.num_tracked_expression);
    const auto num_frames = static_cast<std::int64_t>(track.frames.size());
    const std::int64_t num_expression = track.frames.empty() ? 0 : track.frames[0].expression.size();
    std::vector<std::int32_t> status, pixels;
    std::vector<std::string> notes;
    std::vector<double> rotation, translation, expression, cost;
    for (const TrackFrame& frame : track.frames) {
      status.push_back(static_cast<std::int32_t>(frame.status));
      notes.push_back(frame.note);
      rotation.insert(rotation.end(), frame.rotation_rad.data(), frame.rotation_rad.data() + 3);
      translation.insert(translation.end(), frame.translation_mm.data(), frame.translation_mm.data() + 3);
      expression.insert(expression.end(), frame.expression.data(), frame.expression.data() + frame.expression.size());
      cost.push_back(frame.image_cost);
      pixels.push_back(frame.visible_face_pixels);
    }
    f.WriteInt32("/frames/status", status.data(), {num_frames});
    f.WriteStrings("/frames/notes", notes);
    f.WriteFloat64("/frames/rotation_rad", rotation.data(), {num_frames, 3});
    f.WriteFloat64("/frames/translation_mm", translation.data(), {num_frames, 3});
    f.WriteFloat64("/frames/expression", expression.data(), {num_frames, num_expression});
    f.WriteFloat64("/frames/image_cost", cost.data(), {num_frames});
    f.WriteInt32("/frames/visible_face_pixels", pixels.data(), {num_frames});
    f.Close();
  }
  CommitCheckedHdf5(out, [](const h5::File& written) { Check(written); });
}

nlohmann::json SummarizeTrack(const TrackFile& track) {
  nlohmann::json j;
  j["format"] = kTrackFormat;
  j["model_path"] = track.model_path;
  j["model_sha256"] = track.model_sha256;
  j["video_path"] = track.video_path;
  j["video_bytes"] = track.video_bytes;
  j["video_sha256"] = track.video_sha256;
  j["width"] = track.width;
  j["height"] = track.height;
  j["fps"] = track.fps;
  j["frames"] = track.frames.size();
  j["duration_s"] = track.fps > 0 ? static_cast<double>(track.frames.size()) / track.fps : 0.0;
  j["key_frames"] = track.key_frames;
  j["shape_coefficients"] = track.shape_coefficients.size();
  j["color_coefficients"] = track.color_coefficients.size();
  j["expression_coefficients"] = track.frames.empty() ? 0 : track.frames[0].expression.size();
  j["num_tracked_expression"] = track.num_tracked_expression;
  j["texture_vertices"] = track.texture_valid.size();
  std::size_t extracted = 0;
  for (std::uint8_t v : track.texture_valid) extracted += v != 0;
  j["texture_extracted_fraction"] =
      track.texture_valid.empty() ? 0.0 : static_cast<double>(extracted) / track.texture_valid.size();
  nlohmann::json counts = nlohmann::json::object();
  for (const char* name : kStatusNames) counts[name] = 0;
  std::vector<double> costs;  // of the frames with a fit of their own (not lost)
  for (const TrackFrame& frame : track.frames) {
    counts[TrackStatusName(frame.status)] = counts.value(TrackStatusName(frame.status), 0) + 1;
    if (frame.status != TrackStatus::kLost) costs.push_back(frame.image_cost);
  }
  j["status_counts"] = counts;
  if (costs.empty()) {
    j["image_cost"] = nullptr;
  } else {
    // Quantiles by linear interpolation between the sorted values.
    std::sort(costs.begin(), costs.end());
    const auto quantile = [&](double q) {
      const double x = q * static_cast<double>(costs.size() - 1);
      const auto lo = static_cast<std::size_t>(std::floor(x));
      const std::size_t hi = std::min(lo + 1, costs.size() - 1);
      return costs[lo] + (x - static_cast<double>(lo)) * (costs[hi] - costs[lo]);
    };
    j["image_cost"] = {
        {"min", costs.front()}, {"median", quantile(0.5)}, {"p90", quantile(0.9)}, {"max", costs.back()}};
  }
  return j;
}

}  // namespace mm
