// See stepper.hpp.
#include "stepper.hpp"

namespace rodsim {

Stepper::Stepper(const SimParams& p, Potential& potential, NewtonSolver& newton, Assembly& assembly,
                 const Constraints& constraints, SimState& state, Record& record)
    : p_(p), pot_(potential), newton_(newton), a_(assembly), cons_(constraints), s_(state), rec_(record) {
  qn_ = pstart_ = pend_ = pendall_ = g_rec_ = VecX::Zero(s_.q.size());
}

void Stepper::resize_lag(size_t capacity) {
  lag_capacity_ = capacity;
  for (auto& st : stack_) st.lag.assign(capacity, ContactLag());
  ensure_snapshots();
  for (auto& st : stack_) assign(st, s_);
}

void Stepper::ensure_snapshots() {
  // Sized by max_halvings, which the settings may change between calls.
  const size_t want = static_cast<size_t>(p_.max_halvings) + 2;
  if (stack_.size() == want) return;
  const size_t had = stack_.size();
  stack_.resize(want);
  for (size_t k = had; k < want; ++k) {
    stack_[k].lag.assign(lag_capacity_, ContactLag());
    assign(stack_[k], s_);
  }
}

void Stepper::renew_lag() {
  if (!s_.lag_valid) pot_.renew_lag(s_, a_, rec_);
}

void Stepper::commit(const VecX& q, double h, bool dynamic) {
  // The committed state's forces and lag (the inertia term still holds this step's prediction).
  pot_.evaluate(q, a_, true, false, &rec_);
  g_rec_ = a_.gradient();
  if (dynamic) s_.v = (q - qn_) / h;
  else s_.v.setZero();
  s_.q = q;
  pot_.end_step(rec_, s_);
  s_.time += dynamic ? h : 0.0;
  s_.steps += 1;
}

bool Stepper::interval(double h, bool dynamic, double f0, double f1, int depth, const VecX* guess, StepResult& res) {
  assign(stack_[depth], s_);
  for (int i : cons_.list()) pend_[i] = pstart_[i] + f1 * (pendall_[i] - pstart_[i]);
  StepInfo info;
  info.h = h;
  info.dynamic = dynamic;
  // A static solve that is halved also ramps the loads (continuation).
  info.load_scale = dynamic ? 1.0 : load0_ + f1 * (load1_ - load0_);
  info.ramp = f1;
  qn_ = s_.q;
  pot_.begin_solve(info, s_);
  int it = 0;
  bool ok = newton_.solve(s_.q, guess, cons_.list(), pend_, dynamic ? p_.max_newton : p_.max_newton_static, it);
  res.iterations += it;
  if (ok) {
    commit(newton_.q(), h, dynamic);
    ok = s_.q.allFinite() && s_.v.allFinite() && std::isfinite(rec_.max_force);
    if (ok) {
      res.max_wall_force = std::max(res.max_wall_force, rec_.max_force);
      return true;
    }
  }
  assign(s_, stack_[depth]);
  if (depth >= p_.max_halvings) return false;
  res.halvings += 1;
  const double fm = 0.5 * (f0 + f1);
  return interval(0.5 * h, dynamic, f0, fm, depth + 1, nullptr, res) &&
         interval(0.5 * h, dynamic, fm, f1, depth + 1, nullptr, res);
}

StepResult Stepper::step(int nsteps) {
  StepResult res;
  ensure_snapshots();
  for (int k = 0; k < nsteps; ++k) {
    renew_lag();
    assign(stack_.back(), s_);
    for (int i : cons_.list()) s_.target[i] += s_.presc_vel[i] * p_.dt;
    pstart_ = s_.q;
    pendall_ = s_.target;
    if (!interval(p_.dt, true, 0.0, 1.0, 0, nullptr, res)) {
      assign(s_, stack_.back());
      res.ok = false;
      return res;
    }
  }
  return res;
}

StepResult Stepper::static_solve(int load_steps) {
  StepResult res;
  ensure_snapshots();
  renew_lag();
  assign(stack_.back(), s_);
  const SimState& s0 = stack_.back();
  pstart_ = s_.q;
  pendall_ = s_.target;
  const int steps = std::max(1, load_steps);
  for (int k = 1; k <= steps && res.ok; ++k) {
    load0_ = static_cast<double>(k - 1) / steps;
    load1_ = static_cast<double>(k) / steps;
    // Prescribed targets ramp with the loads.
    for (int i : cons_.list()) {
      pstart_[i] = s_.q[i];
      pendall_[i] = s0.q[i] + load1_ * (s_.target[i] - s0.q[i]);
    }
    if (!interval(1.0, false, 0.0, 1.0, 0, nullptr, res)) {
      assign(s_, stack_.back());
      res.ok = false;
    }
  }
  load0_ = 0.0;
  load1_ = 1.0;
  return res;
}

void Stepper::save() {
  ensure_snapshots();
  renew_lag();
  assign(stack_.back(), s_);
}

bool Stepper::substep(double h, const VecX* guess, StepResult& res) {
  renew_lag();
  pstart_ = s_.q;
  pendall_ = s_.target;
  return interval(h, true, 0.0, 1.0, 0, guess, res);
}

void Stepper::rollback() { assign(s_, stack_.back()); }

}  // namespace rodsim
