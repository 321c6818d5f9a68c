// See stretch.hpp.
#include "stretch.hpp"

#include "../elastic.hpp"

namespace rodsim {

bool Stretch::add(const VecX& q, Assembly& a, Record*) {
  const RodModel& m = ctx_.model;
  const bool grad = a.wants_gradient(), hess = a.wants_hessian();
  VecX& g = a.gradient();
  Vec6 gs;
  Mat6 Hs;
  for (int j = 0; j < m.ne; ++j) {
    const int na = m.node_a(j), nb = m.node_b(j);
    a.add_energy(stretch_energy(q.segment<3>(m.xdof(na)), q.segment<3>(m.xdof(nb)), m.EA[j], m.rest_len[j],
                                grad ? &gs : nullptr, hess ? &Hs : nullptr));
    if (grad) {
      g.segment<3>(m.xdof(na)) += gs.segment<3>(0);
      g.segment<3>(m.xdof(nb)) += gs.segment<3>(3);
    }
    if (hess) a.add_hessian<6>(m.pair_dofs(na, nb), Hs);
  }
  return true;
}

void Stretch::add_exact_remainder(const VecX& q, Assembly& a) {
  // add() clamps a compressed edge's transverse stiffness N/|e| (I - t t^T), N < 0, at zero
  // (elastic.hpp); this adds it back: the term that makes a pushed column buckle.
  const RodModel& m = ctx_.model;
  Mat6 Hs;
  for (int j = 0; j < m.ne; ++j) {
    const int na = m.node_a(j), nb = m.node_b(j);
    const Vec3 e = q.segment<3>(m.xdof(nb)) - q.segment<3>(m.xdof(na));
    const double len = e.norm();
    const double N = m.EA[j] * (1.0 - m.rest_len[j] / len);
    if (!(N < 0.0)) continue;
    const Vec3 t = e / len;
    const Mat3 He = (N / len) * (Mat3::Identity() - t * t.transpose());
    Hs << He, -He, -He, He;
    a.add_hessian<6>(m.pair_dofs(na, nb), Hs);
  }
}

}  // namespace rodsim
