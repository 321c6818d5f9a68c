// Newton's method on the incremental potential: a direction from the factorised Hessian
// (regularised by a diagonal shift only when a pivot is not positive), a trust cap on the
// position update, a curvilinear backtracking (Armijo) search q + a dq + a^2 c with the terms'
// second-order correction c (a node sliding round a curved wall), an expansion of full steps along which the
// energy still falls steeply, and convergence on the size of the update (tol_x, tol_theta). A
// converged iterate whose exact Hessian is indefinite is a saddle (a column past Euler's load held
// straight by symmetry), not a minimum: the solver leaves it along a direction of negative curvature.
#pragma once
#include <vector>
#include "assembly.hpp"
#include "params.hpp"
#include "potential.hpp"

namespace rodsim {

class NewtonSolver {
 public:
  // angle_dof[i]: dof i is an angle [rad] (else a length [m]); the tolerances and the step cap
  // apply per kind.
  NewtonSolver(const SimParams& p, Potential& potential, Assembly& assembly, std::vector<char> angle_dof);

  // Minimise from guess (if given and feasible) or else from start, with the dofs in `pinned`
  // held at their values in `pinned_values`. On success q() is the minimiser and the potential's
  // frames are those of q(). iterations counts every Newton iteration taken.
  bool solve(const VecX& start, const VecX* guess, const std::vector<int>& pinned, const VecX& pinned_values,
             int max_iterations, int& iterations);
  const VecX& q() const { return q_; }

 private:
  bool direction();  // dq_ = -H^-1 g, regularised if need be
  // At a converged iterate: true if the exact Hessian there (the assembled one plus the terms'
  // exact remainders) is indefinite, with its direction of negative curvature in nc_.
  bool at_saddle(const std::vector<int>& pinned);
  // One backtracking step along nc_; true if it lowered E (q_, E and the frames are then the new point's).
  bool leave_saddle(double& E, const std::vector<int>& pinned);

  const SimParams& p_;
  Potential& pot_;
  Assembly& a_;
  std::vector<char> angle_;
  VecX q_, dq_, qtrial_, qexp_, c_;  // work space (allocated once)
  VecX nc_;                          // direction of negative curvature of the exact Hessian
  double nc_curvature_ = 0.0;        // nc_' H nc_ (< 0)
};

}  // namespace rodsim
