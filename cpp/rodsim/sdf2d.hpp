// Signed distance field of a 2D lumen sampled on a pixel grid (positive inside, metres),
// evaluated with a uniform cubic B-spline: C2, so the contact Hessian is continuous, and it
// reproduces a linear field exactly, so the wall position of a locally straight wall is kept.
#pragma once
#include <algorithm>
#include <cmath>
#include <vector>
#include "vec.hpp"

namespace rodsim {

struct Sdf2dSample {
  double value;
  Eigen::Vector2d grad;
  Eigen::Matrix2d hess;
};

class Sdf2d {
 public:
  Sdf2d() = default;
  // values: row-major (rows = y, cols = x); grid point (r, c) at (c * spacing, r * spacing).
  Sdf2d(std::vector<double> values, int rows, int cols, double spacing)
      : v_(std::move(values)), rows_(rows), cols_(cols), h_(spacing) {
    // The B-spline's derivative along x (y) is a convex combination of neighbouring grid
    // differences along x (y) over h, so |grad| <= |(max |dv_x|, max |dv_y|)| / h everywhere.
    double lx = 0.0, ly = 0.0;
    for (int r = 0; r < rows_; ++r)
      for (int c = 0; c < cols_; ++c) {
        const double v = v_[static_cast<size_t>(r) * cols_ + c];
        if (c + 1 < cols_) lx = std::max(lx, std::abs(v_[static_cast<size_t>(r) * cols_ + c + 1] - v));
        if (r + 1 < rows_) ly = std::max(ly, std::abs(v_[static_cast<size_t>(r + 1) * cols_ + c] - v));
      }
    lip_ = std::hypot(lx, ly) / h_;
  }

  bool empty() const { return v_.empty(); }
  double spacing() const { return h_; }
  int rows() const { return rows_; }
  int cols() const { return cols_; }
  // A Lipschitz constant of the field (a bound on |grad|).
  double lipschitz() const { return lip_; }
  double max_value() const {
    double m = -1e300;
    for (double x : v_) m = std::max(m, x);
    return m;
  }

  // Value only (cheap path for inactive contact checks).
  double value(double x, double y) const {
    double wu[4], wv[4];
    int iu, iv;
    weights(x / h_, iu, wu, nullptr, nullptr);
    weights(y / h_, iv, wv, nullptr, nullptr);
    double s = 0.0;
    for (int b = 0; b < 4; ++b) {
      const int r = clampi(iv + b - 1, rows_);
      double row = 0.0;
      for (int a = 0; a < 4; ++a) row += wu[a] * v_[static_cast<size_t>(r) * cols_ + clampi(iu + a - 1, cols_)];
      s += wv[b] * row;
    }
    return s;
  }

  Sdf2dSample eval(double x, double y) const {
    double wu[4], wv[4], du[4], dv[4], ddu[4], ddv[4];
    int iu, iv;
    weights(x / h_, iu, wu, du, ddu);
    weights(y / h_, iv, wv, dv, ddv);
    double s = 0, sx = 0, sy = 0, sxx = 0, sxy = 0, syy = 0;
    for (int b = 0; b < 4; ++b) {
      const int r = clampi(iv + b - 1, rows_);
      double row = 0, rowd = 0, rowdd = 0;
      for (int a = 0; a < 4; ++a) {
        const double g = v_[static_cast<size_t>(r) * cols_ + clampi(iu + a - 1, cols_)];
        row += wu[a] * g;
        rowd += du[a] * g;
        rowdd += ddu[a] * g;
      }
      s += wv[b] * row;
      sx += wv[b] * rowd;
      sy += dv[b] * row;
      sxx += wv[b] * rowdd;
      sxy += dv[b] * rowd;
      syy += ddv[b] * row;
    }
    const double ih = 1.0 / h_;
    Sdf2dSample out;
    out.value = s;
    out.grad = Eigen::Vector2d(sx * ih, sy * ih);
    out.hess << sxx * ih * ih, sxy * ih * ih, sxy * ih * ih, syy * ih * ih;
    return out;
  }

 private:
  static int clampi(int i, int n) { return i < 0 ? 0 : (i >= n ? n - 1 : i); }
  // Cubic B-spline weights of the four control points floor(u)-1 .. floor(u)+2.
  static void weights(double u, int& i, double* w, double* d, double* dd) {
    const double fl = std::floor(u);
    i = static_cast<int>(fl);
    const double t = u - fl, t2 = t * t, t3 = t2 * t, m = 1.0 - t;
    w[0] = m * m * m / 6.0;
    w[1] = (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0;
    w[2] = (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0;
    w[3] = t3 / 6.0;
    if (d) {
      d[0] = -0.5 * m * m;
      d[1] = 1.5 * t2 - 2.0 * t;
      d[2] = -1.5 * t2 + t + 0.5;
      d[3] = 0.5 * t2;
      dd[0] = m;
      dd[1] = 3.0 * t - 2.0;
      dd[2] = -3.0 * t + 1.0;
      dd[3] = t;
    }
  }

  std::vector<double> v_;
  int rows_ = 0, cols_ = 0;
  double h_ = 1.0;
  double lip_ = 0.0;
};

}  // namespace rodsim
