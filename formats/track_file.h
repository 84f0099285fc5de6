// The track (HDF5) of a face through a video (seed paper section 4): the person reconstructed from one to
// three key frames (alpha, beta and the extracted texture, fixed for the whole clip), the camera and light
// of the first fit (no calibration), and per frame the rigid pose and the mouth coefficients that
// tracking found (section 4.1), with a status per frame so that a bad frame is recorded, never fatal.
// Which video and which model it belongs to (path, size and content hash of each). Layout:
// schemas/track.md; machine-readable: schemas/track.schema.json.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "formats/fit_file.h"

namespace mm {

inline constexpr const char* kTrackFormat = "mm-track";
inline constexpr int kTrackMajor = 1;
inline constexpr int kTrackMinor = 0;

// How a frame's result came about.
enum class TrackStatus : int {
  kOk = 0,             // tracked from the previous frame (or a key frame of the reconstruction)
  kReinitialized = 1,  // the fit was lost (cost jump, face leaving the image, a cut) and started anew from
                       // automatic feature points
  kLost = 2,           // no usable fit (no face found, frame unreadable): the pose and mouth are the last
                       // good frame's, and the frame must not be trusted
};
const char* TrackStatusName(TrackStatus status);     // "ok", "reinitialized", "lost"
TrackStatus ParseTrackStatus(const std::string& s);  // throws FormatError

struct TrackFrame {
  TrackStatus status = TrackStatus::kOk;
  std::string note;  // why (may be empty): "cut", "no face found", "cost 5.2 x median"
  Eigen::Vector3d rotation_rad = Eigen::Vector3d::Zero();         // pitch, yaw, roll (RenderParameters)
  Eigen::Vector3d translation_mm = Eigen::Vector3d(0, 0, -1000);  // camera frame
  Eigen::VectorXd expression;   // gamma (#K_expression): the tracked components, zeros beyond them
  double image_cost = 0;        // E_I per sample at the frame's end (>= 0)
  int visible_face_pixels = 0;  // at full resolution (>= 0)
};

struct TrackFile {
  std::string model_path;
  std::string model_sha256;  // of the model file's bytes (formats/sha256.h)
  std::string video_path;
  std::int64_t video_bytes = 0;
  std::string video_sha256;   // of the video file's bytes
  int width = 0, height = 0;  // px
  double fps = 0;             // the video's frame rate (> 0)
  // The person (fixed through the clip).
  Eigen::VectorXd shape_coefficients;       // alpha (#K_shape)
  Eigen::VectorXd color_coefficients;       // beta (#K_color)
  Eigen::VectorXf extracted_texture;        // #3N r,g,b per vertex (may be empty)
  std::vector<std::uint8_t> texture_valid;  // #N (empty when no texture)
  // The camera, light and colour transform of the first fit; each frame's pose replaces rotation_rad and
  // translation_mm.
  RenderParameters render;
  std::vector<int> key_frames;     // the frames the person was reconstructed from (0-based, ascending)
  int num_tracked_expression = 4;  // mouth components tracked per frame (the first ones of gamma), >= 0
  std::vector<TrackFrame> frames;  // one per video frame, in order

  // The full rendering parameters of frame `f`.
  RenderParameters FrameRender(int f) const;
};

// Reads and validates (/format and the major version first, then every node of schemas/track.schema.json,
// then the cross checks: frame count and status codes, key frames in range and ascending, a unit light
// direction). Throws FormatError "FILE: ITEM: expected X, found Y".
TrackFile ReadTrackFile(const std::string& path);
void ValidateTrackFile(const std::string& path);

// Writes atomically and validates the written file before it is renamed into place; an invalid TrackFile
// throws FormatError naming `path` and the item and leaves no file.
void WriteTrackFile(const TrackFile& track, const std::string& path);

// For mm-inspect: model, video, size, frames, key frames, status counts, cost quantiles.
nlohmann::json SummarizeTrack(const TrackFile& track);

}  // namespace mm
