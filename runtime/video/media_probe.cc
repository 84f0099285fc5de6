#include "runtime/video/media_probe.h"

#include <cstdlib>
#include <nlohmann/json.hpp>
#include <vector>

#include "formats/error.h"
#include "runtime/video/movie_writer.h"
#include "runtime/video/subprocess.h"

namespace mm {

namespace {

using nlohmann::json;

// ffprobe writes most numbers as strings ("2.000000", "25/1", "N/A").
double Seconds(const json& object, const char* key) {
  const auto it = object.find(key);
  if (it == object.end()) return 0;
  if (it->is_number()) return it->get<double>();
  if (!it->is_string()) return 0;
  const std::string text = it->get<std::string>();
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  return end != text.c_str() ? value : 0;
}

int Integer(const json& object, const char* key) { return static_cast<int>(Seconds(object, key)); }

std::string Text(const json& object, const char* key) {
  const auto it = object.find(key);
  return it != object.end() && it->is_string() ? it->get<std::string>() : std::string();
}

double Rate(const json& stream, const char* key) {
  const std::string text = Text(stream, key);
  const auto slash = text.find('/');
  if (slash == std::string::npos) return std::strtod(text.c_str(), nullptr);
  const double num = std::strtod(text.substr(0, slash).c_str(), nullptr);
  const double den = std::strtod(text.substr(slash + 1).c_str(), nullptr);
  return den > 0 ? num / den : 0;
}

bool IsCoverPicture(const json& stream) {
  const auto it = stream.find("disposition");
  return it != stream.end() && it->is_object() && it->value("attached_pic", 0) == 1;
}

}  // namespace

MediaInfo ProbeMedia(const std::string& path, const std::string& ffprobe, bool count_frames) {
  CheckReadableFile(path);
  std::vector<std::string> argv = {ffprobe, "-v", "error", "-print_format", "json", "-show_streams", "-show_format"};
  if (count_frames) argv.emplace_back("-count_frames");
  argv.push_back(FileUrl(path));
  const ProcessResult probe = RunProcess(argv, "ProbeMedia.ffprobe");
  if (!probe.ok()) throw FormatError(path, "media", "a file ffprobe can read", "ffprobe " + probe.Describe());
  json document;
  try {
    document = json::parse(probe.output);
  } catch (const json::exception& e) {
    throw FormatError(path, "ffprobe's output", "JSON", e.what());
  }
  MediaInfo info;
  const json format = document.value("format", json::object());
  info.duration_s = Seconds(format, "duration");
  bool have_video = false;
  bool have_audio = false;
  for (const json& stream : document.value("streams", json::array())) {
    const std::string type = Text(stream, "codec_type");
    // Streams of some containers (Matroska) carry no duration of their own: the container's then.
    const double duration_s = stream.contains("duration") ? Seconds(stream, "duration") : info.duration_s;
    if (type == "video" && !have_video && !IsCoverPicture(stream)) {
      have_video = true;
      info.video_codec = Text(stream, "codec_name");
      if (info.video_codec.empty()) info.video_codec = "unknown";
      info.pixel_format = Text(stream, "pix_fmt");
      info.width = Integer(stream, "width");
      info.height = Integer(stream, "height");
      info.fps = Rate(stream, "avg_frame_rate");
      if (info.fps <= 0) info.fps = Rate(stream, "r_frame_rate");
      info.video_duration_s = duration_s;
      info.video_start_s = Seconds(stream, "start_time");
      info.video_frames = Integer(stream, count_frames ? "nb_read_frames" : "nb_frames");
    } else if (type == "audio" && !have_audio) {
      have_audio = true;
      info.audio_codec = Text(stream, "codec_name");
      if (info.audio_codec.empty()) info.audio_codec = "unknown";
      info.audio_sample_rate_hz = Integer(stream, "sample_rate");
      info.audio_channels = Integer(stream, "channels");
      info.audio_duration_s = duration_s;
      info.audio_start_s = Seconds(stream, "start_time");
    }
  }
  if (!have_video && !have_audio) {
    throw FormatError(path, "streams", "a video or an audio stream", "none (ffprobe lists no stream)");
  }
  return info;
}

}  // namespace mm
