// See assembly.hpp.
#include "assembly.hpp"

#include <algorithm>

namespace rodsim {

void Assembly::resize(int ndof, bool banded) {
  n_ = ndof;
  banded_ = banded;
  g_ = VecX::Zero(ndof);
  if (banded) {
    band_.resize(ndof, kRodHalfBandwidth);
    dense_.resize(0, 0);
  } else {
    dense_ = Eigen::MatrixXd::Zero(ndof, ndof);
    llt_ = Eigen::LLT<Eigen::MatrixXd>(ndof);
  }
}

void Assembly::begin(bool gradient, bool hessian) {
  grad_ = gradient;
  hess_ = hessian;
  E_ = 0.0;
  if (gradient) g_.setZero();
  if (hessian) {
    if (banded_) band_.set_zero();
    else dense_.setZero();
    dense_shift_ = 0.0;
  }
}

void Assembly::pin(int i) {
  g_[i] = 0.0;
  if (banded_) {
    band_.pin(i);
  } else {
    dense_.row(i).setZero();
    dense_.col(i).setZero();
    dense_(i, i) = 1.0;
  }
}

bool Assembly::factor(double shift) {
  if (banded_) return band_.factor(shift);
  // The shift goes onto the stored diagonal (the dense matrix is not needed unshifted again).
  dense_.diagonal().array() += shift - dense_shift_;
  dense_shift_ = shift;
  llt_.compute(dense_);
  return llt_.info() == Eigen::Success;
}

void Assembly::solve(VecX& x) {
  if (banded_) band_.solve(x);
  else llt_.solveInPlace(x);
}

double Assembly::max_abs_diagonal() const {
  double d = 0.0;
  if (banded_) {
    for (int i = 0; i < n_; ++i) d = std::max(d, std::abs(band_.diag(i)));
  } else if (n_ > 0) {
    d = dense_.diagonal().cwiseAbs().maxCoeff();
  }
  return d;
}

Eigen::MatrixXd Assembly::hessian_dense() const {
  if (!banded_) return dense_;
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(n_, n_);
  for (int i = 0; i < n_; ++i)
    for (int j = std::max(0, i - band_.half_bandwidth()); j <= i; ++j) H(i, j) = H(j, i) = band_.at(i, j);
  return H;
}

}  // namespace rodsim
