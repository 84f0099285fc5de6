// A morphable model made from the ICT-FaceKit subset (../shared/data/ict-facekit, MIT licence, test data
// only): mean = the generic neutral mesh, shape components = identity_i - neutral, expression components =
// blendshape - neutral, all in one topology. Used by the tests on real face geometry and by the
// documentation images (bench/make_doc_model.cc). Absent data: Available() is false, callers skip.
#pragma once

#include <Eigen/Core>
#include <Eigen/QR>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "formats/model_file.h"

namespace mm::ict {

inline std::string Directory() { return std::string(MM_SOURCE_ROOT) + "/../shared/data/ict-facekit/FaceXModel"; }
inline bool Available() { return std::filesystem::exists(Directory() + "/generic_neutral_mesh.obj.gz"); }

// Vertex ranges of the README (0-based, inclusive ends as half-open here).
inline constexpr int kMouthSocketBegin = 11248, kEyeSocketBegin = 13294, kGumsBegin = 14062, kTeethBegin = 17039,
                     kEyeballBegin = 21451, kOverlayBegin = 24591;

// 68-point landmarks (iBUG order) of the README.
inline const std::vector<std::int32_t>& Ibug68() {
  static const std::vector<std::int32_t> ids = {
      1225, 1888, 1052, 367,  1719, 1722, 2199, 1447, 966,  3661, 4390, 3927, 3924, 2608, 3272, 4088, 3443,
      268,  493,  1914, 2044, 1401, 3615, 4240, 4114, 2734, 2509, 978,  4527, 4942, 4857, 1140, 2075, 1147,
      4269, 3360, 1507, 1542, 1537, 1528, 1518, 1511, 3742, 3751, 3756, 3721, 3725, 3732, 5708, 5695, 2081,
      0,    4275, 6200, 6213, 6346, 6461, 5518, 5957, 5841, 5702, 5711, 5533, 6216, 6207, 6470, 5517, 5966};
  return ids;
}

// Fills the parts of /reanimate a model file needs besides segments and expressions (for WriteModelFile).
inline void CompleteExtension(ModelFile* f) {
  ModelExtension& ext = *f->extension;
  ext.ibug68_vertices = Ibug68();
  ext.shape_stddev = f->shape.variance.cwiseSqrt();
  ext.color_stddev = f->color.variance.cwiseSqrt();
  if (f->expression) ext.expression_stddev = f->expression->variance.cwiseSqrt();
  ext.reference_h_phi = Eigen::Matrix2Xf::Zero(2, f->shape.num_vertices());
  ext.provenance.toolkit_version = MM_TOOLKIT_VERSION;
  ext.provenance.git_commit = "unknown";
  ext.provenance.build_time = "2026-12-13T00:00:00Z";
  ext.provenance.options_json = "{\"source\": \"ICT-FaceKit subset, bench/make_doc_model\"}";
}

struct ObjMesh {
  Eigen::Matrix3Xf vertices;  // mm
  std::vector<std::vector<int>> faces;
};

// Positions (centimetres in the file, returned in mm) and polygons of a gzip-compressed OBJ.
inline ObjMesh ReadObjGz(const std::string& path, bool with_faces) {
  if (!std::filesystem::exists(path)) throw std::runtime_error(path + ": no such file");
  const std::string command = "gzip -dc '" + path + "'";
  FILE* pipe = ::popen(command.c_str(), "r");
  if (pipe == nullptr) throw std::runtime_error(path + ": cannot run gzip");
  std::string text;
  char buffer[1 << 16];
  std::size_t got = 0;
  while ((got = std::fread(buffer, 1, sizeof(buffer), pipe)) > 0) text.append(buffer, got);
  if (::pclose(pipe) != 0) throw std::runtime_error(path + ": gzip failed");
  std::vector<float> v;
  ObjMesh mesh;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("v ", 0) == 0) {
      float x = 0, y = 0, z = 0;
      std::sscanf(line.c_str() + 2, "%f %f %f", &x, &y, &z);
      v.insert(v.end(), {10 * x, 10 * y, 10 * z});
    } else if (with_faces && line.rfind("f ", 0) == 0) {
      std::istringstream f(line.substr(2));
      std::string item;
      std::vector<int> face;
      while (f >> item) face.push_back(std::stoi(item.substr(0, item.find('/'))) - 1);
      mesh.faces.push_back(face);
    }
  }
  mesh.vertices = Eigen::Map<const Eigen::Matrix3Xf>(v.data(), 3, static_cast<Eigen::Index>(v.size() / 3));
  return mesh;
}

inline Segment SegmentOf(int v) {
  if (v < kMouthSocketBegin) return Segment::kSkin;
  if (v < kEyeSocketBegin) return Segment::kMouthInterior;
  if (v < kGumsBegin) return Segment::kSkin;            // eye sockets
  if (v < kTeethBegin) return Segment::kMouthInterior;  // gums and tongue
  if (v < kEyeballBegin) return Segment::kUpperTeeth;   // all 32 teeth (the subset does not split the jaws)
  return Segment::kEyes;
}

// Orthonormal basis of the deltas' span; coefficients of each delta in it (columns of `coords`).
inline void OrthonormalBasis(const Eigen::MatrixXf& deltas, Eigen::MatrixXf* basis, Eigen::MatrixXf* coords) {
  const Eigen::HouseholderQR<Eigen::MatrixXf> qr(deltas);
  *basis = qr.householderQ() * Eigen::MatrixXf::Identity(deltas.rows(), deltas.cols());
  *coords = basis->transpose() * deltas;
}

// The model: `num_identities` identity components, the listed expressions; triangles of the overlay
// meshes (lacrimal fluid, eye blend, occlusion, eyelashes: transparent layers in the original) dropped;
// albedo by part (skin, redder lips area is not labelled in the subset, dark mouth interior, white
// teeth and eyes) with one colour component (overall tint).
inline ModelFile MakeModel(int num_identities, const std::vector<std::string>& expressions) {
  const std::string dir = Directory();
  const ObjMesh neutral = ReadObjGz(dir + "/generic_neutral_mesh.obj.gz", true);
  const int n = static_cast<int>(neutral.vertices.cols());
  std::vector<Eigen::Vector3i> tris;
  for (const std::vector<int>& f : neutral.faces) {
    bool overlay = false;
    for (int v : f) overlay |= v >= kOverlayBegin;
    if (overlay) continue;
    for (std::size_t k = 1; k + 1 < f.size(); ++k) tris.emplace_back(f[0], f[k], f[k + 1]);
  }
  Eigen::Matrix3Xi cells(3, static_cast<int>(tris.size()));
  for (int t = 0; t < cells.cols(); ++t) cells.col(t) = tris[t];

  const Eigen::Map<const Eigen::VectorXf> mean(neutral.vertices.data(), 3 * n);
  auto deltas = [&](const std::vector<std::string>& names) {
    Eigen::MatrixXf d(3 * n, static_cast<int>(names.size()));
    for (std::size_t i = 0; i < names.size(); ++i) {
      const ObjMesh m = ReadObjGz(dir + "/" + names[i] + ".obj.gz", false);
      d.col(static_cast<int>(i)) = Eigen::Map<const Eigen::VectorXf>(m.vertices.data(), 3 * n) - mean;
    }
    return d;
  };
  ModelFile f;
  std::vector<std::string> identity_names;
  for (int i = 0; i < num_identities; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "identity%03d", i);
    identity_names.push_back(name);
  }
  Eigen::MatrixXf coords;
  f.shape.mean = mean;
  OrthonormalBasis(deltas(identity_names), &f.shape.basis, &coords);
  // Each identity file is one standard deviation: the variance along basis column j is the mean square
  // of the identity deltas' coordinates on it.
  f.shape.variance = coords.rowwise().squaredNorm() / static_cast<float>(num_identities);
  f.shape.points = neutral.vertices;
  f.shape.cells = cells;

  Eigen::Matrix3Xf albedo(3, n);
  std::vector<std::uint8_t> segments(n);
  for (int v = 0; v < n; ++v) {
    const Segment s = SegmentOf(v);
    segments[v] = static_cast<std::uint8_t>(s);
    switch (s) {
      case Segment::kMouthInterior:
        albedo.col(v) << 0.45f, 0.12f, 0.12f;
        break;
      case Segment::kUpperTeeth:
        albedo.col(v) << 0.92f, 0.9f, 0.82f;
        break;
      case Segment::kEyes:
        albedo.col(v) << 0.9f, 0.9f, 0.9f;
        break;
      default:
        albedo.col(v) << 0.78f, 0.58f, 0.48f;
        break;
    }
  }
  f.color.mean = Eigen::Map<const Eigen::VectorXf>(albedo.data(), 3 * n);
  f.color.basis = Eigen::MatrixXf::Zero(3 * n, 1);
  for (int v = 0; v < n; ++v) f.color.basis.block<3, 1>(3 * v, 0) << 1, 0.8f, 0.6f;
  f.color.basis.normalize();
  f.color.variance = Eigen::VectorXf::Constant(1, 0.01f * 3 * n);
  f.color.points = neutral.vertices;
  f.color.cells = cells;

  if (!expressions.empty()) {
    PcaBlock e;
    e.mean = Eigen::VectorXf::Zero(3 * n);
    Eigen::MatrixXf examples;
    OrthonormalBasis(deltas(expressions), &e.basis, &examples);
    e.variance = examples.rowwise().squaredNorm() / static_cast<float>(expressions.size());
    e.points = neutral.vertices;
    e.cells = cells;
    f.expression = e;
    f.extension.emplace();
    for (std::size_t i = 0; i < expressions.size(); ++i) {
      f.extension->expression_examples.push_back({expressions[i], examples.col(static_cast<int>(i))});
    }
  } else {
    f.extension.emplace();
  }
  f.extension->vertex_segments = segments;
  return f;
}

}  // namespace mm::ict
