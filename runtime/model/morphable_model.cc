#include "runtime/model/morphable_model.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <sstream>

#include "formats/error.h"
#include "formats/units.h"

namespace mm {

namespace {

std::string Str(long long v) { return std::to_string(v); }

bool AllFinite(const Eigen::Ref<const Eigen::MatrixXf>& m) { return m.allFinite(); }

// Checks one PCA block against the vertex count; `name` is "/shape", "/color" or "/expression".
void CheckBlock(const PcaBlock& block, int num_vertices, const std::string& name, const std::string& source) {
  const long long rows = 3LL * num_vertices;
  if (block.mean.size() != rows) {
    throw FormatError(source, name + "/model/mean", Str(rows) + " values (3 per vertex)", Str(block.mean.size()));
  }
  if (block.basis.rows() != rows) {
    throw FormatError(source, name + "/model/pcaBasis", Str(rows) + " rows", Str(block.basis.rows()));
  }
  if (block.variance.size() != block.basis.cols()) {
    throw FormatError(source, name + "/model/pcaVariance", Str(block.basis.cols()) + " values (one per column)",
                      Str(block.variance.size()));
  }
  if (!AllFinite(block.mean)) throw FormatError(source, name + "/model/mean", "finite values", "NaN or infinity");
  if (!AllFinite(block.basis)) {
    throw FormatError(source, name + "/model/pcaBasis", "finite values", "NaN or infinity");
  }
  for (int i = 0; i < block.variance.size(); ++i) {
    if (!(block.variance[i] >= 0) || !std::isfinite(block.variance[i])) {
      std::ostringstream found;
      found << block.variance[i] << " at index " << i;
      throw FormatError(source, name + "/model/pcaVariance", "finite non-negative variances", found.str());
    }
  }
}

Eigen::VectorXf Stddev(const Eigen::VectorXf& variance) { return variance.array().sqrt().matrix(); }

// SplitMix64: a tiny, fully specified generator so seeds give the same numbers everywhere.
struct SplitMix64 {
  std::uint64_t state;
  std::uint64_t Next() {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  double Uniform() { return (static_cast<double>(Next() >> 11) + 0.5) * (1.0 / 9007199254740992.0); }  // (0,1)
  double Normal() {
    const double u1 = Uniform(), u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
  }
};

void CheckSize(const Eigen::VectorXf& v, int expected, const char* field) {
  if (v.size() != 0 && v.size() != expected) {
    throw OptionsError(std::string("coefficients.") + field + ": has " + Str(v.size()) +
                       " values; must be empty or have the model's " + Str(expected));
  }
  if (!v.allFinite()) throw OptionsError(std::string("coefficients.") + field + ": contains NaN or infinity");
}

// out = mean + basis * c, c possibly empty (= zeros).
void Affine(const Eigen::VectorXf& mean, const RowMatrixXf& basis, const Eigen::VectorXf& c,
            Eigen::Map<Eigen::VectorXf> out) {
  if (c.size() == 0 || basis.cols() == 0) {
    out = mean;
  } else {
    out.noalias() = mean + basis * c;
  }
}

}  // namespace

MorphableModel::MorphableModel(const ModelFile& file, const std::string& source) {
  num_vertices_ = file.shape.num_vertices();
  if (num_vertices_ < 3 || file.shape.mean.size() % 3 != 0) {
    throw FormatError(source, "/shape/model/mean", "3 values per vertex for at least 3 vertices",
                      Str(file.shape.mean.size()) + " values");
  }
  CheckBlock(file.shape, num_vertices_, "/shape", source);
  CheckBlock(file.color, num_vertices_, "/color", source);
  if (file.expression) CheckBlock(*file.expression, num_vertices_, "/expression", source);

  triangles_ = file.shape.cells;
  if (triangles_.cols() == 0) throw FormatError(source, "/shape/representer/cells", "at least one triangle", "none");
  for (int t = 0; t < triangles_.cols(); ++t) {
    for (int k = 0; k < 3; ++k) {
      const int v = triangles_(k, t);
      if (v < 0 || v >= num_vertices_) {
        throw FormatError(source, "/shape/representer/cells", "vertex ids in 0.." + Str(num_vertices_ - 1),
                          Str(v) + " in triangle " + Str(t));
      }
    }
  }

  shape_mean_ = file.shape.mean;
  shape_basis_ = file.shape.basis;
  shape_stddev_ = Stddev(file.shape.variance);
  color_mean_ = file.color.mean;
  color_basis_ = file.color.basis;
  color_stddev_ = Stddev(file.color.variance);
  if (file.expression) {
    shape_mean_ += file.expression->mean;
    expression_basis_ = file.expression->basis;
    expression_stddev_ = Stddev(file.expression->variance);
  } else {
    expression_basis_.resize(3 * num_vertices_, 0);
  }

  vertex_segments_.assign(num_vertices_, static_cast<std::uint8_t>(Segment::kSkin));
  if (file.extension) {
    const ModelExtension& ext = *file.extension;
    if (!ext.vertex_segments.empty()) {
      if (static_cast<int>(ext.vertex_segments.size()) != num_vertices_) {
        throw FormatError(source, "/reanimate/vertex_segments", Str(num_vertices_) + " labels (one per vertex)",
                          Str(ext.vertex_segments.size()));
      }
      for (int v = 0; v < num_vertices_; ++v) {
        if (ext.vertex_segments[v] >= kNumSegments) {
          throw FormatError(source, "/reanimate/vertex_segments", "labels 0.." + Str(kNumSegments - 1),
                            Str(ext.vertex_segments[v]) + " at vertex " + Str(v));
        }
      }
      vertex_segments_ = ext.vertex_segments;
    }
    std::set<std::string> seen;
    for (const mm::ExpressionExample& example : ext.expression_examples) {
      if (!seen.insert(example.label).second) {
        throw FormatError(source, "/reanimate/expression_examples", "unique labels", "\"" + example.label + "\" twice");
      }
      if (example.coefficients.size() != num_expression()) {
        throw FormatError(source, "/reanimate/expression_examples/" + example.label,
                          Str(num_expression()) + " coefficients", Str(example.coefficients.size()));
      }
      if (!example.coefficients.allFinite()) {
        throw FormatError(source, "/reanimate/expression_examples/" + example.label, "finite values",
                          "NaN or infinity");
      }
      expression_labels_.push_back(example.label);
      expression_examples_.push_back(example.coefficients);
    }
    if (!ext.ibug68_vertices.empty()) {
      if (ext.ibug68_vertices.size() != 68) {
        throw FormatError(source, "/reanimate/ibug68_vertices", "68 entries", Str(ext.ibug68_vertices.size()));
      }
      for (int i = 0; i < 68; ++i) {
        const int v = ext.ibug68_vertices[i];
        if (v < -1 || v >= num_vertices_) {
          throw FormatError(source, "/reanimate/ibug68_vertices", "-1 or vertex ids in 0.." + Str(num_vertices_ - 1),
                            Str(v) + " at iBUG point " + Str(i));
        }
        ibug68_vertices_[i] = v;
      }
    }
  }
  landmarks_ = file.landmarks;

  // Vertex -> triangle adjacency (CSR), used for per-vertex normals and their derivatives.
  vertex_triangle_offsets_.assign(num_vertices_ + 1, 0);
  for (int t = 0; t < triangles_.cols(); ++t) {
    for (int k = 0; k < 3; ++k) ++vertex_triangle_offsets_[triangles_(k, t) + 1];
  }
  for (int v = 0; v < num_vertices_; ++v) vertex_triangle_offsets_[v + 1] += vertex_triangle_offsets_[v];
  vertex_triangles_.resize(vertex_triangle_offsets_[num_vertices_]);
  std::vector<int> fill(vertex_triangle_offsets_.begin(), vertex_triangle_offsets_.end() - 1);
  for (int t = 0; t < triangles_.cols(); ++t) {
    for (int k = 0; k < 3; ++k) vertex_triangles_[fill[triangles_(k, t)]++] = t;
  }
}

int MorphableModel::num_ibug68_known() const {
  return static_cast<int>(
      std::count_if(ibug68_vertices_.begin(), ibug68_vertices_.end(), [](int v) { return v >= 0; }));
}

void MorphableModel::SetIbug68Vertices(const std::vector<int>& vertices) {
  if (vertices.size() != 68)
    throw OptionsError("ibug68_vertices: has " + Str(vertices.size()) + " entries; must have 68");
  for (std::size_t i = 0; i < vertices.size(); ++i) {
    if (vertices[i] < -1 || vertices[i] >= num_vertices_) {
      throw OptionsError("ibug68_vertices[" + Str(i) + "]: is " + Str(vertices[i]) + "; must be -1 or in 0.." +
                         Str(num_vertices_ - 1));
    }
  }
  ibug68_vertices_ = vertices;
}

int MorphableModel::NearestVertexOfLandmark(const std::string& landmark_id) const {
  for (const ModelLandmark& landmark : landmarks_) {
    if (landmark.id != landmark_id) continue;
    int best = 0;
    float best_d2 = std::numeric_limits<float>::infinity();
    for (int v = 0; v < num_vertices_; ++v) {
      const float d2 = (shape_mean_.segment<3>(3 * v) - landmark.coordinates).squaredNorm();
      if (d2 < best_d2) best_d2 = d2, best = v;
    }
    return best;
  }
  throw OptionsError("landmark \"" + landmark_id + "\": not among the model's " + Str(landmarks_.size()) +
                     " landmarks");
}

void MorphableModel::CheckCoefficients(const Coefficients& c) const {
  CheckSize(c.shape, num_shape(), "shape");
  CheckSize(c.color, num_color(), "color");
  CheckSize(c.expression, num_expression(), "expression");
}

Instance MorphableModel::ComputeInstance(const Coefficients& coefficients) const {
  Instance out;
  ComputeInstance(coefficients, &out);
  return out;
}

void MorphableModel::ComputeInstance(const Coefficients& c, Instance* out) const {
  CheckCoefficients(c);
  out->vertices.resize(3, num_vertices_);
  out->albedo.resize(3, num_vertices_);
  Eigen::Map<Eigen::VectorXf> s(out->vertices.data(), 3 * num_vertices_);
  Affine(shape_mean_, shape_basis_, c.shape, s);
  if (c.expression.size() != 0 && num_expression() > 0) s.noalias() += expression_basis_ * c.expression;
  Affine(color_mean_, color_basis_, c.color, Eigen::Map<Eigen::VectorXf>(out->albedo.data(), 3 * num_vertices_));
}

InstanceSubset MorphableModel::ComputeInstanceSubset(const Coefficients& c, const std::vector<int>& vertex_ids) const {
  CheckCoefficients(c);
  InstanceSubset out;
  out.vertex_ids = vertex_ids;
  const int n = static_cast<int>(vertex_ids.size());
  out.vertices.resize(3, n);
  out.albedo.resize(3, n);
  for (int j = 0; j < n; ++j) {
    const int v = vertex_ids[j];
    if (v < 0 || v >= num_vertices_) {
      throw OptionsError("vertex_ids[" + Str(j) + "]: is " + Str(v) + "; must be in 0.." + Str(num_vertices_ - 1));
    }
    Eigen::Vector3f p = shape_mean_.segment<3>(3 * v);
    if (c.shape.size() != 0) p.noalias() += shape_basis_.middleRows<3>(3 * v) * c.shape;
    if (c.expression.size() != 0 && num_expression() > 0) {
      p.noalias() += expression_basis_.middleRows<3>(3 * v) * c.expression;
    }
    out.vertices.col(j) = p;
    Eigen::Vector3f a = color_mean_.segment<3>(3 * v);
    if (c.color.size() != 0) a.noalias() += color_basis_.middleRows<3>(3 * v) * c.color;
    out.albedo.col(j) = a;
  }
  return out;
}

Coefficients MorphableModel::Neutral(const Coefficients& c) const {
  Coefficients out = c;
  out.expression = Eigen::VectorXf::Zero(num_expression());
  return out;
}

Coefficients MorphableModel::WithExpression(const Coefficients& c, const Eigen::VectorXf& gamma) const {
  CheckSize(gamma, num_expression(), "expression");
  Coefficients out = c;
  out.expression = gamma.size() == 0 ? Eigen::VectorXf::Zero(num_expression()) : gamma;
  return out;
}

Coefficients MorphableModel::WithExpression(const Coefficients& c, const std::string& label) const {
  return WithExpression(c, ExpressionCoefficients(label));
}

std::vector<std::string> MorphableModel::ExpressionLabels() const { return expression_labels_; }

const Eigen::VectorXf& MorphableModel::ExpressionCoefficients(const std::string& label) const {
  for (std::size_t i = 0; i < expression_labels_.size(); ++i) {
    if (expression_labels_[i] == label) return expression_examples_[i];
  }
  std::string known;
  for (const std::string& l : expression_labels_) known += (known.empty() ? "" : ", ") + l;
  throw OptionsError("expression label: \"" + label +
                     "\" is not in the model; known labels: " + (known.empty() ? "(none)" : known));
}

MorphableModel MorphableModel::Personalized(const Coefficients& identity, const Eigen::Matrix3Xf* albedo,
                                            int num_expression) const {
  CheckCoefficients(identity);
  if (albedo != nullptr && albedo->cols() != num_vertices_) {
    throw OptionsError("albedo: has " + Str(albedo->cols()) + " columns; the model has " + Str(num_vertices_) +
                       " vertices");
  }
  const int k = num_expression < 0 ? this->num_expression() : std::min(num_expression, this->num_expression());
  Coefficients neutral = identity;
  if (neutral.expression.size() != 0) neutral.expression.head(k).setZero();
  MorphableModel person = *this;
  const Instance instance = ComputeInstance(neutral);
  person.shape_mean_ = Eigen::Map<const Eigen::VectorXf>(instance.vertices.data(), 3 * num_vertices_);
  person.color_mean_ = albedo != nullptr ? Eigen::Map<const Eigen::VectorXf>(albedo->data(), 3 * num_vertices_)
                                         : Eigen::Map<const Eigen::VectorXf>(instance.albedo.data(), 3 * num_vertices_);
  person.shape_basis_.resize(3 * num_vertices_, 0);
  person.color_basis_.resize(3 * num_vertices_, 0);
  person.shape_stddev_.resize(0);
  person.color_stddev_.resize(0);
  person.expression_basis_ = expression_basis_.leftCols(k);
  person.expression_stddev_ = expression_stddev_.head(k);
  for (Eigen::VectorXf& example : person.expression_examples_) example = Eigen::VectorXf(example.head(k));
  return person;
}

Coefficients MorphableModel::RandomCoefficients(std::uint64_t seed, float scale, bool with_expression) const {
  SplitMix64 rng{seed};
  Coefficients c;
  auto draw = [&](const Eigen::VectorXf& sigma) {
    Eigen::VectorXf v(sigma.size());
    for (int i = 0; i < v.size(); ++i) v[i] = static_cast<float>(rng.Normal()) * scale * sigma[i];
    return v;
  };
  c.shape = draw(shape_stddev_);
  c.color = draw(color_stddev_);
  c.expression = with_expression ? draw(expression_stddev_) : Eigen::VectorXf::Zero(num_expression());
  return c;
}

void ComputeVertexNormals(const Eigen::Matrix3Xf& vertices, const Eigen::Matrix3Xi& triangles,
                          Eigen::Matrix3Xf* normals) {
  normals->setZero(3, vertices.cols());
  for (int t = 0; t < triangles.cols(); ++t) {
    const int i0 = triangles(0, t), i1 = triangles(1, t), i2 = triangles(2, t);
    const Eigen::Vector3f p0 = vertices.col(i0);
    const Eigen::Vector3f n = (vertices.col(i1) - p0).cross(vertices.col(i2) - p0);
    normals->col(i0) += n;
    normals->col(i1) += n;
    normals->col(i2) += n;
  }
  for (int v = 0; v < normals->cols(); ++v) {
    const float len = normals->col(v).norm();
    if (len > 0) {
      normals->col(v) /= len;
    } else {
      normals->col(v) = Eigen::Vector3f(0, 0, 1);
    }
  }
}

}  // namespace mm
