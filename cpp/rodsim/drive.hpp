// The robot's roller drive as a prescribed proximal boundary: the base nodes sit on the
// catheter path at arc length s_base + S_k (S_k their rest arc length from node 0) and the
// base edge's material angle is theta_base; a command advances s_base and turns theta_base.
#pragma once
#include <algorithm>
#include <vector>
#include "vec.hpp"

namespace rodsim {

// Polyline parametrised by arc length, extended straight beyond both ends.
class Path {
 public:
  Path() = default;
  explicit Path(std::vector<Vec3> pts) : p_(std::move(pts)) {
    s_.assign(p_.size(), 0.0);
    for (size_t i = 1; i < p_.size(); ++i) s_[i] = s_[i - 1] + (p_[i] - p_[i - 1]).norm();
  }
  bool empty() const { return p_.size() < 2; }
  double length() const { return s_.empty() ? 0.0 : s_.back(); }

  Vec3 point(double s) const {
    const size_t i = segment(s);
    const double L = s_[i + 1] - s_[i];
    const double t = L > 0 ? (s - s_[i]) / L : 0.0;
    return p_[i] + t * (p_[i + 1] - p_[i]);
  }
  Vec3 tangent(double s) const {
    const size_t i = segment(s);
    return (p_[i + 1] - p_[i]).normalized();
  }

 private:
  size_t segment(double s) const {
    // Segment index holding s; the end segments extrapolate.
    const auto it = std::upper_bound(s_.begin(), s_.end(), s);
    long i = static_cast<long>(it - s_.begin()) - 1;
    i = std::clamp(i, 0L, static_cast<long>(p_.size()) - 2);
    return static_cast<size_t>(i);
  }
  std::vector<Vec3> p_;
  std::vector<double> s_;
};

struct DriveState {
  double s_base = 0.0;      // path arc length of node 0 [m]
  double theta_base = 0.0;  // material angle of edge 0 [rad]
  double inserted = 0.0;    // total advance applied [m]
  double rotated = 0.0;     // total rotation applied [rad]
};

}  // namespace rodsim
