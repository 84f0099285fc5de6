#include "builder/correspondence/correspondence.h"

#include <Eigen/Cholesky>
#include <chrono>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "builder/core/cylinder.h"
#include "builder/core/cylindrical_raycast.h"
#include "builder/core/mesh.h"
#include "formats/error.h"
#include "formats/options.h"

namespace mm {

namespace {
double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Samples `scan` through `flow` at continuous positions `pixel` (2 by N) of the flow's source image.
ScanMatch SampleThroughFlow(const Eigen::Matrix2Xf& pixel, const ReferenceMesh& mesh, const CylindricalScan& scan,
                            const ScanFlow& flow, const FaceVectors* fill_base) {
  ScanMatch match;
  match.vectors = SampleFaceVectorsAt(pixel, mesh.neighbours, scan, flow, fill_base);
  match.scan_pixel = match.vectors.scan_pixel;
  return match;
}
// A dense flow on the reference's pixels from the scan positions `target_pixel` (2 by #N) of the mesh's
// vertices: each vertex's displacement on its grid cell, cells without a vertex (the reference's holes and
// the rows outside the mesh) filled by repeated averaging of their neighbours (periodic in columns), then
// bilinear to every pixel.
ScanFlow FlowFromVertexPixels(const ReferenceMesh& mesh, const Eigen::Matrix2Xf& target_pixel, int height, int width) {
  const int step_px = mesh.step_px;
  const int grid_rows = (height + step_px - 1) / step_px, grid_cols = width / step_px;
  cv::Mat grid_row = cv::Mat::zeros(grid_rows, grid_cols, CV_32F), grid_col = grid_row.clone();
  cv::Mat known = cv::Mat::zeros(grid_rows, grid_cols, CV_8U);
  for (int k = 0; k < mesh.num_vertices(); ++k) {
    const int gi = static_cast<int>(mesh.pixel(0, k)) / step_px, gj = static_cast<int>(mesh.pixel(1, k)) / step_px;
    if (gi < 0 || gi >= grid_rows || gj < 0 || gj >= grid_cols) continue;
    float d_col = target_pixel(1, k) - mesh.pixel(1, k);
    d_col -= static_cast<float>(width) * std::round(d_col / static_cast<float>(width));
    grid_row.at<float>(gi, gj) = target_pixel(0, k) - mesh.pixel(0, k);
    grid_col.at<float>(gi, gj) = d_col;
    known.at<uchar>(gi, gj) = 1;
  }
  // Fill: Jacobi sweeps of the 4-neighbour mean over unknown cells, starting from the mean displacement.
  const cv::Scalar mean_row = cv::mean(grid_row, known), mean_col = cv::mean(grid_col, known);
  grid_row.setTo(mean_row, known == 0);
  grid_col.setTo(mean_col, known == 0);
  for (int sweep = 0; sweep < 2 * std::max(grid_rows, grid_cols); ++sweep) {
    const cv::Mat r = grid_row.clone(), c = grid_col.clone();
    for (int i = 0; i < grid_rows; ++i) {
      for (int j = 0; j < grid_cols; ++j) {
        if (known.at<uchar>(i, j)) continue;
        const int jl = (j + grid_cols - 1) % grid_cols, jr = (j + 1) % grid_cols;
        const int iu = std::max(0, i - 1), id = std::min(grid_rows - 1, i + 1);
        grid_row.at<float>(i, j) =
            0.25f * (r.at<float>(iu, j) + r.at<float>(id, j) + r.at<float>(i, jl) + r.at<float>(i, jr));
        grid_col.at<float>(i, j) =
            0.25f * (c.at<float>(iu, j) + c.at<float>(id, j) + c.at<float>(i, jl) + c.at<float>(i, jr));
      }
    }
  }
  ScanFlow flow;
  flow.height = height;
  flow.width = width;
  flow.d_row.resize(static_cast<size_t>(height) * width);
  flow.d_col.resize(static_cast<size_t>(height) * width);
  flow.confidence.assign(static_cast<size_t>(height) * width, 0.f);
  for (int i = 0; i < height; ++i) {
    const float gi = std::min(static_cast<float>(grid_rows - 1), static_cast<float>(i) / step_px);
    const int i0 = static_cast<int>(gi), i1 = std::min(grid_rows - 1, i0 + 1);
    const float fi = gi - static_cast<float>(i0);
    for (int j = 0; j < width; ++j) {
      const float gj = static_cast<float>(j) / step_px;
      const int j0 = static_cast<int>(gj) % grid_cols, j1 = (j0 + 1) % grid_cols;
      const float fj = gj - std::floor(gj);
      auto at = [&](const cv::Mat& m) {
        return (1 - fi) * ((1 - fj) * m.at<float>(i0, j0) + fj * m.at<float>(i0, j1)) +
               fi * ((1 - fj) * m.at<float>(i1, j0) + fj * m.at<float>(i1, j1));
      };
      flow.d_row[static_cast<size_t>(i) * width + j] = at(grid_row);
      flow.d_col[static_cast<size_t>(i) * width + j] = at(grid_col);
    }
  }
  return flow;
}

// The scan as the image fit samples it: radius and colour (missing data filled from its valid
// neighbourhood by normalised blurring when `blur_px` > 0), their derivatives along rows and columns
// (central differences, periodic in phi), and where all of it rests on measured data.
struct FitImages {
  static constexpr int kChannels = 4;                            // r, R, G, B
  cv::Mat value[kChannels], d_row[kChannels], d_col[kChannels];  // CV_32F
  cv::Mat usable;                                                // CV_8U
};
FitImages MakeFitImages(const CylindricalScan& scan, double blur_px) {
  const int h = scan.height, w = scan.width;
  FitImages im;
  cv::Mat valid(h, w, CV_32F);
  for (auto& m : im.value) m.create(h, w, CV_32F);
  for (int i = 0; i < h; ++i) {
    for (int j = 0; j < w; ++j) {
      const std::size_t k = scan.index(i, j);
      const float v = scan.valid[k] ? 1.f : 0.f;
      valid.at<float>(i, j) = v;
      im.value[0].at<float>(i, j) = v * scan.radius_mm[k];
      im.value[1].at<float>(i, j) = v * scan.red[k];
      im.value[2].at<float>(i, j) = v * scan.green[k];
      im.value[3].at<float>(i, j) = v * scan.blue[k];
    }
  }
  cv::Mat weight = valid.clone();
  if (blur_px > 0) {
    cv::GaussianBlur(weight, weight, cv::Size(0, 0), blur_px, blur_px, cv::BORDER_REPLICATE);
    for (auto& m : im.value) {
      cv::GaussianBlur(m, m, cv::Size(0, 0), blur_px, blur_px, cv::BORDER_REPLICATE);
      m /= cv::max(weight, 1e-3);
    }
  }
  // Usable where the (blurred) support is nearly all measured data and so are both neighbours of the
  // central differences.
  cv::Mat solid = weight > 0.95f;
  im.usable = cv::Mat::zeros(h, w, CV_8U);
  for (int i = 1; i + 1 < h; ++i) {
    for (int j = 0; j < w; ++j) {
      const int jl = (j + w - 1) % w, jr = (j + 1) % w;
      im.usable.at<uchar>(i, j) = solid.at<uchar>(i, j) && solid.at<uchar>(i - 1, j) && solid.at<uchar>(i + 1, j) &&
                                  solid.at<uchar>(i, jl) && solid.at<uchar>(i, jr);
    }
  }
  for (int c = 0; c < FitImages::kChannels; ++c) {
    im.d_row[c] = cv::Mat::zeros(h, w, CV_32F);
    im.d_col[c] = cv::Mat::zeros(h, w, CV_32F);
    const cv::Mat& m = im.value[c];
    for (int i = 1; i + 1 < h; ++i) {
      for (int j = 0; j < w; ++j) {
        im.d_row[c].at<float>(i, j) = 0.5f * (m.at<float>(i + 1, j) - m.at<float>(i - 1, j));
        im.d_col[c].at<float>(i, j) = 0.5f * (m.at<float>(i, (j + 1) % w) - m.at<float>(i, (j + w - 1) % w));
      }
    }
  }
  return im;
}

// Bilinear samples of every channel, its row and its column derivative at (row, col), periodic in columns;
// false unless all four corners are usable.
struct FitSample {
  double value[FitImages::kChannels], d_row[FitImages::kChannels], d_col[FitImages::kChannels];
};
bool SampleFitImages(const FitImages& im, double row, double col, FitSample* out) {
  const int h = im.usable.rows, w = im.usable.cols;
  if (!(row >= 0 && row < h - 1)) return false;
  col -= w * std::floor(col / w);
  const int i = static_cast<int>(row), j = std::min(static_cast<int>(col), w - 1), j1 = (j + 1) % w;
  if (!im.usable.at<uchar>(i, j) || !im.usable.at<uchar>(i, j1) || !im.usable.at<uchar>(i + 1, j) ||
      !im.usable.at<uchar>(i + 1, j1)) {
    return false;
  }
  const double a = row - i, b = col - j;
  auto lerp = [&](const cv::Mat& m) {
    return (1 - a) * ((1 - b) * m.at<float>(i, j) + b * m.at<float>(i, j1)) +
           a * ((1 - b) * m.at<float>(i + 1, j) + b * m.at<float>(i + 1, j1));
  };
  for (int c = 0; c < FitImages::kChannels; ++c) {
    out->value[c] = lerp(im.value[c]);
    out->d_row[c] = lerp(im.d_row[c]);
    out->d_col[c] = lerp(im.d_col[c]);
  }
  return true;
}
}  // namespace

ScanMatch MatchDirect(const ReferenceMesh& mesh, const CylindricalScan& reference, const CylindricalScan& scan,
                      const ScanFlowOptions& flow_options) {
  const auto start = std::chrono::steady_clock::now();
  ScanMatch match;
  ScanFlowStats stats;
  ScanFlow flow = ComputeScanFlow(reference, scan, flow_options, &stats);
  const FaceVectors base = SampleFaceVectors(mesh, reference, ZeroFlow(reference.height, reference.width));
  match = SampleThroughFlow(mesh.pixel, mesh, scan, flow, &base);
  match.flow = std::move(flow);
  match.flow_stats = stats;
  match.method = "mm-flow";
  match.seconds = SecondsSince(start);
  return match;
}

LinearFaceSpace BuildLinearSpace(const std::vector<const FaceVectors*>& matches) {
  if (matches.size() < 2) throw OptionsError("BuildLinearSpace: needs at least 2 matched scans");
  const Eigen::Index d = matches[0]->shape_mm.size();
  Eigen::MatrixXd shapes(d, static_cast<Eigen::Index>(matches.size()));
  Eigen::MatrixXd colors(d, static_cast<Eigen::Index>(matches.size()));
  const Eigen::Matrix3Xd first = matches[0]->shape_mm.cast<double>().reshaped(3, d / 3);
  for (size_t i = 0; i < matches.size(); ++i) {
    if (matches[i]->shape_mm.size() != d) throw OptionsError("BuildLinearSpace: matches of different sizes");
    const Eigen::Matrix3Xd points = matches[i]->shape_mm.cast<double>().reshaped(3, d / 3);
    const SimilarityTransform to_first = AbsoluteOrientation(points, first);
    shapes.col(static_cast<Eigen::Index>(i)) = to_first.Apply(points).reshaped();
    colors.col(static_cast<Eigen::Index>(i)) = matches[i]->color.cast<double>();
  }
  LinearFaceSpace space;
  space.shape = ComputePca(shapes);
  space.color = ComputePca(colors);
  return space;
}

void ImageFitOptions::Check() const {
  const OptionChecker check("ImageFitOptions");
  check.Require(iterations >= 0, "iterations", iterations, "must be >= 0");
  check.Require(color_weight >= 0, "color_weight", color_weight, "must be >= 0");
  check.Require(radius_huber_mm > 0, "radius_huber_mm", radius_huber_mm, "must be > 0");
  check.Require(color_huber > 0, "color_huber", color_huber, "must be > 0");
  check.Require(coarse_blur_px >= 0, "coarse_blur_px", coarse_blur_px, "must be >= 0");
  check.Require(vertex_step >= 1, "vertex_step", vertex_step, "must be >= 1");
}

std::string ImageFitOptions::Key() const {
  std::ostringstream out;
  out.precision(9);
  out << "iterations=" << iterations << ";color_weight=" << color_weight << ";radius_huber_mm=" << radius_huber_mm
      << ";color_huber=" << color_huber << ";coarse_blur_px=" << coarse_blur_px << ";vertex_step=" << vertex_step
      << ";";
  return out.str();
}

namespace {

// The vertices the image fit samples: every vertex_step-th grid vertex in rows and columns.
std::vector<int> ImageFitVertices(const ReferenceMesh& mesh, const ImageFitOptions& options) {
  std::vector<int> used;
  const int grid = mesh.step_px * options.vertex_step;
  for (int k = 0; k < mesh.num_vertices(); ++k) {
    const int row = static_cast<int>(mesh.pixel(0, k)), col = static_cast<int>(mesh.pixel(1, k));
    if (row % grid == 0 && col % grid == 0) used.push_back(k);
  }
  return used;
}

// One Gauss-Newton linearisation of eq. (4) at (alpha, beta, pose): rows of the weighted Jacobian (4
// residuals per sampled vertex: radius, R, G, B; Huber weights by IRLS) and the weighted residuals, over the
// parameters (alpha, beta, rotation w, translation t).
struct ImageFitSystem {
  Eigen::MatrixXd jac;
  Eigen::VectorXd res;
  double radius_sq = 0;  // sum of the squared radius residuals, mm^2
  int vertices = 0;      // sampled vertices with a residual
};

void LinearizeImageFit(const LinearFaceSpace& space, const CylindricalScan& scan, const FitImages& images,
                       const std::vector<int>& used, const ImageFitOptions& options, const Eigen::VectorXd& alpha,
                       const Eigen::VectorXd& beta, const SimilarityTransform& pose, ImageFitSystem* system) {
  const Eigen::MatrixXd& bs = space.shape.basis;
  const Eigen::MatrixXd& bc = space.color.basis;
  const Eigen::Index ms = bs.cols(), mc = bc.cols();
  const double vertex_weight = static_cast<double>(options.vertex_step) * options.vertex_step;
  const CylinderGrid grid = CylinderGrid::Of(scan);
  const Eigen::Vector3d& axis = grid.axis_origin_mm;
  Eigen::MatrixXd& jac = system->jac;
  Eigen::VectorXd& res = system->res;
  const Eigen::Matrix3d rotation = pose.scale * pose.rotation;
  jac.setZero();
  res.setZero();
  double radius_sq = 0;
  int vertices = 0;
  for (size_t u = 0; u < used.size(); ++u) {
    const int k = used[u];
    const Eigen::Matrix<double, 3, Eigen::Dynamic> basis_k = bs.middleRows(3 * k, 3);
    const Eigen::Vector3d model = space.shape.mean.segment<3>(3 * k) + basis_k * alpha;
    const Eigen::Vector3d x = rotation * model + pose.translation;  // scan frame, mm
    const Eigen::Vector3d q = x - axis;
    const double rho2 = q.x() * q.x() + q.z() * q.z(), rho = std::sqrt(rho2);
    if (rho < 1.0) continue;
    const Eigen::Vector2d pixel = grid.PixelOfAxisRelative(q);  // (row, col)
    FitSample s;
    if (!SampleFitImages(images, pixel.x(), pixel.y(), &s)) continue;
    ++vertices;
    // d(row, col) / dx and d rho / dx.
    Eigen::Matrix<double, 2, 3> d_pixel;
    d_pixel << 0, -1.0 / scan.mm_per_h_step, 0, q.z() / rho2 / scan.radians_per_phi_step, 0,
        -q.x() / rho2 / scan.radians_per_phi_step;
    const Eigen::RowVector3d d_rho(q.x() / rho, 0, q.z() / rho);
    // dx / d(alpha, rotation w, translation t) for x' = (I + [w]x) x + t.
    const Eigen::Matrix<double, 3, Eigen::Dynamic> dx_alpha = rotation * basis_k;
    Eigen::Matrix3d dx_w;
    dx_w << 0, x.z(), -x.y(), -x.z(), 0, x.x(), x.y(), -x.x(), 0;
    for (int c = 0; c < FitImages::kChannels; ++c) {
      const Eigen::Index r = static_cast<Eigen::Index>(4 * u + c);
      // Residual f = scan - model; its derivative along x through the scan's gradient.
      Eigen::RowVector3d df_dx = Eigen::RowVector2d(s.d_row[c], s.d_col[c]) * d_pixel;
      double f, huber, weight;
      if (c == 0) {
        f = s.value[0] - rho;
        df_dx -= d_rho;
        huber = options.radius_huber_mm;
        weight = 1.0;
        radius_sq += f * f;
      } else {
        f = s.value[c] - (space.color.mean(3 * k + c - 1) + bc.row(3 * k + c - 1).dot(beta));
        huber = options.color_huber;
        weight = options.color_weight;
        if (weight == 0) continue;
        jac.block(r, ms, 1, mc) = -bc.row(3 * k + c - 1);
      }
      const double robust = std::abs(f) <= huber ? 1.0 : huber / std::abs(f);  // IRLS weight of Huber
      const double sqrt_w = std::sqrt(vertex_weight * weight * robust);
      jac.block(r, 0, 1, ms) = df_dx * dx_alpha;
      jac.block(r, ms + mc, 1, 3) = df_dx * dx_w;
      jac.block(r, ms + mc + 3, 1, 3) = df_dx;
      jac.row(r) *= sqrt_w;
      res(r) = sqrt_w * f;
    }
  }
  system->radius_sq = radius_sq;
  system->vertices = vertices;
}

// The step d of the normal equations of |res + J d|^2 + priors, Levenberg-style damping of the pose.
Eigen::VectorXd ImageFitStep(const ImageFitSystem& system, const LinearFaceSpace& space, double shape_prior_mm2,
                             double color_prior, const Eigen::VectorXd& alpha, const Eigen::VectorXd& beta) {
  const Eigen::MatrixXd& jac = system.jac;
  const Eigen::Index ms = space.shape.basis.cols(), mc = space.color.basis.cols(), np = jac.cols();
  Eigen::MatrixXd normal = Eigen::MatrixXd::Zero(np, np);
  normal.selfadjointView<Eigen::Lower>().rankUpdate(jac.transpose());
  normal = normal.selfadjointView<Eigen::Lower>();
  Eigen::VectorXd rhs = -jac.transpose() * system.res;
  for (Eigen::Index i = 0; i < ms; ++i) {
    normal(i, i) += shape_prior_mm2 / space.shape.variance(i);
    rhs(i) -= shape_prior_mm2 / space.shape.variance(i) * alpha(i);
  }
  for (Eigen::Index i = 0; i < mc; ++i) {
    normal(ms + i, ms + i) += color_prior / space.color.variance(i);
    rhs(ms + i) -= color_prior / space.color.variance(i) * beta(i);
  }
  for (Eigen::Index i = ms + mc; i < np; ++i) normal(i, i) *= 1.001;
  return normal.ldlt().solve(rhs);
}

}  // namespace

void FitCombinationToScan(const ReferenceMesh& mesh, const LinearFaceSpace& space, const CylindricalScan& scan,
                          const ImageFitOptions& options, double shape_prior_mm2, double color_prior,
                          Eigen::VectorXd* shape_coefficients, Eigen::VectorXd* color_coefficients,
                          SimilarityTransform* pose, ImageFitStats* stats) {
  const auto start = std::chrono::steady_clock::now();
  options.Check();
  const int n = mesh.num_vertices();
  const Eigen::Index ms = space.shape.basis.cols(), mc = space.color.basis.cols(), np = ms + mc + 6;
  if (space.shape.mean.size() != 3 * n || space.color.mean.size() != 3 * n || shape_coefficients->size() != ms ||
      color_coefficients->size() != mc) {
    throw OptionsError("FitCombinationToScan: the space, the mesh and the coefficients differ in size");
  }
  ImageFitStats fit_stats;
  if (options.iterations == 0) {
    if (stats) *stats = fit_stats;
    return;
  }
  const std::vector<int> used = ImageFitVertices(mesh, options);
  const FitImages blurred = MakeFitImages(scan, options.coarse_blur_px);
  const FitImages sharp = options.coarse_blur_px > 0 ? MakeFitImages(scan, 0) : blurred;
  Eigen::VectorXd& alpha = *shape_coefficients;
  Eigen::VectorXd& beta = *color_coefficients;
  ImageFitSystem system;
  system.jac.resize(static_cast<Eigen::Index>(4 * used.size()), np);
  system.res.resize(static_cast<Eigen::Index>(4 * used.size()));
  for (int it = 0; it < options.iterations; ++it) {
    const FitImages& images = 2 * it < options.iterations ? blurred : sharp;
    LinearizeImageFit(space, scan, images, used, options, alpha, beta, *pose, &system);
    fit_stats.vertices = system.vertices;
    fit_stats.radius_rms_mm = system.vertices > 0 ? std::sqrt(system.radius_sq / system.vertices) : 0;
    if (system.vertices < 10) break;
    const Eigen::VectorXd step = ImageFitStep(system, space, shape_prior_mm2, color_prior, alpha, beta);
    if (!step.allFinite()) break;
    alpha += step.head(ms);
    beta += step.segment(ms, mc);
    const Eigen::Vector3d w = step.segment<3>(ms + mc);
    const Eigen::Matrix3d turn =
        w.norm() > 0 ? Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix() : Eigen::Matrix3d::Identity();
    pose->rotation = turn * pose->rotation;
    pose->translation = turn * pose->translation + step.tail<3>();
  }
  fit_stats.seconds = SecondsSince(start);
  if (stats) *stats = fit_stats;
}

void BootstrapOptions::Check() const {
  const OptionChecker check("BootstrapOptions");
  check.Require(rounds >= 1, "rounds", rounds, "must be >= 1");
  check.Require(last_round_finest_iterations >= -1, "last_round_finest_iterations", last_round_finest_iterations,
                "must be >= -1");
  check.Require(last_round_start_level >= 0, "last_round_start_level", last_round_start_level, "must be >= 0");
  check.Require(shape_prior_mm2 >= 0, "shape_prior_mm2", shape_prior_mm2, "must be >= 0");
  check.Require(color_prior >= 0, "color_prior", color_prior, "must be >= 0");
  check.Nested("image_fit", image_fit);
  check.Nested("flow", flow);
}

BootstrapOptions BootstrapOptions::CrossSubject() {
  BootstrapOptions options;
  options.flow = ScanFlowOptions::CrossSubject();
  options.last_round_from_reference = false;
  return options;
}

std::string BootstrapOptions::Key() const {
  std::ostringstream out;
  out.precision(17);
  out << "rounds=" << rounds << ";";
  out << "shape_prior_mm2=" << shape_prior_mm2 << ";";
  out << "color_prior=" << color_prior << ";";
  out << "fast_early_rounds=" << fast_early_rounds << ";";
  out << "last_round_from_reference=" << last_round_from_reference << ";";
  out << "last_round_start_level=" << last_round_start_level << ";";
  out << "last_round_finest_iterations=" << last_round_finest_iterations << ";";
  return out.str() + "image_fit:" + image_fit.Key() + "flow:" + flow.Key();
}

CylindricalScan RenderCylindrical(const ReferenceMesh& mesh, const Eigen::VectorXf& shape_mm,
                                  const Eigen::VectorXf& color, const CylindricalScan& like) {
  TriMesh tri;
  const int n = mesh.num_vertices();
  tri.positions_mm.resize(static_cast<size_t>(n));
  tri.colors.resize(static_cast<size_t>(n));
  for (int k = 0; k < n; ++k) {
    tri.positions_mm[static_cast<size_t>(k)] = shape_mm.segment<3>(3 * k);
    tri.colors[static_cast<size_t>(k)] = color.segment<3>(3 * k).cwiseMax(0.f).cwiseMin(1.f);
  }
  tri.triangles.resize(static_cast<size_t>(mesh.triangles.cols()));
  for (Eigen::Index t = 0; t < mesh.triangles.cols(); ++t)
    tri.triangles[static_cast<size_t>(t)] = mesh.triangles.col(t);
  return RenderCylindricalScan(tri, like);
}

namespace {

// What the bootstrapping carries from round to round.
struct BootstrapState {
  Eigen::VectorXd alpha, beta;  // shape and colour coefficients of the combination
  SimilarityTransform pose;     // combination frame -> scan frame
  BootstrapStats stats;
  ScanMatch match;  // the last round's
};

// Wall seconds of the parts of one round: each Lap adds the time since the previous one (or the round's start).
class RoundLaps {
 public:
  void Lap(std::vector<double>* seconds) {
    seconds->push_back(SecondsSince(lap_));
    lap_ = std::chrono::steady_clock::now();
  }

 private:
  std::chrono::steady_clock::time_point lap_ = std::chrono::steady_clock::now();
};

// The approximation of a round: S = pose(mean + B alpha), T = mean + B beta.
struct Approximation {
  Eigen::Matrix3Xd model_points;  // 3 by #N, the combination's frame, mm
  Eigen::VectorXf shape;          // 3 #N, the scan's frame, mm
  Eigen::VectorXf color;          // 3 #N
};

// The round's approximation, after fitting the combination to the scan image when options.image_fit runs.
Approximation ApproximateScan(const ReferenceMesh& mesh, const LinearFaceSpace& space, const CylindricalScan& scan,
                              const BootstrapOptions& options, BootstrapState* state) {
  if (options.image_fit.iterations > 0) {
    ImageFitStats fit_stats;
    FitCombinationToScan(mesh, space, scan, options.image_fit, options.shape_prior_mm2, options.color_prior,
                         &state->alpha, &state->beta, &state->pose, &fit_stats);
    state->stats.image_fits.push_back(fit_stats);
  }
  // Constructed from the expressions, not assigned into the struct: Eigen may evaluate a sum with a product
  // differently on assignment, and the results are to stay bit for bit.
  const Eigen::Matrix3Xd model_points =
      (space.shape.mean + space.shape.basis * state->alpha).reshaped(3, mesh.num_vertices());
  const Eigen::VectorXf shape = state->pose.Apply(model_points).reshaped().cast<float>();
  const Eigen::VectorXf color = (space.color.mean + space.color.basis * state->beta).cast<float>();
  return {model_points, shape, color};
}

// The round's flow onto the scan and state->match through it. Every vertex sits where the approximation
// shows it; the flow carries it onto the scan. Laps the approximation and the flow.
void FlowRoundToScan(const ReferenceMesh& mesh, const CylindricalScan& reference, const CylindricalScan& scan,
                     const BootstrapOptions& options, int round, const FaceVectors& base,
                     const Approximation& approximation, RoundLaps* laps, BootstrapState* state) {
  const int n = mesh.num_vertices();
  Eigen::Matrix2Xf pixel(2, n);
  for (int k = 0; k < n; ++k) pixel.col(k) = ScanPixelOf(scan, approximation.shape.segment<3>(3 * k));
  ScanFlowStats flow_stats;
  ScanFlowOptions flow_options = options.flow;
  if (options.fast_early_rounds && round + 1 < options.rounds) {
    flow_options.finest_level_variational_warps = 0;
    flow_options.finest_level_iterations = 1;
    flow_options.alternative_radius_weight_level_factor = 0;
  }
  ScanFlow flow;
  if (round + 1 == options.rounds && options.last_round_from_reference) {
    // The last flow runs from the reference itself, started where the approximation puts each vertex.
    ScanFlowOptions from_reference = options.flow;
    from_reference.initial_flow_level = options.last_round_start_level;
    // The start carries the large motion already: no second coarse pass for it (synthetic batch 3: 0.460
    // mm with it or without).
    from_reference.alternative_radius_weight_level_factor = 0;
    if (options.last_round_finest_iterations >= 0) {
      from_reference.finest_level_iterations = options.last_round_finest_iterations;
    }
    const ScanFlow initial = FlowFromVertexPixels(mesh, pixel, scan.height, scan.width);
    laps->Lap(&state->stats.approximation_seconds);
    flow = ComputeScanFlow(reference, scan, from_reference, &flow_stats, &initial);
    laps->Lap(&state->stats.flow_seconds);
    state->match = SampleThroughFlow(mesh.pixel, mesh, scan, flow, &base);
  } else {
    const CylindricalScan rendered = RenderCylindrical(mesh, approximation.shape, approximation.color, scan);
    laps->Lap(&state->stats.approximation_seconds);
    flow = ComputeScanFlow(rendered, scan, flow_options, &flow_stats);
    laps->Lap(&state->stats.flow_seconds);
    state->match = SampleThroughFlow(pixel, mesh, scan, flow, &base);
  }
  state->match.flow = std::move(flow);
  state->match.flow_stats = flow_stats;
}

// Refits pose and coefficients to the points the round's match found: the closest linear combination of
// section 2.3; adds the refit's RMS to the stats. False (nothing changed) when fewer than 10 vertices were
// measured.
bool RefitToFoundPoints(const LinearFaceSpace& space, const BootstrapOptions& options,
                        const Eigen::Matrix3Xd& model_points, BootstrapState* state) {
  const Eigen::MatrixXd& bs = space.shape.basis;
  const Eigen::MatrixXd& bc = space.color.basis;
  const int n = static_cast<int>(model_points.cols());
  const ScanMatch& match = state->match;
  std::vector<int> used;
  for (int k = 0; k < n; ++k) {
    if (match.vectors.measured[static_cast<size_t>(k)]) used.push_back(k);
  }
  if (used.size() < 10) return false;
  Eigen::Matrix3Xd found(3, static_cast<Eigen::Index>(used.size())), model(3, static_cast<Eigen::Index>(used.size()));
  for (size_t i = 0; i < used.size(); ++i) {
    found.col(static_cast<Eigen::Index>(i)) = match.vectors.shape_mm.segment<3>(3 * used[i]).cast<double>();
    model.col(static_cast<Eigen::Index>(i)) = model_points.col(used[i]);
  }
  SimilarityTransform& pose = state->pose;
  pose = AbsoluteOrientation(model, found);
  // Coefficients: least squares in the model frame with a Gaussian prior (eq. 8's form).
  const Eigen::Matrix3Xd found_model_frame = pose.rotation.transpose() * (found.colwise() - pose.translation);
  Eigen::MatrixXd a(3 * used.size(), bs.cols()), ac(3 * used.size(), bc.cols());
  Eigen::VectorXd b(3 * used.size()), bcv(3 * used.size());
  for (size_t i = 0; i < used.size(); ++i) {
    const int k = used[i];
    a.middleRows(static_cast<Eigen::Index>(3 * i), 3) = bs.middleRows(3 * k, 3);
    b.segment<3>(static_cast<Eigen::Index>(3 * i)) =
        found_model_frame.col(static_cast<Eigen::Index>(i)) - space.shape.mean.segment<3>(3 * k);
    ac.middleRows(static_cast<Eigen::Index>(3 * i), 3) = bc.middleRows(3 * k, 3);
    bcv.segment<3>(static_cast<Eigen::Index>(3 * i)) =
        match.vectors.color.segment<3>(3 * k).cast<double>() - space.color.mean.segment<3>(3 * k);
  }
  Eigen::MatrixXd normal = a.transpose() * a;
  normal.diagonal() += options.shape_prior_mm2 * space.shape.variance.cwiseInverse();
  state->alpha = normal.ldlt().solve(a.transpose() * b);
  Eigen::MatrixXd normal_c = ac.transpose() * ac;
  normal_c.diagonal() += options.color_prior * space.color.variance.cwiseInverse();
  state->beta = normal_c.ldlt().solve(ac.transpose() * bcv);
  const Eigen::Matrix3Xd fitted = pose.Apply(Eigen::Matrix3Xd((space.shape.mean + bs * state->alpha).reshaped(3, n)));
  double sum = 0;
  for (size_t i = 0; i < used.size(); ++i)
    sum += (fitted.col(used[i]) - found.col(static_cast<Eigen::Index>(i))).squaredNorm();
  state->stats.fit_rms_mm.push_back(std::sqrt(sum / static_cast<double>(used.size())));
  return true;
}

}  // namespace

ScanMatch MatchBootstrapped(const ReferenceMesh& mesh, const CylindricalScan& reference, const LinearFaceSpace& space,
                            const CylindricalScan& scan, const BootstrapOptions& options, BootstrapStats* stats_out) {
  const auto start = std::chrono::steady_clock::now();
  options.Check();
  const int n = mesh.num_vertices();
  if (space.shape.mean.size() != 3 * n) {
    throw OptionsError("MatchBootstrapped: the linear space has " + std::to_string(space.shape.mean.size() / 3) +
                       " vertices, the mesh " + std::to_string(n));
  }
  BootstrapState state;
  state.alpha = Eigen::VectorXd::Zero(space.shape.basis.cols());
  state.beta = Eigen::VectorXd::Zero(space.color.basis.cols());
  // Vertices the scan has no data for are filled from their neighbours' offsets to the reference, as in
  // MatchDirect. Offsets to the approximation instead let a vertex that no example measured (inside the
  // reference's own mouth opening) follow the linear combination's extrapolation: on the default dataset
  // the aa match put a lip-corner vertex 18 mm in front of the lips, a spike in the model's renders.
  const FaceVectors base = SampleFaceVectors(mesh, reference, ZeroFlow(reference.height, reference.width));
  for (int round = 0; round < options.rounds; ++round) {
    state.stats.rounds = round + 1;
    RoundLaps laps;
    const Approximation approximation = ApproximateScan(mesh, space, scan, options, &state);
    FlowRoundToScan(mesh, reference, scan, options, round, base, approximation, &laps, &state);
    if (round + 1 == options.rounds) {
      laps.Lap(&state.stats.fit_seconds);
      break;
    }
    if (!RefitToFoundPoints(space, options, approximation.model_points, &state)) break;
    laps.Lap(&state.stats.fit_seconds);
  }
  BootstrapStats& stats = state.stats;
  stats.shape_coefficients = state.alpha;
  stats.color_coefficients = state.beta;
  stats.pose = state.pose;
  if (stats_out != nullptr) *stats_out = stats;
  ScanMatch match = std::move(state.match);
  match.method = "bootstrap";
  match.seconds = SecondsSince(start);
  return match;
}

}  // namespace mm
