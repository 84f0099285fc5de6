#include "builder/correspondence/reference_mesh.h"

#include <cmath>

#include "formats/error.h"
#include "formats/options.h"

namespace mm {

void ReferenceMeshOptions::Check() const {
  const OptionChecker check("ReferenceMeshOptions");
  check.Require(step_px >= 1, "step_px", step_px, "must be >= 1");
  check.Require(row_begin >= 0, "row_begin", row_begin, "must be >= 0");
  check.Require(row_end < 0 || row_end > row_begin, "row_end", row_end,
                "must be > row_begin = " + std::to_string(row_begin) + " (or -1 = all rows)");
}

ReferenceMesh MakeReferenceMesh(const CylindricalScan& reference, const ReferenceMeshOptions& options) {
  options.Check();
  const int step = options.step_px;
  const int row_end = options.row_end < 0 ? reference.height : std::min(options.row_end, reference.height);
  const int grid_rows = (row_end - options.row_begin + step - 1) / step;
  const int grid_cols = reference.width / step;  // columns wrap: the last cell joins column 0
  std::vector<int> id(static_cast<size_t>(grid_rows) * grid_cols, -1);
  std::vector<Eigen::Vector2f> pixels;
  for (int gi = 0; gi < grid_rows; ++gi) {
    for (int gj = 0; gj < grid_cols; ++gj) {
      const int row = options.row_begin + gi * step, col = gj * step;
      if (!reference.valid[reference.index(row, col)]) continue;
      id[static_cast<size_t>(gi) * grid_cols + gj] = static_cast<int>(pixels.size());
      pixels.emplace_back(static_cast<float>(row), static_cast<float>(col));
    }
  }
  ReferenceMesh mesh;
  mesh.step_px = step;
  mesh.pixel.resize(2, static_cast<Eigen::Index>(pixels.size()));
  for (size_t k = 0; k < pixels.size(); ++k) mesh.pixel.col(static_cast<Eigen::Index>(k)) = pixels[k];
  std::vector<Eigen::Vector3i> tris;
  mesh.neighbours.assign(pixels.size(), {});
  auto link = [&](int a, int b) {
    for (int n : mesh.neighbours[static_cast<size_t>(a)]) {
      if (n == b) return;
    }
    mesh.neighbours[static_cast<size_t>(a)].push_back(b);
    mesh.neighbours[static_cast<size_t>(b)].push_back(a);
  };
  for (int gi = 0; gi + 1 < grid_rows; ++gi) {
    for (int gj = 0; gj < grid_cols; ++gj) {
      const int gj1 = (gj + 1) % grid_cols;
      const int a = id[static_cast<size_t>(gi) * grid_cols + gj], b = id[static_cast<size_t>(gi) * grid_cols + gj1];
      const int c = id[static_cast<size_t>(gi + 1) * grid_cols + gj],
                d = id[static_cast<size_t>(gi + 1) * grid_cols + gj1];
      if (a < 0 || b < 0 || c < 0 || d < 0) continue;
      // Rows go down (h decreases), columns go right (phi increases): seen from outside, (a, c, b) turns
      // counter-clockwise.
      tris.emplace_back(a, c, b);
      tris.emplace_back(b, c, d);
      link(a, b);
      link(a, c);
      link(b, c);
      link(b, d);
      link(c, d);
    }
  }
  mesh.triangles.resize(3, static_cast<Eigen::Index>(tris.size()));
  for (size_t t = 0; t < tris.size(); ++t) mesh.triangles.col(static_cast<Eigen::Index>(t)) = tris[t];
  return mesh;
}

ScanFlow ZeroFlow(int height, int width) {
  ScanFlow flow;
  flow.height = height;
  flow.width = width;
  const size_t n = static_cast<size_t>(height) * width;
  flow.d_row.assign(n, 0.f);
  flow.d_col.assign(n, 0.f);
  flow.confidence.assign(n, 1.f);
  return flow;
}

namespace {
// Bilinear sample of a flow component at a continuous reference position (clamped rows, periodic columns).
float SampleFlow(const std::vector<float>& plane, int height, int width, float row, float col) {
  row = std::clamp(row, 0.f, static_cast<float>(height - 1));
  int r0 = std::min(static_cast<int>(std::floor(row)), height - 2);
  const float wr = row - static_cast<float>(r0);
  const float fc = std::floor(col);
  const float wc = col - fc;
  int c0 = static_cast<int>(fc) % width;
  if (c0 < 0) c0 += width;
  const int c1 = (c0 + 1) % width;
  auto at = [&](int r, int c) { return plane[static_cast<size_t>(r) * width + c]; };
  const float top = at(r0, c0) + wc * (at(r0, c1) - at(r0, c0));
  const float bottom = at(r0 + 1, c0) + wc * (at(r0 + 1, c1) - at(r0 + 1, c0));
  return top + wr * (bottom - top);
}
}  // namespace

FaceVectors SampleFaceVectors(const ReferenceMesh& mesh, const CylindricalScan& scan, const ScanFlow& flow,
                              const FaceVectors* fill_base) {
  return SampleFaceVectorsAt(mesh.pixel, mesh.neighbours, scan, flow, fill_base);
}

FaceVectors SampleFaceVectorsAt(const Eigen::Matrix2Xf& pixel, const std::vector<std::vector<int>>& neighbours,
                                const CylindricalScan& scan, const ScanFlow& flow, const FaceVectors* fill_base) {
  if (flow.height != scan.height || flow.width != scan.width) {
    throw OptionsError("SampleFaceVectors: flow is " + std::to_string(flow.height) + "x" + std::to_string(flow.width) +
                       " but the scan is " + std::to_string(scan.height) + "x" + std::to_string(scan.width));
  }
  const int n = static_cast<int>(pixel.cols());
  if (neighbours.size() != static_cast<size_t>(n)) {
    throw OptionsError("SampleFaceVectorsAt: " + std::to_string(n) + " positions but " +
                       std::to_string(neighbours.size()) + " neighbourhoods");
  }
  FaceVectors out;
  out.shape_mm = Eigen::VectorXf::Zero(3 * n);
  out.color = Eigen::VectorXf::Zero(3 * n);
  out.measured.assign(static_cast<size_t>(n), 0);
  out.scan_pixel.resize(2, n);
  int measured = 0;
  for (int k = 0; k < n; ++k) {
    const float row = pixel(0, k), col = pixel(1, k);
    const float target_row = row + SampleFlow(flow.d_row, flow.height, flow.width, row, col);
    const float target_col = col + SampleFlow(flow.d_col, flow.height, flow.width, row, col);
    out.scan_pixel(0, k) = target_row;
    out.scan_pixel(1, k) = target_col;
    ScanSample sample;
    if (!SampleScan(scan, target_row, target_col, &sample)) continue;
    float xyz[3];
    ScanPointMm(scan, target_row, target_col, sample.radius_mm, xyz);
    out.shape_mm.segment<3>(3 * k) << xyz[0], xyz[1], xyz[2];
    out.color.segment<3>(3 * k) << sample.red, sample.green, sample.blue;
    out.measured[static_cast<size_t>(k)] = 1;
    ++measured;
  }
  out.measured_fraction = n > 0 ? static_cast<double>(measured) / n : 0;
  // Fill unmeasured vertices: their offset from the base is the mean of their neighbours' (Jacobi
  // iterations of the discrete Laplace equation with the measured vertices as boundary values).
  Eigen::VectorXf base_shape = Eigen::VectorXf::Zero(3 * n), base_color = Eigen::VectorXf::Zero(3 * n);
  if (fill_base != nullptr && fill_base->shape_mm.size() == 3 * n) {
    base_shape = fill_base->shape_mm;
    base_color = fill_base->color;
  }
  Eigen::VectorXf ds = out.shape_mm - base_shape, dc = out.color - base_color;
  for (int k = 0; k < n; ++k) {
    if (!out.measured[static_cast<size_t>(k)]) {
      ds.segment<3>(3 * k).setZero();
      dc.segment<3>(3 * k).setZero();
    }
  }
  if (measured > 0 && measured < n) {
    for (int iteration = 0; iteration < 200; ++iteration) {
      float change = 0;
      for (int k = 0; k < n; ++k) {
        if (out.measured[static_cast<size_t>(k)]) continue;
        const auto& nb = neighbours[static_cast<size_t>(k)];
        if (nb.empty()) continue;
        Eigen::Vector3f s = Eigen::Vector3f::Zero(), c = Eigen::Vector3f::Zero();
        for (int j : nb) {
          s += ds.segment<3>(3 * j);
          c += dc.segment<3>(3 * j);
        }
        s /= static_cast<float>(nb.size());
        c /= static_cast<float>(nb.size());
        change = std::max(change, (s - ds.segment<3>(3 * k)).cwiseAbs().maxCoeff());
        ds.segment<3>(3 * k) = s;
        dc.segment<3>(3 * k) = c;
      }
      if (change < 1e-4f) break;
    }
  }
  out.shape_mm = base_shape + ds;
  out.color = base_color + dc;
  return out;
}

}  // namespace mm
