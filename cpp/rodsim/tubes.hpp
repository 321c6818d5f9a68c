// Free space inside a union of tapered tubes around centreline segments (3D vessel trees and
// the guiding catheter): d(p) = max_k [r_k(s) - |p - c_k(s)|], positive inside, metres.
// A uniform hash grid lists the segments near each cell so a query touches only a few.
#pragma once
#include <algorithm>
#include <cmath>
#include <vector>
#include "vec.hpp"

namespace rodsim {

struct TubeSegment {
  Vec3 a, b;
  double ra, rb;
};

struct TubeSample {
  double value;
  Vec3 grad;
  Mat3 hess;
};

class TubeSet {
 public:
  static constexpr double kFar = -1.0;  // value reported far from every tube (1 m outside)

  TubeSet() = default;
  explicit TubeSet(std::vector<TubeSegment> segs) : segs_(std::move(segs)) { build_grid(); }

  bool empty() const { return segs_.empty(); }
  const std::vector<TubeSegment>& segments() const { return segs_; }
  double max_radius() const {
    double m = 0;
    for (const auto& s : segs_) m = std::max({m, s.ra, s.rb});
    return m;
  }
  double min_radius() const {
    double m = 1e300;
    for (const auto& s : segs_) m = std::min({m, s.ra, s.rb});
    return m;
  }

  // Value, and if want_derivs also gradient and Hessian of the active (maximal) tube.
  TubeSample eval(const Vec3& p, bool want_derivs) const {
    TubeSample out;
    out.value = kFar;
    out.grad.setZero();
    out.hess.setZero();
    const long c = cell_of(p);
    if (c < 0) return out;
    int best = -1;
    double best_val = kFar, best_s = 0, best_rho = 0;
    Vec3 best_c = Vec3::Zero();
    for (int k = start_[c]; k < start_[c + 1]; ++k) {
      const TubeSegment& sg = segs_[items_[k]];
      const Vec3 ab = sg.b - sg.a;
      const double L2 = ab.squaredNorm();
      double s = L2 > 0 ? (p - sg.a).dot(ab) / L2 : 0.0;
      s = std::clamp(s, 0.0, 1.0);
      const Vec3 cp = sg.a + s * ab;
      const double rho = (p - cp).norm();
      const double val = sg.ra + (sg.rb - sg.ra) * s - rho;
      if (val > best_val) {
        best_val = val;
        best = items_[k];
        best_s = s;
        best_rho = rho;
        best_c = cp;
      }
    }
    if (best < 0) return out;
    out.value = best_val;
    if (!want_derivs) return out;
    const TubeSegment& sg = segs_[best];
    const Vec3 ab = sg.b - sg.a;
    const double L2 = ab.squaredNorm();
    const bool interior = best_s > 0.0 && best_s < 1.0 && L2 > 0;
    const double rho = std::max(best_rho, 1e-12);
    const Vec3 n = (p - best_c) / rho;
    out.grad = -n;
    Mat3 P = Mat3::Identity() - n * n.transpose();
    if (interior) {
      const Vec3 ax = ab / std::sqrt(L2);
      out.grad += (sg.rb - sg.ra) * ab / L2;
      P -= ax * ax.transpose();
    }
    out.hess = -P / rho;
    return out;
  }

 private:
  long cell_of(const Vec3& p) const {
    if (segs_.empty()) return -1;
    long idx[3];
    for (int k = 0; k < 3; ++k) {
      const double u = (p[k] - lo_[k]) / cell_;
      if (!(u >= 0.0) || u >= dims_[k]) return -1;
      idx[k] = static_cast<long>(u);
    }
    return (idx[2] * dims_[1] + idx[1]) * dims_[0] + idx[0];
  }

  void build_grid() {
    if (segs_.empty()) return;
    const double rmax = max_radius();
    lo_ = Vec3::Constant(1e300);
    Vec3 hi = Vec3::Constant(-1e300);
    double total_len = 0;
    for (const auto& s : segs_) {
      lo_ = lo_.cwiseMin(s.a).cwiseMin(s.b);
      hi = hi.cwiseMax(s.a).cwiseMax(s.b);
      total_len += (s.b - s.a).norm();
    }
    // Cells about two radii wide, fewer if the grid would be huge.
    cell_ = std::max(2.0 * rmax, 1e-6);
    const double margin = 2.0 * rmax + cell_;
    lo_.array() -= margin;
    hi.array() += margin;
    for (;;) {
      long total = 1;
      for (int k = 0; k < 3; ++k) {
        dims_[k] = std::max(1L, static_cast<long>(std::ceil((hi[k] - lo_[k]) / cell_)));
        total *= dims_[k];
      }
      if (total <= 4000000) break;
      cell_ *= 1.5;
    }
    const long ncell = dims_[0] * dims_[1] * dims_[2];
    std::vector<std::vector<int>> lists(ncell);
    const double reach = rmax + std::sqrt(3.0) * cell_;  // cell diagonal covers any query point
    for (int si = 0; si < static_cast<int>(segs_.size()); ++si) {
      const auto& s = segs_[si];
      const Vec3 smin = s.a.cwiseMin(s.b).array() - reach;
      const Vec3 smax = s.a.cwiseMax(s.b).array() + reach;
      long i0[3], i1[3];
      for (int k = 0; k < 3; ++k) {
        i0[k] = std::clamp(static_cast<long>((smin[k] - lo_[k]) / cell_), 0L, dims_[k] - 1);
        i1[k] = std::clamp(static_cast<long>((smax[k] - lo_[k]) / cell_), 0L, dims_[k] - 1);
      }
      const Vec3 ab = s.b - s.a;
      const double L2 = ab.squaredNorm();
      for (long z = i0[2]; z <= i1[2]; ++z)
        for (long y = i0[1]; y <= i1[1]; ++y)
          for (long x = i0[0]; x <= i1[0]; ++x) {
            const Vec3 centre = lo_ + cell_ * Vec3(x + 0.5, y + 0.5, z + 0.5);
            double t = L2 > 0 ? (centre - s.a).dot(ab) / L2 : 0.0;
            t = std::clamp(t, 0.0, 1.0);
            const double dist = (centre - (s.a + t * ab)).norm();
            if (dist <= std::max(s.ra, s.rb) + 0.5 * std::sqrt(3.0) * cell_ + 1e-12)
              lists[(z * dims_[1] + y) * dims_[0] + x].push_back(si);
          }
    }
    start_.assign(ncell + 1, 0);
    for (long c = 0; c < ncell; ++c) start_[c + 1] = start_[c] + static_cast<int>(lists[c].size());
    items_.resize(start_[ncell]);
    for (long c = 0; c < ncell; ++c) std::copy(lists[c].begin(), lists[c].end(), items_.begin() + start_[c]);
    (void)total_len;
  }

  std::vector<TubeSegment> segs_;
  Vec3 lo_ = Vec3::Zero();
  double cell_ = 1.0;
  long dims_[3] = {1, 1, 1};
  std::vector<int> start_, items_;
};

}  // namespace rodsim
