// See barrier_contact.hpp.
#include "barrier_contact.hpp"

#include <limits>

#include "../barrier.hpp"

namespace rodsim {

bool BarrierContact::add(const VecX& q, Assembly& a, Record* rec) {
  const Environment& env = ctx_.env;
  const int ns = env.count();
  if (ns == 0) return true;
  const RodModel& m = ctx_.model;
  const double dhat = ctx_.params.dhat, kappa = ctx_.params.kappa;
  const bool grad = a.wants_gradient(), hess = a.wants_hessian();
  const bool need_derivs = grad || hess || rec;
  if (hess) {
    if (active_.capacity() == 0) active_.reserve(ctx_.samples.size() * Environment::kMaxSurfaces);
    active_.clear();
  }
  VecX& g = a.gradient();
  SurfacePoint sp[Environment::kMaxSurfaces];
  Eigen::Matrix<double, 7, 7> H7;
  const std::vector<Sample>& samples = ctx_.samples;
  if (last_v_.size() != samples.size() || env_gen_ != env.generation()) {
    last_p_.assign(samples.size(), Vec3::Zero());
    last_v_.assign(samples.size(), -std::numeric_limits<double>::infinity());
    env_gen_ = env.generation();
  }
  const double lip = env.lipschitz();
  for (int k = 0; k < static_cast<int>(samples.size()); ++k) {
    const Sample& smp = samples[k];
    const double s = smp.s, r = m.radius[smp.edge];
    const Vec3 p = sample_point(smp, q);
    // Broad phase (exact): every surface value is lip-Lipschitz where positive, so a sample whose
    // least value at its last evaluated point exceeds the barrier zone by more than lip times its
    // motion since is outside the zone of every surface now, and adds nothing.
    if (last_v_[k] - lip * (p - last_p_[k]).norm() >= r + dhat + 1e-9) continue;
    // One pass over the surfaces: derivatives only of those within the barrier zone (with a margin
    // far above round-off), and no lumen evaluation for a sample well inside the catheter.
    const double zone = r + dhat + 1e-12;
    env.evaluate(p, need_derivs ? zone : -std::numeric_limits<double>::infinity(), sp, zone);
    bool active = false;
    double least = std::numeric_limits<double>::infinity();
    for (int c = 0; c < ns; ++c) {
      const double d = sp[c].d - r;
      if (!(d > 0.0)) return false;
      if (d < dhat) active = true;
      least = std::min(least, sp[c].d);
    }
    last_p_[k] = p;
    last_v_[k] = least;
    if (!active) continue;
    for (int c = 0; c < ns; ++c) {
      const double d = sp[c].d - r;
      if (d >= dhat) continue;
      const BarrierValue bv = ipc_barrier(d, dhat);
      a.add_energy(kappa * bv.b);
      if (!need_derivs) continue;
      const Vec3 gp = kappa * bv.db * sp[c].grad;
      if (grad) {
        g.segment<3>(smp.idx[0]) += (1.0 - s) * gp;
        g.segment<3>(smp.idx[4]) += s * gp;
      }
      if (hess) {
        const Mat3 Hp = kappa * (bv.ddb * sp[c].grad * sp[c].grad.transpose() + bv.db * sp[c].hess);
        H7.setZero();
        H7.block<3, 3>(0, 0) = (1.0 - s) * (1.0 - s) * Hp;
        H7.block<3, 3>(0, 4) = (1.0 - s) * s * Hp;
        H7.block<3, 3>(4, 0) = (1.0 - s) * s * Hp;
        H7.block<3, 3>(4, 4) = s * s * Hp;
        a.add_hessian<7>(smp.idx, H7);
        if (active_.size() < active_.capacity() && sp[c].grad.squaredNorm() > 0.0)
          active_.push_back(Active{smp.idx[0], smp.idx[4], s, sp[c].grad, sp[c].hess});
      }
      if (rec) {
        rec->normal_force[m.node_a(smp.edge)] -= (1.0 - s) * gp;
        rec->normal_force[m.node_b(smp.edge)] -= s * gp;
        const double gn = sp[c].grad.norm();
        if (gn > 0 && !rec->contacts_full()) {
          ContactPoint cp;
          cp.sample = k;
          cp.surface = c;
          cp.lambda = std::abs(kappa * bv.db) * gn;
          cp.normal = sp[c].grad / gn;
          cp.p = p;
          cp.theta = q[smp.idx[3]];
          cp.catheter = sp[c].catheter;
          rec->contacts.push_back(cp);
        }
      }
    }
  }
  return true;
}

void BarrierContact::curve(const VecX& dq, VecX& c) {
  if (active_.empty()) return;
  if (weight_.size() != static_cast<size_t>(dq.size())) weight_.assign(dq.size(), 0.0);
  // Per node, the interpolation-weighted mean of its samples' normal corrections.
  for (const Active& k : active_) {
    const Vec3 dp = (1.0 - k.s) * dq.segment<3>(k.a) + k.s * dq.segment<3>(k.b);
    const Vec3 corr = (-0.5 * dp.dot(k.hess * dp) / k.grad.squaredNorm()) * k.grad;
    c.segment<3>(k.a) += (1.0 - k.s) * corr;
    c.segment<3>(k.b) += k.s * corr;
    weight_[k.a] += 1.0 - k.s;
    weight_[k.b] += k.s;
  }
  for (const Active& k : active_) {
    for (int i : {k.a, k.b}) {
      if (weight_[i] > 0.0) {
        c.segment<3>(i) /= weight_[i];
        weight_[i] = 0.0;  // each node once
      }
    }
  }
}

}  // namespace rodsim
