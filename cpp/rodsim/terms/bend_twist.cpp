// See bend_twist.hpp.
#include "bend_twist.hpp"

#include "../elastic.hpp"

namespace rodsim {

bool BendTwist::add(const VecX& q, Assembly& a, Record*) {
  const RodModel& m = ctx_.model;
  const RodFrames& fr = ctx_.frames;
  const bool grad = a.wants_gradient(), hess = a.wants_hessian();
  VecX& g = a.gradient();
  Vec11 gl;
  Mat11 Hl;
  for (int v = 0; v < m.nv; ++v) {
    const int e = m.ve[v], f = m.vf[v];
    const auto& ix = m.vidx[v];
    const VertexGeometry geo = vertex_geometry(q.segment<3>(ix[0]), q.segment<3>(ix[4]), q.segment<3>(ix[8]), fr.m1(e),
                                               fr.m2(e), fr.m1(f), fr.m2(f));
    double twist = q[m.tdof(f)] - q[m.tdof(e)] + fr.reference_twist(v);
    if (m.closed && v == 0) twist += m.total_twist;
    if (grad) gl.setZero();
    if (hess) Hl.setZero();
    a.add_energy(bend_twist_energy(geo, m.EIv[v], m.GJv[v], m.vor_len[v], m.k1r[v], m.k2r[v], twist, m.twist_rest[v],
                                   grad ? &gl : nullptr, hess ? &Hl : nullptr));
    if (grad)
      for (int k = 0; k < 11; ++k) g[ix[k]] += gl[k];
    if (hess) a.add_hessian<11>(ix, Hl);
  }
  return true;
}

}  // namespace rodsim
