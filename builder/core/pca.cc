#include "builder/core/pca.h"

#include <Spectra/MatOp/DenseSymMatProd.h>
#include <Spectra/SymEigsSolver.h>

#include <Eigen/Eigenvalues>
#include <algorithm>

#include "formats/error.h"
#include "formats/options.h"

namespace mm {

void PcaOptions::Check() const {
  const OptionChecker check("PcaOptions");
  check.Require(max_components >= 0, "max_components", max_components, "must be >= 0");
  check.Require(spectra_fraction >= 0 && spectra_fraction <= 1, "spectra_fraction", spectra_fraction,
                "must be in [0, 1]");
}

PcaResult ComputePca(const Eigen::MatrixXd& samples, const PcaOptions& options) {
  options.Check();
  const Eigen::Index n = samples.cols();
  if (n < 2) throw OptionsError("ComputePca: needs at least 2 samples, got " + std::to_string(n));
  if (!samples.allFinite()) throw OptionsError("ComputePca: the samples contain NaN or Inf");

  PcaResult out;
  out.mean = samples.rowwise().mean();
  const Eigen::MatrixXd centred = samples.colwise() - out.mean;
  const Eigen::Index rank_bound = std::min<Eigen::Index>(n - 1, samples.rows());
  const Eigen::Index wanted =
      options.max_components > 0 ? std::min<Eigen::Index>(options.max_components, rank_bound) : rank_bound;
  // With fewer samples than coordinates (face vectors), solve on the Gram matrix G = X^T X / (n - 1): its
  // eigenvalues are the covariance's non-zero ones, and an eigenvector v gives the basis vector X v / |X v|.
  // Otherwise solve on the covariance X X^T / (n - 1) directly.
  const bool gram_form = n <= samples.rows();
  const Eigen::MatrixXd op_matrix = gram_form ? Eigen::MatrixXd(centred.transpose() * centred / double(n - 1))
                                              : Eigen::MatrixXd(centred * centred.transpose() / double(n - 1));
  out.total_variance = op_matrix.trace();
  const Eigen::Index size = op_matrix.rows();
  Eigen::VectorXd values;
  Eigen::MatrixXd vectors;
  const bool spectra =
      wanted < rank_bound && wanted <= options.spectra_fraction * static_cast<double>(size) && size > 8;
  if (spectra) {
    Spectra::DenseSymMatProd<double> op(op_matrix);
    const Eigen::Index ncv = std::min<Eigen::Index>(size, std::max<Eigen::Index>(2 * wanted + 1, wanted + 8));
    Spectra::SymEigsSolver<Spectra::DenseSymMatProd<double>> solver(op, wanted, ncv);
    solver.init();
    solver.compute(Spectra::SortRule::LargestAlge, 1000, 1e-12);
    if (solver.info() != Spectra::CompInfo::Successful) {
      throw OptionsError("ComputePca: Spectra did not converge for " + std::to_string(wanted) + " components");
    }
    values = solver.eigenvalues();
    vectors = solver.eigenvectors();
    out.used_spectra = true;
  } else {
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(op_matrix);
    // Ascending order: take the largest `wanted` and reverse.
    values = solver.eigenvalues().tail(wanted).reverse();
    vectors = solver.eigenvectors().rightCols(wanted).rowwise().reverse();
  }
  // Drop numerically zero components (duplicate samples).
  Eigen::Index kept = 0;
  const double tiny = 1e-12 * std::max(1e-300, values.size() > 0 ? values(0) : 0.0);
  while (kept < values.size() && values(kept) > tiny) ++kept;
  out.variance = values.head(kept);
  // One matrix product for all components (not one matrix-vector product each), then unit columns.
  out.basis = gram_form ? Eigen::MatrixXd(centred * vectors.leftCols(kept)) : Eigen::MatrixXd(vectors.leftCols(kept));
  for (Eigen::Index k = 0; k < kept; ++k) out.basis.col(k).normalize();
  out.scores = out.basis.transpose() * centred;
  return out;
}

PcaBlock MakePcaBlock(const PcaResult& pca, const Eigen::Matrix3Xi& cells, const std::string& representer_name) {
  PcaBlock block;
  block.mean = pca.mean.cast<float>();
  block.basis = pca.basis.cast<float>();
  block.variance = pca.variance.cast<float>();
  block.noise_variance = 0;
  block.cells = cells;
  block.representer_name = representer_name;
  block.version_major = 0;
  block.version_minor = 9;
  return block;
}

}  // namespace mm
