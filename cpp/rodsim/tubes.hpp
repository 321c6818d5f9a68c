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
  // A Lipschitz constant of the value where it is positive (inside a tube, where every tube
  // with a positive value is listed in the query's cell): the max of the tubes' values, each with
  // |grad| = sqrt(1 + taper^2) along its side and 1 round its ends.
  double lipschitz() const { return lip_; }
  double min_radius() const {
    double m = 1e300;
    for (const auto& s : segs_) m = std::min({m, s.ra, s.rb});
    return m;
  }

  // The maximal tube at p: its value (kFar, seg < 0 far from every tube) and what its
  // derivatives need.
  struct Hit {
    int seg = -1;
    double value = kFar, s = 0, rho = 0;
    Vec3 c = Vec3::Zero();  // closest centreline point
  };

  Hit nearest(const Vec3& p) const {
    Hit h;
    const long c = cell_of(p);
    if (c < 0) return h;
    for (int k = start_[c]; k < start_[c + 1]; ++k) {
      const int si = items_[k];
      const TubeSegment& sg = segs_[si];
      const SegData& sd = data_[si];
      double s = (p - sg.a).dot(sd.ab) * sd.inv_l2;
      s = std::clamp(s, 0.0, 1.0);
      const Vec3 cp = sg.a + s * sd.ab;
      const double rho = (p - cp).norm();
      const double val = sg.ra + (sg.rb - sg.ra) * s - rho;
      if (val > h.value) {
        h.value = val;
        h.seg = si;
        h.s = s;
        h.rho = rho;
        h.c = cp;
      }
    }
    return h;
  }

  // Gradient and Hessian of the tube value at p (h from nearest(p), h.seg >= 0).
  void derivs(const Vec3& p, const Hit& h, Vec3& grad, Mat3& hess) const {
    const TubeSegment& sg = segs_[h.seg];
    const SegData& sd = data_[h.seg];
    const bool interior = h.s > 0.0 && h.s < 1.0 && sd.inv_l2 > 0;
    const double rho = std::max(h.rho, 1e-12);
    const Vec3 n = (p - h.c) / rho;
    grad = -n;
    Mat3 P = Mat3::Identity() - n * n.transpose();
    if (interior) {
      grad += (sg.rb - sg.ra) * sd.inv_l2 * sd.ab;
      P -= sd.axis * sd.axis.transpose();
    }
    hess = -P / rho;
  }

 private:
  struct SegData {
    Vec3 ab, axis;  // b - a and its direction
    double inv_l2;  // 1 / |b - a|^2 (0 for a degenerate segment)
  };

  long cell_of(const Vec3& p) const {
    if (segs_.empty()) return -1;
    long idx[3];
    for (int k = 0; k < 3; ++k) {
      const double u = (p[k] - lo_[k]) * inv_cell_;
      if (!(u >= 0.0) || u >= dims_[k]) return -1;
      idx[k] = static_cast<long>(u);
    }
    return (idx[2] * dims_[1] + idx[1]) * dims_[0] + idx[0];
  }

  void build_grid() {
    if (segs_.empty()) return;
    data_.resize(segs_.size());
    for (size_t i = 0; i < segs_.size(); ++i) {
      const Vec3 ab = segs_[i].b - segs_[i].a;
      const double L2 = ab.squaredNorm();
      data_[i].ab = ab;
      data_[i].inv_l2 = L2 > 0 ? 1.0 / L2 : 0.0;
      data_[i].axis = L2 > 0 ? Vec3(ab / std::sqrt(L2)) : Vec3::Zero();
      const double taper = L2 > 0 ? (segs_[i].rb - segs_[i].ra) / std::sqrt(L2) : 0.0;
      lip_ = std::max(lip_, std::sqrt(1.0 + taper * taper));
    }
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
    inv_cell_ = 1.0 / cell_;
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
  std::vector<SegData> data_;
  Vec3 lo_ = Vec3::Zero();
  double cell_ = 1.0, inv_cell_ = 1.0;
  double lip_ = 1.0;
  long dims_[3] = {1, 1, 1};
  std::vector<int> start_, items_;
};

}  // namespace rodsim
