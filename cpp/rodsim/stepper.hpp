// Time stepping around the Newton solver: an implicit (backward Euler) step to the prescribed
// targets, retried as two half steps on failure (up to max_halvings deep); a static solve with
// continuation (loads and prescribed motion ramped over load increments, each halved on
// failure); commit of a converged step (velocities, frames, friction lag, recorded forces); and
// rollback: a failure at the smallest step restores the state of the step's (or command's)
// start and is reported, nothing throws. The snapshots are allocated once.
#pragma once
#include <vector>
#include "assembly.hpp"
#include "constraints.hpp"
#include "newton.hpp"
#include "params.hpp"
#include "potential.hpp"
#include "state.hpp"

namespace rodsim {

class Stepper {
 public:
  Stepper(const SimParams& p, Potential& potential, NewtonSolver& newton, Assembly& assembly,
          const Constraints& constraints, SimState& state, Record& record);

  // The environment changed: snapshots get lag storage of this capacity.
  void resize_lag(size_t capacity);

  StepResult step(int nsteps);            // nsteps of dt, targets advanced by their rates
  StepResult static_solve(int load_steps);  // minimise U (no inertia) to the targets, loads ramped

  // The pieces of a robot command (drive.cpp): save the state, step h to the current targets
  // (Newton started from guess if given and feasible), roll back to the saved state.
  void save();
  bool substep(double h, const VecX* guess, StepResult& res);
  void rollback();

  // Gradient of the full potential at the last committed state: at a prescribed dof, the force
  // (or torque) its constraint exerts on the rod [N, N m].
  const VecX& last_gradient() const { return g_rec_; }

 private:
  void ensure_snapshots();
  void renew_lag();
  bool interval(double h, bool dynamic, double f0, double f1, int depth, const VecX* guess, StepResult& res);
  void commit(const VecX& q, double h, bool dynamic);

  const SimParams& p_;
  Potential& pot_;
  NewtonSolver& newton_;
  Assembly& a_;
  const Constraints& cons_;
  SimState& s_;
  Record& rec_;
  std::vector<SimState> stack_;  // [depth] for halving, back() for the step or command
  size_t lag_capacity_ = 0;
  VecX qn_, pstart_, pend_, pendall_, g_rec_;
  double load0_ = 0.0, load1_ = 1.0;  // static continuation: load fraction at the increment's ends
};

}  // namespace rodsim
