// A polyline parametrised by arc length: the guiding catheter's axis the robot drive pushes
// the wire along (drive.hpp).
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

}  // namespace rodsim
