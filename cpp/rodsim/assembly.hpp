// Energy, gradient and Hessian of the incremental potential at one iterate, as the energy terms
// add into it. The Hessian is stored banded (open rods: dofs ordered x0, theta0, x1, ... give a
// half bandwidth of 10) or dense (closed rods) behind one interface; factor() and solve() give
// the Newton direction. Storage is allocated once by resize(); nothing allocates afterwards.
#pragma once
#include <Eigen/Cholesky>
#include <array>
#include <limits>
#include "banded_ldlt.hpp"
#include "vec.hpp"

namespace rodsim {

class Assembly {
 public:
  static constexpr int kRodHalfBandwidth = 10;  // an 11-dof bend-twist stencil spans dofs 4i-4 .. 4i+6

  void resize(int ndof, bool banded);
  int size() const { return n_; }
  bool banded() const { return banded_; }

  // Start an evaluation: zero the energy and whatever is requested.
  void begin(bool gradient, bool hessian);
  bool wants_gradient() const { return grad_; }
  bool wants_hessian() const { return hess_; }

  void add_energy(double e) { E_ += e; }
  double energy() const { return E_; }
  VecX& gradient() { return g_; }
  const VecX& gradient() const { return g_; }

  void add_hessian_diagonal(int i, double v) {
    if (banded_) band_.at(i, i) += v;
    else dense_(i, i) += v;
  }
  // H into rows/columns idx (ascending global dofs, within the band when banded).
  template <int M>
  void add_hessian(const std::array<int, M>& idx, const Eigen::Matrix<double, M, M>& H) {
    if (banded_) {
      for (int a = 0; a < M; ++a)
        for (int b = 0; b <= a; ++b) band_.at(idx[a], idx[b]) += H(a, b);
    } else {
      for (int a = 0; a < M; ++a)
        for (int b = 0; b < M; ++b) dense_(idx[a], idx[b]) += H(a, b);
    }
  }

  // A prescribed dof: gradient zero, Hessian row and column replaced by the identity.
  void pin(int i);
  // Factor H + shift I; false on a non-positive pivot (the caller regularises).
  bool factor(double shift);
  // After a failed factor(): v with v^T (H + shift I) v = the returned value <= 0 (banded only;
  // +inf when there is none: the last factor() succeeded, or the matrix is dense).
  double negative_curvature(VecX& v) const {
    if (!banded_) return std::numeric_limits<double>::infinity();
    return band_.negative_curvature(v);
  }
  // x <- (H + shift I)^-1 x with the last successful factorisation.
  void solve(VecX& x);
  double max_abs_diagonal() const;
  double diagonal(int i) const { return banded_ ? band_.diag(i) : dense_(i, i); }
  // The Hessian as a dense symmetric matrix (tests and diagnostics).
  Eigen::MatrixXd hessian_dense() const;

 private:
  int n_ = 0;
  bool banded_ = true;
  bool grad_ = false, hess_ = false;
  double E_ = 0.0;
  VecX g_;
  BandedLDLT band_;
  Eigen::MatrixXd dense_;
  Eigen::LLT<Eigen::MatrixXd> llt_;
  double dense_shift_ = 0.0;  // shift already on the dense diagonal
};

}  // namespace rodsim
