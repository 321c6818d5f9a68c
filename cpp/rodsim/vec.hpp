// Small fixed-size Eigen types shared by every rodsim module (SI units throughout).
#pragma once
#include <Eigen/Dense>
#include <cmath>

namespace rodsim {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using VecX = Eigen::VectorXd;

// Skew matrix [a]x with [a]x b = a x b.
inline Mat3 cross_matrix(const Vec3& a) {
  Mat3 m;
  m << 0.0, -a.z(), a.y(), a.z(), 0.0, -a.x(), -a.y(), a.x(), 0.0;
  return m;
}

inline Vec3 any_perpendicular(const Vec3& t) {
  // Deterministic unit vector perpendicular to the unit vector t.
  const Vec3 ref = std::abs(t.z()) < 0.9 ? Vec3(0.0, 0.0, 1.0) : Vec3(1.0, 0.0, 0.0);
  return ref.cross(t).normalized();
}

}  // namespace rodsim
