// Principal Component Analysis of face vectors (seed paper section 2.5): an average and an orthonormal
// basis ordered by variance, kept separately for identities (p samples -> p-1 components) and for
// expressions (m samples -> m-1 components). With fewer samples than coordinates (always the case here)
// the eigenproblem is solved on the samples' Gram matrix; Spectra computes only the leading components
// when fewer are asked for.
#pragma once

#include <Eigen/Core>
#include <string>

#include "formats/model_file.h"

namespace mm {

struct PcaOptions {
  // Keep at most this many components; 0 = all (samples - 1). Range >= 0.
  int max_components = 0;
  // Use Spectra's Lanczos solver when max_components is at most this fraction of the samples. Range [0, 1].
  double spectra_fraction = 0.25;
  // Throws OptionsError ("PcaOptions.FIELD = VALUE: RULE", formats/options.h).
  void Check() const;
};

struct PcaResult {
  Eigen::VectorXd mean;       // #D
  Eigen::MatrixXd basis;      // #D by #K, orthonormal columns, by decreasing variance
  Eigen::VectorXd variance;   // #K eigenvalues of the sample covariance (divisor samples - 1)
  Eigen::MatrixXd scores;     // #K by #samples: coefficients of each (centred) sample
  double total_variance = 0;  // sum of all eigenvalues (trace of the covariance), also those not kept
  bool used_spectra = false;
  Eigen::VectorXd StdDev() const { return variance.cwiseSqrt(); }
};

// `samples`: #D by #samples, one face vector (eq. 2 or 3) per column. Needs >= 2 samples.
// Throws OptionsError for bad options or input.
PcaResult ComputePca(const Eigen::MatrixXd& samples, const PcaOptions& options = {});

// The model file's block of eq. (5) for a PCA result (float32, statismo 0.9, no noise), on the mesh `cells`
// with representer `representer_name`; the caller sets the block's reference points.
PcaBlock MakePcaBlock(const PcaResult& pca, const Eigen::Matrix3Xi& cells, const std::string& representer_name);

}  // namespace mm
