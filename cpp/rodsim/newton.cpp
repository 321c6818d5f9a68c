// See newton.hpp.
#include "newton.hpp"

#include <cstdio>
#include <cstdlib>
#include <limits>

namespace rodsim {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

// RODSIM_DEBUG=1 prints every Newton iteration to stderr (read once).
bool debug_enabled() {
  static const bool on = std::getenv("RODSIM_DEBUG") != nullptr;
  return on;
}
}  // namespace

NewtonSolver::NewtonSolver(const SimParams& p, Potential& potential, Assembly& assembly, std::vector<char> angle_dof)
    : p_(p), pot_(potential), a_(assembly), angle_(std::move(angle_dof)) {
  const int n = static_cast<int>(angle_.size());
  q_ = dq_ = qtrial_ = qexp_ = c_ = VecX::Zero(n);
}

bool NewtonSolver::direction() {
  if (!a_.factor(0.0)) {
    // A non-positive pivot: the smallest shift (in decades from 1e-10 of the largest diagonal)
    // that makes H positive definite leaves a near-singular matrix whose step shoots along the
    // former negative direction; for an open rod twice that shift keeps the step moderate. A
    // closed rod (dense) keeps the first shift: with twice it, Michell's ring at 1.1x its
    // threshold no longer buckles within the step limits.
    double shift = 1e-10 * std::max(a_.max_abs_diagonal(), 1e-12);
    bool ok = false;
    for (int k = 0; k < 24 && !ok; ++k) {
      ok = a_.factor(shift);
      if (!ok) shift *= 10.0;
    }
    if (ok && a_.banded()) ok = a_.factor(2.0 * shift);
    if (debug_enabled()) {
      // The shift is uniform over lengths and angles: compare it with the twist stiffness.
      double twist_min = kInf;
      for (int i = 0; i < static_cast<int>(angle_.size()); ++i)
        if (angle_[i]) twist_min = std::min(twist_min, a_.diagonal(i));
      std::fprintf(stderr, "regularised shift %.3e ok %d (largest diagonal %.3e, smallest twist diagonal %.3e)\n", shift,
                   ok, a_.max_abs_diagonal(), twist_min);
    }
    if (!ok) return false;
  }
  a_.solve(dq_);
  return dq_.allFinite();
}

bool NewtonSolver::solve(const VecX& start, const VecX* guess, const std::vector<int>& pinned,
                         const VecX& pinned_values, int max_iterations, int& iterations) {
  double E = kInf;
  if (guess) {
    q_ = *guess;
    for (int i : pinned) q_[i] = pinned_values[i];
    E = pot_.evaluate(q_, a_, true, true);
  }
  if (!std::isfinite(E)) {
    q_ = start;
    for (int i : pinned) q_[i] = pinned_values[i];
    E = pot_.evaluate(q_, a_, true, true);
  }
  if (!std::isfinite(E)) return false;
  const int n = static_cast<int>(q_.size());
  VecX& g = a_.gradient();
  for (int it = 0; it < max_iterations; ++it) {
    ++iterations;
    for (int i : pinned) a_.pin(i);
    dq_ = -g;
    if (!direction()) return false;
    double mx = 0, mt = 0;  // largest position and angle updates
    for (int i = 0; i < n; ++i) {
      const double v = std::abs(dq_[i]);
      if (angle_[i]) mt = std::max(mt, v);
      else mx = std::max(mx, v);
    }
    if (mx > p_.max_step) {
      // Trust-region cap on the position update (a line search alone would accept an overshoot).
      const double sc = p_.max_step / mx;
      dq_ *= sc;
      mx *= sc;
      mt *= sc;
    }
    const bool conv = mx < p_.tol_x && mt < p_.tol_theta;
    const double gd = g.dot(dq_);
    const bool curved = pot_.curve(dq_, c_);
    if (curved)
      for (int i : pinned) c_[i] = 0.0;
    double alpha = 1.0, Et = kInf;
    bool accepted = false, derivs = false;
    for (int ls = 0; ls < p_.line_search_max; ++ls) {
      qtrial_ = q_ + alpha * dq_;
      if (curved) qtrial_ += (alpha * alpha) * c_;
      // The full step is accepted in most iterations: evaluate it with the gradient and Hessian
      // at once. Its frames are transported from q_, which is exactly what the re-evaluation
      // after accept() would compute, so that evaluation is saved.
      derivs = ls == 0 && !conv;
      Et = pot_.evaluate(qtrial_, a_, derivs, derivs);
      if (std::isfinite(Et) && Et <= E + 1e-4 * alpha * gd + 1e-13 * std::abs(E)) {
        accepted = true;
        break;
      }
      alpha *= 0.5;
    }
    if (!accepted) {
      // Within round-off of the minimum: keep q_ as the solution.
      return conv || (mx < 100.0 * p_.tol_x && mt < 100.0 * p_.tol_theta);
    }
    if (derivs && p_.expand_steps > 0 && g.dot(dq_) < 0.5 * gd) {
      // The energy still falls at more than half its initial rate at the end of the full step:
      // the quadratic model is too stiff along dq (a wedged tip creeping along a wall, an
      // approach to a snap), where Newton crawls. Double the step while that lowers the energy
      // further (within the step cap).
      double best = Et, s = 1.0;
      for (int k = 0; k < p_.expand_steps && 2.0 * s * mx <= p_.max_step; ++k) {
        qexp_ = q_ + (2.0 * s) * dq_;
        if (curved) qexp_ += (4.0 * s * s) * c_;
        const double Ee = pot_.evaluate(qexp_, a_, false, false);
        if (!(Ee < best)) break;
        best = Ee;
        s *= 2.0;
      }
      if (s > 1.0) {
        qtrial_ = q_ + s * dq_;
        if (curved) qtrial_ += (s * s) * c_;
        Et = pot_.evaluate(qtrial_, a_, true, true);
        if (!std::isfinite(Et)) return false;
        alpha = s;
      } else {
        pot_.prepare(qtrial_);  // the frames of the full step (the trials moved them)
      }
    }
    if (debug_enabled())
      std::fprintf(stderr, "it %d E %.6e gd %.3e alpha %g mx %.3e mt %.3e\n", it, E, gd, alpha, mx, mt);
    q_ = qtrial_;
    pot_.accept();
    if (conv) return true;
    if (derivs) {
      E = Et;
      continue;
    }
    // Re-evaluate with frames transported from the new iterate (exact gradient there).
    E = pot_.evaluate(q_, a_, true, true);
    if (!std::isfinite(E)) return false;
  }
  return false;
}

}  // namespace rodsim
