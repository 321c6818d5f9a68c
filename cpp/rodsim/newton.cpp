// See newton.hpp.
#include "newton.hpp"

#include <cstdio>
#include <cstdlib>
#include <limits>

namespace rodsim {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kMaxSaddleEscapes = 4;   // per solve: each lowers E, the bound only caps the work
constexpr double kSaddleSlope = 1e-2;  // |g.v| / |v'Hv| at most this at a saddle (v at the step cap)
constexpr int kSaddleHalvings = 9;     // a buckling mode lowers E within 1/256 of the step cap (3.9 um)

// RODSIM_DEBUG=1 prints every Newton iteration to stderr (read once).
bool debug_enabled() {
  static const bool on = std::getenv("RODSIM_DEBUG") != nullptr;
  return on;
}
}  // namespace

NewtonSolver::NewtonSolver(const SimParams& p, Potential& potential, Assembly& assembly, std::vector<char> angle_dof)
    : p_(p), pot_(potential), a_(assembly), angle_(std::move(angle_dof)) {
  const int n = static_cast<int>(angle_.size());
  q_ = dq_ = qtrial_ = qexp_ = c_ = nc_ = VecX::Zero(n);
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

bool NewtonSolver::at_saddle(const std::vector<int>& pinned) {
  // The assembled Hessian (that of the last direction, at q_ to within the converged step) is the
  // projected one; the exact one differs by the terms' remainders. Its LDL^T fails at a saddle.
  pot_.add_exact_remainder(q_, a_);
  for (int i : pinned) a_.pin(i);
  if (a_.factor(0.0)) return false;
  nc_curvature_ = a_.negative_curvature(nc_);
  return nc_curvature_ < 0.0;
}

bool NewtonSolver::leave_saddle(double& E, const std::vector<int>& pinned) {
  // Newton's step on the projected Hessian vanishes at a saddle, so it would stop there. Along
  // nc_ (nc' H nc = D_kk < 0) the energy falls to second order: E(q + a v) ~ E + a g.v +
  // a^2/2 v'Hv with v signed downhill and scaled to the step cap, then backtracked (Armijo on
  // that model; More & Sorensen 1979). The decrease must stand above round-off of E.
  for (int i : pinned) nc_[i] = 0.0;
  const int n = static_cast<int>(q_.size());
  double mx = 0, mt = 0;
  for (int i = 0; i < n; ++i) {
    const double v = std::abs(nc_[i]);
    if (angle_[i]) mt = std::max(mt, v);
    else mx = std::max(mx, v);
  }
  if (!(mx > 0.0 || mt > 0.0)) return false;
  const double sc = mx > 0.0 ? p_.max_step / mx : 0.1 / mt;
  const double curvature = nc_curvature_ * sc * sc;
  E = pot_.evaluate(q_, a_, true, false);  // the gradient at q_
  if (!std::isfinite(E)) return false;
  const double gv = sc * a_.gradient().dot(nc_);
  // A saddle is stationary along v: where the gradient along v is not small against the curvature,
  // Newton stopped on a stiff model (a barrier), not at a saddle.
  bool left = false;
  if (std::abs(gv) <= kSaddleSlope * std::abs(curvature)) {
    const double sign = gv > 0.0 ? -1.0 : 1.0;
    double alpha = 1.0;
    for (int ls = 0; ls < kSaddleHalvings && !left; ++ls, alpha *= 0.5) {
      qtrial_ = q_ + (sign * alpha * sc) * nc_;
      const double model = -alpha * std::abs(gv) + 0.5 * alpha * alpha * curvature;
      const double Et = pot_.evaluate(qtrial_, a_, false, false);
      left = std::isfinite(Et) && Et <= E + 1e-4 * model && E - Et > 1e-10 * std::abs(E);
      if (left && debug_enabled())
        std::fprintf(stderr, "saddle: left along negative curvature %.3e (g.v %.3e), alpha %g, E %.9e -> %.9e\n",
                     curvature, gv, alpha, E, Et);
    }
  }
  if (!left) {
    pot_.prepare(q_);  // the trials moved the frames
    return false;
  }
  q_ = qtrial_;
  pot_.accept();
  E = pot_.evaluate(q_, a_, true, true);
  return std::isfinite(E);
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
  int escapes = 0;  // saddles left in this solve
  // At a converged iterate: leave it if it is a saddle (then Newton goes on from the new point).
  auto escaped = [&] {
    if (escapes >= kMaxSaddleEscapes || !at_saddle(pinned) || !leave_saddle(E, pinned)) return false;
    ++escapes;
    return true;
  };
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
      // Within round-off of the minimum: keep q_ as the solution, unless it is a saddle.
      const bool done = conv || (mx < 100.0 * p_.tol_x && mt < 100.0 * p_.tol_theta);
      if (done && escaped()) continue;
      return done;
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
    if (conv) {
      if (escaped()) continue;
      return true;
    }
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
