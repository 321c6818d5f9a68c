// Reference and material frames of the discrete elastic rod (Bergou et al. 2008/2010):
// parallel transport between tangents, signed angles, and the reference twist that a
// time-parallel reference frame accumulates at each interior vertex.
#pragma once
#include "vec.hpp"

namespace rodsim {

// Rotate d by the minimal rotation taking unit tangent t1 to unit tangent t2:
// R = c I + [b]x + b b^T / (1 + c), with b = t1 x t2, c = t1 . t2 (undefined only for c = -1).
inline Vec3 parallel_transport(const Vec3& d, const Vec3& t1, const Vec3& t2) {
  const Vec3 b = t1.cross(t2);
  const double c = t1.dot(t2);
  if (c <= -1.0 + 1e-12) return -d;  // antiparallel: any half-turn; never reached for a smooth rod
  return c * d + b.cross(d) + (b.dot(d) / (1.0 + c)) * b;
}

// Rodrigues rotation of v about the unit axis by angle a.
inline Vec3 rotate_about(const Vec3& v, const Vec3& axis, double a) {
  const double c = std::cos(a), s = std::sin(a);
  return c * v + s * axis.cross(v) + (1.0 - c) * axis.dot(v) * axis;
}

// Angle from u to v measured about the unit axis (both roughly perpendicular to it).
inline double signed_angle(const Vec3& u, const Vec3& v, const Vec3& axis) {
  return std::atan2(u.cross(v).dot(axis), u.dot(v));
}

// Reference twist at the vertex between edges e (tangent te, frame ae) and f (tf, af),
// continued from its previous value so that it never wraps by 2 pi.
inline double reference_twist(const Vec3& ae, const Vec3& te, const Vec3& af, const Vec3& tf,
                              double previous) {
  Vec3 u = parallel_transport(ae, te, tf);
  u = rotate_about(u, tf, previous);
  return previous + signed_angle(u, af, tf);
}

// Material frame of an edge: the reference frame (a1, a2 = t x a1) rotated by theta about t.
inline void material_frame(const Vec3& a1, const Vec3& t, double theta, Vec3& m1, Vec3& m2) {
  const Vec3 a2 = t.cross(a1);
  const double c = std::cos(theta), s = std::sin(theta);
  m1 = c * a1 + s * a2;
  m2 = -s * a1 + c * a2;
}

}  // namespace rodsim
