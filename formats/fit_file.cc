#include "formats/fit_file.h"

#include <cmath>
#include <cstdio>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/hdf5_io.h"
#include "formats/render_group.h"
#include "formats/schema.h"

namespace mm {

namespace {

const nlohmann::json& Schema() { return EmbeddedSchema("fit"); }
const nlohmann::json& Nodes() { return Schema()["hdf5"]["nodes"]; }

void Check(const h5::File& file) {
  CheckFormatAndMajorVersion(file, kFitFormat, std::string("(an ") + kFitFormat + " file)",
                             Schema()["version"]["major"].get<int>());
  SchemaDims dims;
  CheckHdf5AgainstSchema(file, Nodes(), &dims);
  CheckExtraSchemaRules(file, Nodes());
}

Eigen::VectorXd ReadVector(const h5::File& file, const std::string& path) {
  const std::vector<double> v = file.ReadFloat64(path);
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

Eigen::Vector3d Read3(const h5::File& file, const std::string& path) { return ReadVector(file, path); }

FitFile ReadChecked(const h5::File& file) {
  FitFile fit;
  fit.model_path = file.ReadString("/model/path");
  fit.model_sha256 = file.ReadString("/model/sha256");
  fit.shape_coefficients = ReadVector(file, "/coefficients/shape");
  fit.color_coefficients = ReadVector(file, "/coefficients/color");
  fit.expression_coefficients = ReadVector(file, "/coefficients/expression");
  fit.render = ReadRenderGroup(file);
  fit.image_width = static_cast<int>(file.ReadIntScalar("/image/width"));
  fit.image_height = static_cast<int>(file.ReadIntScalar("/image/height"));
  const std::vector<std::int64_t> landmark_ids = file.ReadInt64("/landmarks/landmark_id");
  const std::vector<std::int64_t> vertex_ids = file.ReadInt64("/landmarks/vertex_id");
  const std::vector<double> image_px = file.ReadFloat64("/landmarks/image_px");
  for (std::size_t i = 0; i < landmark_ids.size(); ++i) {
    FitLandmark l;
    l.landmark_id = static_cast<int>(landmark_ids[i]);
    l.vertex_id = static_cast<int>(vertex_ids[i]);
    l.image_px = Eigen::Vector2d(image_px[2 * i], image_px[2 * i + 1]);
    fit.landmarks.push_back(l);
  }
  if (file.Exists("/texture")) {
    const std::vector<float> rgb = file.ReadFloat32("/texture/rgb");
    fit.extracted_texture = Eigen::Map<const Eigen::VectorXf>(rgb.data(), static_cast<Eigen::Index>(rgb.size()));
    for (std::int64_t v : file.ReadInt64("/texture/valid")) fit.texture_valid.push_back(static_cast<std::uint8_t>(v));
  }
  fit.status = file.ReadString("/status/code");
  fit.message = file.ReadString("/status/message");
  fit.image_cost = file.ReadNumberScalar("/status/image_cost");
  return fit;
}

void Write3(h5::File& f, const std::string& path, const Eigen::Vector3d& v) { f.WriteFloat64(path, v.data(), {3}); }
void WriteScalar(h5::File& f, const std::string& path, double v) { f.WriteFloat64(path, &v, {}); }
void WriteVector(h5::File& f, const std::string& path, const Eigen::VectorXd& v) {
  f.WriteFloat64(path, v.data(), {static_cast<std::int64_t>(v.size())});
}

}  // namespace

RenderParameters ReadRenderGroup(const h5::File& file) {
  RenderParameters r;
  r.rotation_rad = Read3(file, "/render/rotation_rad");
  r.translation_mm = Read3(file, "/render/translation_mm");
  r.focal_length_px = file.ReadNumberScalar("/render/focal_length_px");
  r.principal_point_px = Eigen::Vector2d(ReadVector(file, "/render/principal_point_px"));
  r.ambient_rgb = Read3(file, "/render/ambient_rgb");
  r.directional_rgb = Read3(file, "/render/directional_rgb");
  r.light_direction = Read3(file, "/render/light_direction");
  r.specular = file.ReadNumberScalar("/render/specular");
  r.shininess = file.ReadNumberScalar("/render/shininess");
  r.color_contrast = file.ReadNumberScalar("/render/color_contrast");
  r.gains = Read3(file, "/render/gains");
  r.offsets = Read3(file, "/render/offsets");
  return r;
}

void WriteRenderGroup(h5::File& f, const RenderParameters& r) {
  Write3(f, "/render/rotation_rad", r.rotation_rad);
  Write3(f, "/render/translation_mm", r.translation_mm);
  WriteScalar(f, "/render/focal_length_px", r.focal_length_px);
  f.WriteFloat64("/render/principal_point_px", r.principal_point_px.data(), {2});
  Write3(f, "/render/ambient_rgb", r.ambient_rgb);
  Write3(f, "/render/directional_rgb", r.directional_rgb);
  Write3(f, "/render/light_direction", r.light_direction);
  WriteScalar(f, "/render/specular", r.specular);
  WriteScalar(f, "/render/shininess", r.shininess);
  WriteScalar(f, "/render/color_contrast", r.color_contrast);
  Write3(f, "/render/gains", r.gains);
  Write3(f, "/render/offsets", r.offsets);
}

FitFile ReadFitFile(const std::string& path) {
  const h5::File file = h5::File::OpenRead(path);
  Check(file);
  return ReadChecked(file);
}

void ValidateFitFile(const std::string& path) {
  const h5::File file = h5::File::OpenRead(path);
  Check(file);
}

void WriteFitFile(const FitFile& fit, const std::string& path) {
  AtomicFile out(path);
  {
    h5::File f = h5::File::Create(out.temp_path(), path);
    f.WriteString("/format", kFitFormat);
    f.WriteInt32Scalar("/version/majorVersion", kFitMajor);
    f.WriteInt32Scalar("/version/minorVersion", kFitMinor);
    f.WriteString("/model/path", fit.model_path);
    f.WriteString("/model/sha256", fit.model_sha256);
    WriteVector(f, "/coefficients/shape", fit.shape_coefficients);
    WriteVector(f, "/coefficients/color", fit.color_coefficients);
    WriteVector(f, "/coefficients/expression", fit.expression_coefficients);
    WriteRenderGroup(f, fit.render);
    f.WriteInt32Scalar("/image/width", fit.image_width);
    f.WriteInt32Scalar("/image/height", fit.image_height);
    std::vector<std::int32_t> landmark_ids, vertex_ids;
    std::vector<double> image_px;
    for (const FitLandmark& l : fit.landmarks) {
      landmark_ids.push_back(l.landmark_id);
      vertex_ids.push_back(l.vertex_id);
      image_px.push_back(l.image_px.x());
      image_px.push_back(l.image_px.y());
    }
    const auto count = static_cast<std::int64_t>(fit.landmarks.size());
    f.WriteInt32("/landmarks/landmark_id", landmark_ids.data(), {count});
    f.WriteInt32("/landmarks/vertex_id", vertex_ids.data(), {count});
    f.WriteFloat64("/landmarks/image_px", image_px.data(), {count, 2});
    if (fit.extracted_texture.size() > 0 || !fit.texture_valid.empty()) {
      f.WriteFloat32("/texture/rgb", fit.extracted_texture.data(),
                     {static_cast<std::int64_t>(fit.extracted_texture.size())});
      f.WriteUInt8("/texture/valid", fit.texture_valid.data(), {static_cast<std::int64_t>(fit.texture_valid.size())});
    }
    f.WriteString("/status/code", fit.status);
    f.WriteString("/status/message", fit.message);
    f.WriteFloat64("/status/image_cost", &fit.image_cost, {});
    f.Close();
  }
  CommitCheckedHdf5(out, [](const h5::File& written) { Check(written); });
}

nlohmann::json SummarizeFit(const FitFile& fit) {
  nlohmann::json j;
  j["format"] = kFitFormat;
  j["model_path"] = fit.model_path;
  j["model_sha256"] = fit.model_sha256;
  j["shape_coefficients"] = fit.shape_coefficients.size();
  j["color_coefficients"] = fit.color_coefficients.size();
  j["expression_coefficients"] = fit.expression_coefficients.size();
  j["image_width"] = fit.image_width;
  j["image_height"] = fit.image_height;
  j["landmarks"] = fit.landmarks.size();
  j["focal_length_px"] = fit.render.focal_length_px;
  j["rotation_rad"] = {fit.render.rotation_rad.x(), fit.render.rotation_rad.y(), fit.render.rotation_rad.z()};
  j["translation_mm"] = {fit.render.translation_mm.x(), fit.render.translation_mm.y(), fit.render.translation_mm.z()};
  j["texture_vertices"] = fit.texture_valid.size();
  std::size_t extracted = 0;
  for (std::uint8_t v : fit.texture_valid) extracted += v != 0;
  j["texture_extracted_fraction"] =
      fit.texture_valid.empty() ? 0.0 : static_cast<double>(extracted) / fit.texture_valid.size();
  j["status"] = fit.status;
  j["message"] = fit.message;
  j["image_cost"] = fit.image_cost;
  return j;
}

}  // namespace mm
