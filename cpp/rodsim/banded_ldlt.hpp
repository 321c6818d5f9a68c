// Symmetric banded matrix and its in-place LDL^T factorisation, O(N b^2) time and O(N b) memory
// with no allocation after construction. A non-positive pivot is reported (not hidden) so the
// caller can regularise: the unprojected rod Hessian is almost always positive definite.
#pragma once
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace rodsim {

class BandedLDLT {
 public:
  BandedLDLT() = default;
  BandedLDLT(int n, int half_bandwidth) { resize(n, half_bandwidth); }

  void resize(int n, int half_bandwidth) {
    n_ = n;
    b_ = half_bandwidth;
    w_ = b_ + 1;
    a_.assign(static_cast<size_t>(n_) * w_, 0.0);
    l_.assign(static_cast<size_t>(n_) * w_, 0.0);
    d_.assign(n_, 0.0);
    dinv_.assign(n_, 0.0);
    tmp_.assign(w_, 0.0);
  }
  int size() const { return n_; }
  int half_bandwidth() const { return b_; }

  void set_zero() { std::fill(a_.begin(), a_.end(), 0.0); }
  // Lower-band storage: entry (i, j), j <= i, i - j <= b, lives at a_[i * w + (j - i + b)].
  double& at(int i, int j) { return a_[static_cast<size_t>(i) * w_ + (j - i + b_)]; }
  double at(int i, int j) const { return a_[static_cast<size_t>(i) * w_ + (j - i + b_)]; }
  // Add v to the symmetric pair (i, j) and (j, i); only the lower triangle is stored.
  void add(int i, int j, double v) {
    if (j > i) std::swap(i, j);
    at(i, j) += v;
  }
  double diag(int i) const { return at(i, i); }

  // Replace row and column i by the identity (a prescribed dof).
  void pin(int i) {
    for (int j = std::max(0, i - b_); j < i; ++j) at(i, j) = 0.0;
    for (int k = i + 1; k <= std::min(n_ - 1, i + b_); ++k) at(k, i) = 0.0;
    at(i, i) = 1.0;
  }

  // Factor A + shift I = L D L^T. Returns false on a pivot <= rel_tol * |A_ii + shift|.
  bool factor(double shift = 0.0, double rel_tol = 1e-14) {
    // The rod's band (half bandwidth 10) gets a version the compiler can unroll.
    if (b_ == 10) return factor_impl<10>(shift, rel_tol);
    return factor_impl<0>(shift, rel_tol);
  }

  // After a factor() that failed at pivot k with value D_kk <= 0: v = L^-T e_k on rows 0..k, zero
  // below, so v^T (A + shift I) v = D_kk (the leading block is L D L^T with that pivot). That is a
  // direction of non-positive curvature, the leading sub-structure's softest mode with the rest
  // held (Gill & Murray 1974; More & Sorensen 1979). Returns D_kk, or +inf if the last factor()
  // succeeded or its failed pivot was not finite.
  template <class Vec>
  double negative_curvature(Vec& v) const {
    for (int i = 0; i < n_; ++i) v[i] = 0.0;
    if (failed_row_ < 0 || !std::isfinite(failed_pivot_)) return std::numeric_limits<double>::infinity();
    const int k = failed_row_;
    v[k] = 1.0;
    for (int i = k - 1; i >= 0; --i) {
      double s = 0.0;
      for (int m = i + 1; m <= std::min(k, i + b_); ++m) s -= l_[static_cast<size_t>(m) * w_ + (i - m + b_)] * v[m];
      v[i] = s;
    }
    return failed_pivot_;
  }

  // Solve (L D L^T) x = rhs in place.
  template <class Vec>
  void solve(Vec& x) const {
    for (int i = 0; i < n_; ++i) {
      const double* li = &l_[static_cast<size_t>(i) * w_];
      double s = x[i];
      for (int j = std::max(0, i - b_); j < i; ++j) s -= li[j - i + b_] * x[j];
      x[i] = s;
    }
    for (int i = 0; i < n_; ++i) x[i] *= dinv_[i];
    for (int i = n_ - 1; i >= 0; --i) {
      double s = x[i];
      for (int k = i + 1; k <= std::min(n_ - 1, i + b_); ++k) s -= l_[static_cast<size_t>(k) * w_ + (i - k + b_)] * x[k];
      x[i] = s;
    }
  }

  // y = A x (for tests and residual checks).
  template <class Vec>
  void multiply(const Vec& x, Vec& y) const {
    for (int i = 0; i < n_; ++i) y[i] = 0.0;
    for (int i = 0; i < n_; ++i) {
      for (int j = std::max(0, i - b_); j < i; ++j) {
        const double v = at(i, j);
        y[i] += v * x[j];
        y[j] += v * x[i];
      }
      y[i] += at(i, i) * x[i];
    }
  }

 private:
  // B > 0: the half bandwidth as a compile-time constant (must equal b_); 0: b_ at run time.
  template <int B>
  bool factor_impl(double shift, double rel_tol) {
    const int b = B > 0 ? B : b_, w = b + 1;
    failed_row_ = -1;
    for (int i = 0; i < n_; ++i) {
      const int j0 = std::max(0, i - b);
      double* li = &l_[static_cast<size_t>(i) * w];
      const double* ai = &a_[static_cast<size_t>(i) * w];
      // tmp[j] = L(i, j) * D(j) accumulates row i of L D.
      const double aii = ai[b] + shift;
      double di = aii;
      for (int j = j0; j < i; ++j) {
        const double* lj = &l_[static_cast<size_t>(j) * w];
        double s = ai[j - i + b];
        const int k0 = std::max(j0, j - b);
        for (int k = k0; k < j; ++k) s -= tmp_[k - j0] * lj[k - j + b];
        tmp_[j - j0] = s;  // = L(i, j) * D(j)
        const double lij = s * dinv_[j];
        li[j - i + b] = lij;
        di -= lij * s;
      }
      if (!(di > rel_tol * std::abs(aii)) || !std::isfinite(di)) {
        failed_row_ = i;
        failed_pivot_ = di;
        return false;
      }
      d_[i] = di;
      dinv_[i] = 1.0 / di;
      li[b] = 1.0;
    }
    return true;
  }

  int n_ = 0, b_ = 0, w_ = 1;
  int failed_row_ = -1;        // the pivot the last factor() stopped at (-1: it succeeded)
  double failed_pivot_ = 0.0;  // its value D_kk
  std::vector<double> a_, l_, d_, dinv_, tmp_;
};

}  // namespace rodsim
