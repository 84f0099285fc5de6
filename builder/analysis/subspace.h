// How expression and identity variations relate (seed paper section 2.5): principal angles between the
// subspaces they span (Bjorck and Golub 1973, the paper's reference 4) and the residual variance ratio
// var(R) / var(E) of the expression set after projecting it onto the identity subspace.
#pragma once

#include <Eigen/Core>

namespace mm {

// Principal angles (radians, ascending) between span(a) and span(b): QR of each, then the singular values of
// Qa^T Qb are the cosines. Returns min(rank a, rank b) angles.
Eigen::VectorXd PrincipalAngles(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b);

// `centred`: #D by #m samples minus their mean (the set E); `basis`: #D by #k, orthogonal columns (any
// length: the projection divides by |s_j|^2 as in the paper). Returns sum |r_i|^2 / sum |e_i|^2, where r_i
// is e_i minus its projection onto span(basis) (the set R of section 2.5).
double ResidualVarianceRatio(const Eigen::MatrixXd& centred, const Eigen::MatrixXd& basis);

}  // namespace mm
