// The fit result (HDF5) of analysis-by-synthesis fitting (seed paper section 3.1): which model it refers to
// (path and content hash), all coefficients and rendering parameters, image size, the landmarks used, the
// extracted texture and a status. Layout: schemas/fit.md; machine-readable: schemas/fit.schema.json.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace mm {

inline constexpr const char* kFitFormat = "mm-fit";
inline constexpr int kFitMajor = 1;
inline constexpr int kFitMinor = 0;

// The imaging model of section 3.1 (the rho_i of eq. (8)).
struct RenderParameters {
  // Pose: model_from... rotation angles (radians) applied as R = Rz(roll) * Ry(yaw) * Rx(pitch), then the
  // translation; the camera looks down -z from the origin (OpenGL convention).
  Eigen::Vector3d rotation_rad = Eigen::Vector3d::Zero();         // pitch (x), yaw (y), roll (z)
  Eigen::Vector3d translation_mm = Eigen::Vector3d(0, 0, -1000);  // model origin in the camera frame
  double focal_length_px = 1000;                                  // pinhole focal length in pixels
  Eigen::Vector2d principal_point_px = Eigen::Vector2d::Zero();   // 0,0 = image centre
  Eigen::Vector3d ambient_rgb = Eigen::Vector3d::Constant(0.6);
  Eigen::Vector3d directional_rgb = Eigen::Vector3d::Constant(0.4);
  Eigen::Vector3d light_direction = Eigen::Vector3d(0, 0, 1);  // towards the light, camera frame, unit
  double specular = 0.1;                                       // Phong k_s
  double shininess = 20;                                       // Phong exponent
  double color_contrast = 1;                                   // c of the colour transform (1 = unchanged saturation)
  Eigen::Vector3d gains = Eigen::Vector3d::Ones();
  Eigen::Vector3d offsets = Eigen::Vector3d::Zero();
};

struct FitLandmark {
  int landmark_id = -1;                                // iBUG 68 index (0-based) or -1
  int vertex_id = -1;                                  // model vertex it was matched to
  Eigen::Vector2d image_px = Eigen::Vector2d::Zero();  // x right, y down, pixel centres at integers
};

struct FitFile {
  std::string model_path;
  std::string model_sha256;
  Eigen::VectorXd shape_coefficients;       // alpha (#K_shape)
  Eigen::VectorXd color_coefficients;       // beta (#K_color)
  Eigen::VectorXd expression_coefficients;  // gamma (#K_expression, may be empty)
  RenderParameters render;
  int image_width = 0, image_height = 0;
  std::vector<FitLandmark> landmarks;
  Eigen::VectorXf extracted_texture;        // #3N r,g,b per vertex (may be empty)
  std::vector<std::uint8_t> texture_valid;  // #N (empty when no texture)
  std::string status = "ok";                // "ok", "not_converged", "failed"
  std::string message;                      // human-readable detail
  double image_cost = 0;                    // final E_I per pixel
};

// Reads and validates: /format and the major version first (another major is rejected before anything
// else), then every node of schemas/fit.schema.json (presence, dtype, shape with consistent symbols, enums,
// finite values and ranges, the SHA-256 syntax, a unit light direction). Throws FormatError
// "FILE: ITEM: expected X, found Y" naming the HDF5 path.
FitFile ReadFitFile(const std::string& path);
void ValidateFitFile(const std::string& path);

// Writes atomically, then validates the written file with the same checks as ReadFitFile before it is
// renamed into place: an invalid FitFile (status not in the enum, texture_valid not #N, non-finite values,
// ...) throws FormatError naming `path` and the item, and leaves no file. /texture is written only when
// extracted_texture or texture_valid is non-empty.
void WriteFitFile(const FitFile& fit, const std::string& path);

// For mm-inspect: model, component counts, image size, landmark count, texture coverage, status, cost.
nlohmann::json SummarizeFit(const FitFile& fit);

}  // namespace mm
