// IPC log barrier (Li et al. 2020): b(d) = -(d - dh)^2 ln(d / dh) for 0 < d < dh, else 0.
// C2 at d = dh, infinite at d = 0, so a line search that keeps d > 0 keeps nodes inside.
#pragma once
#include <cmath>
#include <limits>

namespace rodsim {

struct BarrierValue {
  double b, db, ddb;
};

inline BarrierValue ipc_barrier(double d, double dh) {
  if (d >= dh) return {0.0, 0.0, 0.0};
  if (!(d > 0.0)) {
    const double inf = std::numeric_limits<double>::infinity();
    return {inf, -inf, inf};
  }
  const double r = d - dh, l = std::log(d / dh);
  return {-r * r * l, -2.0 * r * l - r * r / d, -2.0 * l - 4.0 * r / d + r * r / (d * d)};
}

}  // namespace rodsim
