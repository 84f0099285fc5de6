// The in-memory Morphable Model of eq. (5) of the seed paper:
//   S = s_mean + u_mean + sum_i alpha_i s_i + sum_i gamma_i u_i,   T = t_mean + sum_i beta_i t_i.
// Built from a ModelFile (our files and Basel Face Model files, both dialects, via formats/model_file.h) and
// validated once, so every later computation can index without checks.
//
// u_mean is the expression block's mean (per-vertex offsets, as in the Basel layout); a model whose
// neutral face is s_mean stores zeros there. Coefficients are unscaled: basis columns are orthonormal and
// coefficient i has prior standard deviation sqrt(variance_i) (the sigma of eq. (8)).
//
// Teeth: sections 2.4 and 2.5 place the teeth in every example vector when the model is built (upper
// teeth fixed to the head, lower teeth shifted with the chin), so their motion is part of the linear
// model and an instance needs no extra step; the file's TeethRig records how the builder did it and is not
// applied again here.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "formats/model_file.h"

namespace mm {

// Row-major so that the three rows of one vertex are contiguous (InstanceSubset, derivatives).
using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// alpha, beta, gamma of eq. (5). An empty vector means all zeros.
struct Coefficients {
  Eigen::VectorXf shape;       // alpha, #K_shape
  Eigen::VectorXf color;       // beta, #K_color
  Eigen::VectorXf expression;  // gamma, #K_expression
};

// One instance of eq. (5).
struct Instance {
  Eigen::Matrix3Xf vertices;  // 3 by #N, mm, model frame
  Eigen::Matrix3Xf albedo;    // 3 by #N, r,g,b reflectance (nominally 0..1)
};

// An instance restricted to some vertices (column j belongs to vertex_ids[j]).
struct InstanceSubset {
  std::vector<int> vertex_ids;
  Eigen::Matrix3Xf vertices;
  Eigen::Matrix3Xf albedo;
};

class MorphableModel {
 public:
  // Validates `file` (sizes, index ranges, finite values, positive variances, unique expression labels);
  // throws FormatError naming `source` (a path, or a description of where the model came from).
  explicit MorphableModel(const ModelFile& file, const std::string& source = "<in-memory model>");

  // ReadModelFile + the constructor.
  static MorphableModel Load(const std::string& path);

  int num_vertices() const { return num_vertices_; }
  int num_triangles() const { return static_cast<int>(triangles_.cols()); }
  int num_shape() const { return static_cast<int>(shape_basis_.cols()); }
  int num_color() const { return static_cast<int>(color_basis_.cols()); }
  int num_expression() const { return static_cast<int>(expression_basis_.cols()); }

  const Eigen::Matrix3Xi& triangles() const { return triangles_; }  // 3 by #T, counter-clockwise outside
  // Per-vertex Segment values (all kSkin for files without segment labels).
  const std::vector<std::uint8_t>& vertex_segments() const { return vertex_segments_; }

  const Eigen::VectorXf& shape_mean() const { return shape_mean_; }  // #3N, includes u_mean
  const Eigen::VectorXf& color_mean() const { return color_mean_; }
  const RowMatrixXf& shape_basis() const { return shape_basis_; }            // #3N by #K_shape
  const RowMatrixXf& color_basis() const { return color_basis_; }            // #3N by #K_color
  const RowMatrixXf& expression_basis() const { return expression_basis_; }  // #3N by #K_expression
  const Eigen::VectorXf& shape_stddev() const { return shape_stddev_; }
  const Eigen::VectorXf& color_stddev() const { return color_stddev_; }
  const Eigen::VectorXf& expression_stddev() const { return expression_stddev_; }

  // Throws OptionsError when a coefficient vector is neither empty nor of the model's size, or not finite.
  void CheckCoefficients(const Coefficients& coefficients) const;

  Instance ComputeInstance(const Coefficients& coefficients) const;
  // Reuses `out`'s storage (no allocation when the sizes already match).
  void ComputeInstance(const Coefficients& coefficients, Instance* out) const;
  // Only the listed vertices (any order, repeats allowed); throws OptionsError for an id out of range.
  InstanceSubset ComputeInstanceSubset(const Coefficients& coefficients, const std::vector<int>& vertex_ids) const;

  // Named edits of section 3.2 and 2.1.
  Coefficients Neutral(const Coefficients& coefficients) const;  // gamma = 0
  Coefficients WithExpression(const Coefficients& coefficients, const std::string& label) const;
  Coefficients WithExpression(const Coefficients& coefficients, const Eigen::VectorXf& gamma) const;
  std::vector<std::string> ExpressionLabels() const;
  const Eigen::VectorXf& ExpressionCoefficients(const std::string& label) const;  // throws OptionsError

  // The person of `identity` as a model of its own, for tracking that person through a video (seed paper
  // section 4.1: shape and texture fixed, the mouth varies): the mean is the person's face (alpha, beta)
  // with identity.expression's components from `num_expression` on (the mouth components not tracked stay
  // as a key frame showed them; empty expression: zeros), coloured with `albedo` (3 by #N, e.g. an
  // extracted texture) when given, else with beta; no shape or colour components; the first
  // `num_expression` expression components (all when negative or more than the model has), their examples
  // cut to those. Triangles, segments and feature points are the model's. Throws OptionsError for
  // coefficients or an albedo of the wrong size.
  MorphableModel Personalized(const Coefficients& identity, const Eigen::Matrix3Xf* albedo, int num_expression) const;

  // Coefficients drawn from the prior (each N(0, (scale * sigma_i)^2)), reproducible for a seed on every
  // platform (own generator and Box-Muller, not std::normal_distribution).
  Coefficients RandomCoefficients(std::uint64_t seed, float scale = 1.0f, bool with_expression = true) const;

  // For each vertex, the triangles that contain it (CSR: triangles of vertex v are
  // vertex_triangles()[vertex_triangle_offsets()[v] .. vertex_triangle_offsets()[v+1]) ).
  const std::vector<int>& vertex_triangle_offsets() const { return vertex_triangle_offsets_; }
  const std::vector<int>& vertex_triangles() const { return vertex_triangles_; }

  // The model vertex of each of the 68 iBUG feature points (index = iBUG id, 0-based), -1 where the model
  // does not know it. From our files' extension (/reanimate/ibug68_vertices); all -1 for Basel files until
  // SetIbug68Vertices maps their landmarks (for example from a --landmark-map file).
  const std::vector<int>& ibug68_vertices() const { return ibug68_vertices_; }
  int num_ibug68_known() const;
  // Throws OptionsError unless `vertices` has 68 entries, each -1 or a vertex id.
  void SetIbug68Vertices(const std::vector<int>& vertices);
  // The model's own named landmarks (/metadata/landmarks/json), for --landmark-map files.
  const std::vector<ModelLandmark>& landmarks() const { return landmarks_; }
  // The vertex nearest to a landmark's coordinates in the mean shape; throws OptionsError for an unknown id.
  int NearestVertexOfLandmark(const std::string& landmark_id) const;

 private:
  int num_vertices_ = 0;
  Eigen::Matrix3Xi triangles_;
  std::vector<std::uint8_t> vertex_segments_;
  Eigen::VectorXf shape_mean_, color_mean_;
  RowMatrixXf shape_basis_, color_basis_, expression_basis_;
  Eigen::VectorXf shape_stddev_, color_stddev_, expression_stddev_;
  std::vector<std::string> expression_labels_;
  std::vector<Eigen::VectorXf> expression_examples_;
  std::vector<int> vertex_triangle_offsets_, vertex_triangles_;
  std::vector<int> ibug68_vertices_ = std::vector<int>(68, -1);
  std::vector<ModelLandmark> landmarks_;
};

// Area-weighted vertex normals (unit, model frame) of a mesh; a vertex of no non-degenerate triangle gets
// (0, 0, 1). The sum of (p1 - p0) x (p2 - p0) over the vertex's triangles, normalised.
void ComputeVertexNormals(const Eigen::Matrix3Xf& vertices, const Eigen::Matrix3Xi& triangles,
                          Eigen::Matrix3Xf* normals);

}  // namespace mm
