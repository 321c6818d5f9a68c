// See rod_frames.hpp.
#include "rod_frames.hpp"

#include <string>

namespace rodsim {

void RodFrames::initial_state(const RodModel& m, const RodSpec& spec, SimState& s) {
  const std::vector<Vec3>& x = spec.positions.empty() ? spec.rest_positions : spec.positions;
  s.q = VecX::Zero(m.ndof);
  for (int i = 0; i < m.n; ++i) s.q.segment<3>(m.xdof(i)) = x[i];
  if (m.closed)
    for (int j = 0; j < m.ne; ++j) s.q[m.tdof(j)] = m.total_twist * j / m.ne;
  s.v = VecX::Zero(m.ndof);
  s.tang.resize(m.ne);
  s.a1.resize(m.ne);
  for (int j = 0; j < m.ne; ++j) {
    const Vec3 e = x[m.node_b(j)] - x[m.node_a(j)];
    check_field(e.norm() > 1e-12, "positions_mm: zero-length edge " + std::to_string(j));
    s.tang[j] = e.normalized();
  }
  const Vec3 rest_t0 = (spec.rest_positions[1] - spec.rest_positions[0]).normalized();
  check_field(rest_t0.dot(s.tang[0]) > -0.999, "positions_mm: first edge reversed against the rest shape");
  s.a1[0] = parallel_transport(m.rest_a1[0], rest_t0, s.tang[0]).normalized();
  for (int j = 1; j < m.ne; ++j) {
    check_field(s.tang[j - 1].dot(s.tang[j]) > -0.99, "positions_mm: the rod folds back on itself at node " + std::to_string(j));
    Vec3 a = parallel_transport(s.a1[j - 1], s.tang[j - 1], s.tang[j]);
    a -= a.dot(s.tang[j]) * s.tang[j];
    s.a1[j] = a.normalized();
  }
  s.ref_twist.resize(m.nv);
  for (int v = 0; v < m.nv; ++v) {
    const int e = m.ve[v], f = m.vf[v];
    s.ref_twist[v] = rodsim::reference_twist(s.a1[e], s.tang[e], s.a1[f], s.tang[f], 0.0);
  }
  s.target = s.q;
  s.presc_vel = VecX::Zero(m.ndof);
}

void RodFrames::reset(const SimState& s) {
  ref_a1_ = s.a1;
  ref_tang_ = s.tang;
  ref_rt_ = s.ref_twist;
}

bool RodFrames::compute(const VecX& q) {
  for (int j = 0; j < m_.ne; ++j) {
    const Vec3 e = q.segment<3>(m_.xdof(m_.node_b(j))) - q.segment<3>(m_.xdof(m_.node_a(j)));
    const double len = e.norm();
    // An edge squeezed below a tenth of its rest length is an invalid (not a stiff) state.
    if (!(len > 0.1 * m_.rest_len[j]) || !std::isfinite(len)) return false;
    const Vec3 t = e / len;
    if (t.dot(ref_tang_[j]) < -0.999) return false;  // an edge flipped within one step
    Vec3 a = parallel_transport(ref_a1_[j], ref_tang_[j], t);
    a -= a.dot(t) * t;
    a.normalize();
    tw_[j] = t;
    a1w_[j] = a;
    material_frame(a, t, q[m_.tdof(j)], m1_[j], m2_[j]);
  }
  for (int v = 0; v < m_.nv; ++v) {
    const int e = m_.ve[v], f = m_.vf[v];
    if (tw_[e].dot(tw_[f]) < -0.999) return false;  // a kink folded back
    rtw_[v] = rodsim::reference_twist(a1w_[e], tw_[e], a1w_[f], tw_[f], ref_rt_[v]);
  }
  return true;
}

void RodFrames::accept() {
  ref_a1_ = a1w_;
  ref_tang_ = tw_;
  ref_rt_ = rtw_;
}

void RodFrames::store(SimState& s) const {
  s.a1 = a1w_;
  s.tang = tw_;
  s.ref_twist = rtw_;
}

}  // namespace rodsim
