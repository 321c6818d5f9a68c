// Contact samples along the rod's edges: points p = (1 - s) x_a + s x_b, dense enough that an
// edge cannot cut a corner of the lumen (SimParams::sample_spacing, or the rod's own per-edge
// spacing; min_samples), shared by the barrier contact and the lagged friction.
#pragma once
#include <algorithm>
#include <array>
#include <cmath>
#include <vector>
#include "check.hpp"
#include "rod.hpp"

namespace rodsim {

struct Sample {
  int edge;
  double s;                // position along the edge in [0, 1]
  std::array<int, 7> idx;  // global dofs x_a(3), theta_edge, x_b(3)
};

inline Vec3 sample_point(const Sample& smp, const VecX& q) {
  return (1.0 - smp.s) * q.segment<3>(smp.idx[0]) + smp.s * q.segment<3>(smp.idx[4]);
}

inline std::vector<Sample> contact_samples(const RodModel& m, double spacing, int min_samples) {
  constexpr double kMaxSamples = 1e7;  // a bound on memory whatever the settings
  auto edge_spacing = [&](int j) { return m.sample_spacing.empty() ? spacing : m.sample_spacing[j]; };
  double total = 0;
  for (int j = 0; j < m.ne; ++j) total += std::max<double>(min_samples, std::ceil(m.rest_len[j] / edge_spacing(j)));
  check_field(total <= kMaxSamples, "sample_spacing: would need more than 1e7 contact samples");
  std::vector<Sample> out;
  out.reserve(static_cast<size_t>(total) + 1);
  for (int j = 0; j < m.ne; ++j) {
    const int cnt = std::max(min_samples, static_cast<int>(std::ceil(m.rest_len[j] / edge_spacing(j) - 1e-9)));
    const int a = m.node_a(j), b = m.node_b(j);
    Sample smp;
    smp.edge = j;
    for (int k = 0; k < 3; ++k) {
      smp.idx[k] = m.xdof(a) + k;
      smp.idx[4 + k] = m.xdof(b) + k;
    }
    smp.idx[3] = m.tdof(j);
    for (int k = 0; k < cnt; ++k) {
      smp.s = static_cast<double>(k) / cnt;
      out.push_back(smp);
    }
    if (!m.closed && j == m.ne - 1) {
      smp.s = 1.0;
      out.push_back(smp);
    }
  }
  return out;
}

}  // namespace rodsim
