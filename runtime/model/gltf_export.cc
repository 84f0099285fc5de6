#include "runtime/model/gltf_export.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/options.h"

namespace mm {

namespace {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "the GLB writer copies floats as stored: little-endian");

// glTF 2.0 constants (specification sections 3.6 and 4.4: binary container, accessor types, buffer targets).
constexpr std::uint32_t kGlbMagic = 0x46546C67;  // "glTF"
constexpr std::uint32_t kGlbVersion = 2;
constexpr std::uint32_t kChunkJson = 0x4E4F534A;  // "JSON"
constexpr std::uint32_t kChunkBin = 0x004E4942;   // "BIN\0"
constexpr int kFloat = 5126, kUnsignedShort = 5123, kUnsignedInt = 5125;
constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;
constexpr int kTriangles = 4;
constexpr float kMetresPerMm = 0.001f;

// The sRGB transfer function inverted (IEC 61966-2-1): display value 0..1 to linear.
float SrgbToLinear(float c) {
  c = std::min(1.0f, std::max(0.0f, c));
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

// The binary chunk and the JSON arrays that describe it: one buffer view per accessor, each 4-byte aligned.
class BinaryBuilder {
 public:
  // A VEC3 float accessor of `data` (3 by #N), with min and max (required for POSITION, also in targets).
  int AddVec3(const Eigen::Matrix3Xf& data, bool with_bounds) {
    const int view = AddView(data.data(), sizeof(float) * static_cast<std::size_t>(data.size()), kArrayBuffer);
    nlohmann::json a = {{"bufferView", view}, {"componentType", kFloat}, {"count", data.cols()}, {"type", "VEC3"}};
    if (with_bounds) {
      const Eigen::Vector3f lo = data.rowwise().minCoeff(), hi = data.rowwise().maxCoeff();
      a["min"] = nlohmann::json::array({lo.x(), lo.y(), lo.z()});
      a["max"] = nlohmann::json::array({hi.x(), hi.y(), hi.z()});
    }
    return Push(std::move(a));
  }

  // The triangle indices as unsigned shorts when every index fits, else unsigned ints.
  int AddIndices(const Eigen::Matrix3Xi& triangles, int num_vertices) {
    const bool small = num_vertices <= 65535;
    const std::size_t count = static_cast<std::size_t>(triangles.size());
    int view = 0;
    if (small) {
      std::vector<std::uint16_t> idx(count);
      for (std::size_t i = 0; i < count; ++i) idx[i] = static_cast<std::uint16_t>(triangles.data()[i]);
      view = AddView(idx.data(), sizeof(std::uint16_t) * count, kElementArrayBuffer);
    } else {
      std::vector<std::uint32_t> idx(count);
      for (std::size_t i = 0; i < count; ++i) idx[i] = static_cast<std::uint32_t>(triangles.data()[i]);
      view = AddView(idx.data(), sizeof(std::uint32_t) * count, kElementArrayBuffer);
    }
    const int lo = count == 0 ? 0 : triangles.minCoeff(), hi = count == 0 ? 0 : triangles.maxCoeff();
    return Push({{"bufferView", view},
                 {"componentType", small ? kUnsignedShort : kUnsignedInt},
                 {"count", count},
                 {"type", "SCALAR"},
                 {"min", nlohmann::json::array({lo})},
                 {"max", nlohmann::json::array({hi})}});
  }

  const std::string& bytes() const { return bin_; }
  nlohmann::json& views() { return views_; }
  nlohmann::json& accessors() { return accessors_; }

 private:
  int AddView(const void* data, std::size_t size, int target) {
    bin_.resize((bin_.size() + 3) / 4 * 4, '\0');
    const std::size_t offset = bin_.size();
    bin_.append(static_cast<const char*>(data), size);
    views_.push_back({{"buffer", 0}, {"byteOffset", offset}, {"byteLength", size}, {"target", target}});
    return static_cast<int>(views_.size()) - 1;
  }
  int Push(nlohmann::json accessor) {
    accessors_.push_back(std::move(accessor));
    return static_cast<int>(accessors_.size()) - 1;
  }

  std::string bin_;
  nlohmann::json views_ = nlohmann::json::array(), accessors_ = nlohmann::json::array();
};

void AppendU32(std::string* out, std::uint32_t v) {
  char b[4];
  std::memcpy(b, &v, 4);
  out->append(b, 4);
}

// The container: 12-byte header, the JSON chunk padded with spaces, the BIN chunk padded with zeros.
std::string Container(const std::string& json_text, const std::string& bin) {
  std::string json = json_text;
  json.resize((json.size() + 3) / 4 * 4, ' ');
  std::string padded_bin = bin;
  padded_bin.resize((padded_bin.size() + 3) / 4 * 4, '\0');
  const std::size_t total = 12 + 8 + json.size() + (padded_bin.empty() ? 0 : 8 + padded_bin.size());
  if (total > std::numeric_limits<std::uint32_t>::max()) {
    throw OptionsError("glTF export: the file would have " + std::to_string(total) +
                       " bytes; a GLB holds at most 4 GiB (fewer morph targets)");
  }
  std::string out;
  out.reserve(total);
  AppendU32(&out, kGlbMagic);
  AppendU32(&out, kGlbVersion);
  AppendU32(&out, static_cast<std::uint32_t>(total));
  AppendU32(&out, static_cast<std::uint32_t>(json.size()));
  AppendU32(&out, kChunkJson);
  out += json;
  if (!padded_bin.empty()) {
    AppendU32(&out, static_cast<std::uint32_t>(padded_bin.size()));
    AppendU32(&out, kChunkBin);
    out += padded_bin;
  }
  return out;
}

void CheckSizes(const Instance& instance, const Eigen::Matrix3Xi& triangles,
                const std::vector<GltfMorphTarget>& targets) {
  const Eigen::Index n = instance.vertices.cols();
  if (n == 0) throw OptionsError("glTF export: the instance has no vertices");
  if (instance.albedo.cols() != n) {
    throw OptionsError("glTF export: albedo has " + std::to_string(instance.albedo.cols()) + " columns, vertices " +
                       std::to_string(n));
  }
  if (!instance.vertices.allFinite()) throw OptionsError("glTF export: the instance has a non-finite vertex");
  if (triangles.size() > 0 && (triangles.minCoeff() < 0 || triangles.maxCoeff() >= n)) {
    throw OptionsError("glTF export: a triangle index is outside 0.." + std::to_string(n - 1));
  }
  for (const GltfMorphTarget& t : targets) {
    if (t.position_delta_mm.cols() != n || !t.position_delta_mm.allFinite()) {
      throw OptionsError("glTF export: morph target \"" + t.name + "\" has " +
                         std::to_string(t.position_delta_mm.cols()) + " finite columns expected " + std::to_string(n));
    }
  }
}

// delta = sigma_k times column k of `basis` (3N by K), as 3 by N.
Eigen::Matrix3Xf ComponentDelta(const RowMatrixXf& basis, const Eigen::VectorXf& stddev, int k) {
  const Eigen::VectorXf column = basis.col(k) * stddev[k];
  return Eigen::Map<const Eigen::Matrix3Xf>(column.data(), 3, column.size() / 3);
}

// The target names as the one list mesh.extras.targetNames holds, and the JSON of the targets.
nlohmann::json MeshJson(const Instance& instance, const Eigen::Matrix3Xi& triangles,
                        const std::vector<GltfMorphTarget>& targets, const GltfExportOptions& options,
                        BinaryBuilder* bin) {
  const Eigen::Matrix3Xf positions = instance.vertices * kMetresPerMm;
  Eigen::Matrix3Xf normals;
  ComputeVertexNormals(instance.vertices, triangles, &normals);
  Eigen::Matrix3Xf colors(3, instance.albedo.cols());
  for (Eigen::Index v = 0; v < colors.cols(); ++v) {
    for (int c = 0; c < 3; ++c) colors(c, v) = SrgbToLinear(instance.albedo(c, v));
  }
  nlohmann::json attributes = {{"POSITION", bin->AddVec3(positions, true)},
                               {"NORMAL", bin->AddVec3(normals, false)},
                               {"COLOR_0", bin->AddVec3(colors, false)}};
  nlohmann::json primitive = {{"attributes", attributes},
                              {"indices", bin->AddIndices(triangles, static_cast<int>(positions.cols()))},
                              {"material", 0},
                              {"mode", kTriangles}};
  nlohmann::json json_targets = nlohmann::json::array(), names = nlohmann::json::array(),
                 weights = nlohmann::json::array();
  Eigen::Matrix3Xf moved, moved_normals;
  for (const GltfMorphTarget& t : targets) {
    nlohmann::json target = {{"POSITION", bin->AddVec3(t.position_delta_mm * kMetresPerMm, true)}};
    if (options.normal_deltas) {
      moved = instance.vertices + t.position_delta_mm;
      ComputeVertexNormals(moved, triangles, &moved_normals);
      target["NORMAL"] = bin->AddVec3(moved_normals - normals, false);
    }
    json_targets.push_back(std::move(target));
    names.push_back(t.name);
    weights.push_back(0);
  }
  nlohmann::json mesh = {{"name", "face"}};
  if (!targets.empty()) {
    primitive["targets"] = std::move(json_targets);
    mesh["weights"] = std::move(weights);
    mesh["extras"] = {{"targetNames", std::move(names)}};
  }
  mesh["primitives"] = nlohmann::json::array({std::move(primitive)});
  return mesh;
}

}  // namespace

void GltfExportOptions::Check() const {
  const OptionChecker check("GltfExportOptions");
  check.Require(expression_components >= -1, "expression_components", expression_components,
                "must be >= 0 (or -1 for all)");
  check.Require(identity_components >= 0, "identity_components", identity_components, "must be >= 0");
}

std::vector<GltfMorphTarget> ModelMorphTargets(const MorphableModel& model, const GltfExportOptions& options) {
  options.Check();
  const int num_expression = options.expression_components < 0 ? model.num_expression() : options.expression_components;
  if (num_expression > model.num_expression()) {
    throw OptionsError("expression components: " + std::to_string(num_expression) + " asked for, the model has " +
                       std::to_string(model.num_expression()));
  }
  if (options.identity_components > model.num_shape()) {
    throw OptionsError("identity components: " + std::to_string(options.identity_components) +
                       " asked for, the model has " + std::to_string(model.num_shape()));
  }
  std::vector<GltfMorphTarget> targets;
  if (options.expression_examples && model.num_expression() > 0) {
    for (const std::string& label : model.ExpressionLabels()) {
      const Eigen::VectorXf offset = model.expression_basis() * model.ExpressionCoefficients(label);
      targets.push_back({label, Eigen::Map<const Eigen::Matrix3Xf>(offset.data(), 3, model.num_vertices())});
    }
  }
  for (int k = 0; k < num_expression; ++k) {
    targets.push_back(
        {"expression_" + std::to_string(k), ComponentDelta(model.expression_basis(), model.expression_stddev(), k)});
  }
  for (int k = 0; k < options.identity_components; ++k) {
    targets.push_back({"identity_" + std::to_string(k), ComponentDelta(model.shape_basis(), model.shape_stddev(), k)});
  }
  std::set<std::string> seen;
  for (const GltfMorphTarget& t : targets) {
    if (!seen.insert(t.name).second) {
      throw OptionsError("morph target name \"" + t.name +
                         "\" is used twice (an expression label equal to a "
                         "component's name); export without the examples or rename the label");
    }
  }
  return targets;
}

std::string EncodeGlb(const Instance& instance, const Eigen::Matrix3Xi& triangles,
                      const std::vector<GltfMorphTarget>& targets, const GltfExportOptions& options) {
  options.Check();
  CheckSizes(instance, triangles, targets);
  BinaryBuilder bin;
  nlohmann::json mesh = MeshJson(instance, triangles, targets, options, &bin);
  nlohmann::json doc;
  doc["asset"] = {{"version", "2.0"},
                  {"generator", options.generator},
                  {"extras",
                   {{"units", "metres (the model's millimetres times 0.001)"},
                    {"frame", "the model frame: +Y up, +Z out of the face (towards a frontal camera)"},
                    {"morphTargetWeights",
                     "expression examples: weight 1 adds the example's expression; expression_k, identity_k: "
                     "weight 1 = +1 standard deviation of component k"}}}};
  doc["scene"] = 0;
  doc["scenes"] = nlohmann::json::array({nlohmann::json{{"nodes", nlohmann::json::array({0})}}});
  doc["nodes"] = nlohmann::json::array({nlohmann::json{{"name", "face"}, {"mesh", 0}}});
  doc["meshes"] = nlohmann::json::array({std::move(mesh)});
  nlohmann::json pbr = {{"baseColorFactor", nlohmann::json::array({1.0, 1.0, 1.0, 1.0})},
                        {"metallicFactor", 0.0},
                        {"roughnessFactor", 0.8}};
  doc["materials"] = nlohmann::json::array(
      {nlohmann::json{{"name", "albedo"}, {"doubleSided", true}, {"pbrMetallicRoughness", std::move(pbr)}}});
  doc["accessors"] = std::move(bin.accessors());
  doc["bufferViews"] = std::move(bin.views());
  doc["buffers"] = nlohmann::json::array({nlohmann::json{{"byteLength", bin.bytes().size()}}});
  return Container(doc.dump(), bin.bytes());
}

void WriteGlb(const MorphableModel& model, const Instance& instance, const GltfExportOptions& options,
              const std::string& path) {
  const std::vector<GltfMorphTarget> targets = ModelMorphTargets(model, options);
  WriteFileAtomically(path, EncodeGlb(instance, model.triangles(), targets, options));
}

}  // namespace mm
