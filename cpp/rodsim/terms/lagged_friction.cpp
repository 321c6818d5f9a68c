// See lagged_friction.hpp.
#include "lagged_friction.hpp"

#include "../friction.hpp"

namespace rodsim {

void LaggedFriction::resize(size_t capacity) {
  next_.assign(capacity, ContactLag());
  index_.assign(capacity, -1);
}

bool LaggedFriction::add(const VecX& q, Assembly& a, Record* rec) {
  const SimState& st = ctx_.state;
  const SimParams& p = ctx_.params;
  if (!p.friction || !st.lag_valid) return true;
  const FrictionLaw law{p.friction_eps, p.friction_ys};
  const bool grad = a.wants_gradient(), hess = a.wants_hessian();
  VecX& g = a.gradient();
  Eigen::Vector2d gu;
  Eigen::Matrix2d Hu;
  Eigen::Matrix<double, 3, 2> T;
  Eigen::Matrix<double, 7, 7> H7;
  for (int k = 0; k < st.nlag; ++k) {
    const ContactLag& L = st.lag[k];
    if (L.lambda <= 0 || L.mu_s <= 0) continue;
    const Sample& smp = ctx_.samples[L.sample];
    const double s = smp.s;
    const Vec3 w = sample_point(smp, q) - L.p0 + L.c * (q[smp.idx[3]] - L.theta0);
    T.col(0) = L.t1;
    T.col(1) = L.t2;
    const Eigen::Vector2d u = T.transpose() * w;
    a.add_energy(friction_term(u, L.lambda, L.mu_s, L.mu_k, law, (grad || rec) ? &gu : nullptr, hess ? &Hu : nullptr));
    if (grad || rec) {
      const Vec3 gw = T * gu;
      if (grad) {
        g.segment<3>(smp.idx[0]) += (1.0 - s) * gw;
        g.segment<3>(smp.idx[4]) += s * gw;
        g[smp.idx[3]] += L.c.dot(gw);
      }
      if (rec) {
        rec->friction_force[ctx_.model.node_a(smp.edge)] -= (1.0 - s) * gw;
        rec->friction_force[ctx_.model.node_b(smp.edge)] -= s * gw;
      }
    }
    if (hess) {
      // J^T Hw J for the slip's Jacobian J = [(1 - s) I, c, s I] (dofs x_a, theta, x_b), by blocks.
      const Mat3 Hw = T * Hu * T.transpose();
      const Vec3 Hc = Hw * L.c;
      const double s0 = 1.0 - s;
      H7.block<3, 3>(0, 0) = (s0 * s0) * Hw;
      H7.block<3, 3>(0, 4) = (s0 * s) * Hw;
      H7.block<3, 3>(4, 0) = (s0 * s) * Hw;
      H7.block<3, 3>(4, 4) = (s * s) * Hw;
      H7.block<3, 1>(0, 3) = s0 * Hc;
      H7.block<3, 1>(4, 3) = s * Hc;
      H7.block<1, 3>(3, 0) = s0 * Hc.transpose();
      H7.block<1, 3>(3, 4) = s * Hc.transpose();
      H7(3, 3) = L.c.dot(Hc);
      a.add_hessian<7>(smp.idx, H7);
    }
  }
  return true;
}

void LaggedFriction::build(const Record& rec, SimState& s) {
  const RodModel& m = ctx_.model;
  const Environment& env = ctx_.env;
  const int ns = env.count();
  const double eps = ctx_.params.friction_eps;
  const bool anchors = s.lag_valid;
  if (anchors)
    for (int k = 0; k < s.nlag; ++k) index_[static_cast<size_t>(s.lag[k].sample) * ns + s.lag[k].surface] = k;
  int n = 0;
  for (const ContactPoint& cp : rec.contacts) {
    if (n >= static_cast<int>(next_.size())) break;
    const int j = ctx_.samples[cp.sample].edge;
    const Vec3& nrm = cp.normal;
    ContactLag& L = next_[n++];
    L.sample = cp.sample;
    L.surface = cp.surface;
    L.lambda = cp.lambda;
    // A surface's own coefficients, else the catheter's where its wall was touched, else the rod's.
    const double ms = env.mu_s(cp.surface) >= 0 ? env.mu_s(cp.surface) : cp.catheter ? env.catheter_mu_s() : -1.0;
    const double mk = env.mu_k(cp.surface) >= 0 ? env.mu_k(cp.surface) : cp.catheter ? env.catheter_mu_k() : -1.0;
    L.mu_s = ms >= 0 ? ms : m.mu_s[j];
    L.mu_k = mk >= 0 ? mk : m.mu_k[j];
    if (L.mu_k > L.mu_s) L.mu_k = L.mu_s;
    L.t1 = any_perpendicular(nrm);
    L.t2 = nrm.cross(L.t1);
    L.c = -m.radius[j] * ctx_.frames.tangent(j).cross(nrm);
    L.p0 = cp.p;
    L.theta0 = cp.theta;
    const int prev = anchors ? index_[static_cast<size_t>(cp.sample) * ns + cp.surface] : -1;
    if (prev >= 0) {
      // A persisting contact keeps its stick anchor (as an offset on the current tangent plane),
      // dragged to eps behind the contact point once it slipped.
      const ContactLag& P = s.lag[prev];
      Vec3 w = cp.p - P.p0 + P.c * (L.theta0 - P.theta0);
      w -= w.dot(nrm) * nrm;
      const double wn = w.norm();
      L.p0 = wn <= eps ? Vec3(cp.p - w) : Vec3(cp.p - (eps / wn) * w);
    }
  }
  if (anchors)
    for (int k = 0; k < s.nlag; ++k) index_[static_cast<size_t>(s.lag[k].sample) * ns + s.lag[k].surface] = -1;
  std::swap(s.lag, next_);
  s.nlag = n;
  s.lag_valid = true;
}

}  // namespace rodsim
