// Implicit discrete-elastic-rod simulator: the rod (rod.hpp), its free space (contact.hpp), the
// energy terms of the backward-Euler incremental potential (terms/), the Newton solver
// (newton.hpp), the stepper (stepper.hpp) and the robot drive (drive.hpp), behind one set-up and
// stepping interface. SI units throughout; std::invalid_argument for bad input, naming the field.
#pragma once
#include <memory>
#include <vector>
#include "assembly.hpp"
#include "constraints.hpp"
#include "contact.hpp"
#include "drive.hpp"
#include "newton.hpp"
#include "params.hpp"
#include "potential.hpp"
#include "rod.hpp"
#include "rod_frames.hpp"
#include "state.hpp"
#include "stepper.hpp"
#include "terms/external_loads.hpp"
#include "terms/grips.hpp"
#include "terms/lagged_friction.hpp"

namespace rodsim {

// Checks a rod description (the checks the simulator makes), without building a simulator.
void validate(const RodSpec& spec);

class Simulator {
 public:
  Simulator(const RodSpec& spec, const SimParams& params);
  Simulator(const Simulator&) = delete;
  Simulator& operator=(const Simulator&) = delete;

  // --- set-up -------------------------------------------------------------
  const RodModel& model() const { return m_; }
  const SimParams& params() const { return p_; }
  void set_params(const SimParams& p);  // contact sampling stays as constructed
  const Environment& environment() const { return env_; }
  // 2D lumen: signed distances [m] row-major (rows = y) on a grid of `spacing` [m], channel depth [m].
  void set_lumen2d(std::vector<double> sdf, int rows, int cols, double spacing, double depth);
  void set_tube_lumen(std::vector<TubeSegment> tubes);  // 3D vessel tree
  // Guiding catheter interior (with the drive line's tubes); mu < 0: the rod's own coefficients.
  void set_catheter(std::vector<TubeSegment> tubes, double mu_s = -1.0, double mu_k = -1.0);
  void clear_lumen();
  void add_plane(const Vec3& point, const Vec3& normal, double mu_s, double mu_k);  // mu < 0: the rod's own
  void add_cylinder(const Vec3& point, const Vec3& axis, double radius, double mu_s, double mu_k);
  void clear_obstacles();

  void clamp(const std::vector<int>& nodes, const std::vector<int>& twist_edges);
  void constrain_to_plane(int axis);
  void release();  // every constraint, the drive's included
  void set_prescribed_positions(const std::vector<int>& nodes, const std::vector<Vec3>& x);
  void set_prescribed_twist(const std::vector<int>& edges, const std::vector<double>& theta);
  void set_prescribed_velocity(const std::vector<int>& nodes, const std::vector<Vec3>& v);
  void set_prescribed_twist_rate(const std::vector<int>& edges, const std::vector<double>& w);
  void set_node_forces(const std::vector<Vec3>& f);
  void set_end_moment(double M, const Vec3& axis);
  void set_drive(const std::vector<Vec3>& path, double s_base, int base_nodes);
  // Grips (the roller pair, a hemostasis valve) and the roller drive that moves the driven grip.
  int add_grip(const GripSpec& g);
  void clear_grips();
  void set_roller_drive();
  const std::vector<GripLag>& grips() const { return s_.grips; }
  const GripSpec& grip_spec(int k) const { return grips_->spec(k); }

  // --- time stepping -------------------------------------------------------
  StepResult step(int nsteps);
  StepResult static_solve(int load_steps);
  StepResult command(double advance, double rotate, int substeps, double duration);

  // --- state and diagnostics -------------------------------------------------
  const SimState& state() const { return s_; }
  void restore(const SimState& s);
  std::vector<Vec3> positions() const;
  std::vector<double> twist() const;
  double clearance() const;  // min over samples and surfaces of (sdf - r) [m]
  // Elastic (stretch + bend-twist) energy, gradient and Hessian at q, frames from the state.
  double elastic_energy(const VecX& q);
  VecX elastic_gradient(const VecX& q);
  Eigen::MatrixXd elastic_hessian(const VecX& q);
  // Force [N] or torque [N m] each prescribed dof's constraint exerted on the rod at the last
  // committed step (zero at free dofs).
  VecX reactions() const;
  const std::vector<Vec3>& contact_normal_forces() const { return rec_.normal_force; }
  const std::vector<Vec3>& friction_forces() const { return rec_.friction_force; }
  const std::vector<char>& prescribed_mask() const { return cons_.mask(); }

 private:
  void environment_changed();
  double evaluate_elastic(const VecX& q, bool gradient, bool hessian);

  RodModel m_;
  SimParams p_;
  Environment env_;
  SimState s_;
  std::vector<Sample> samples_;
  RodFrames frames_;
  TermContext ctx_;
  Assembly assembly_;
  Record rec_;
  Potential potential_;
  ExternalLoads* loads_ = nullptr;      // owned by potential_
  LaggedFriction* friction_ = nullptr;  // owned by potential_
  Grips* grips_ = nullptr;              // owned by potential_
  Constraints cons_;
  NewtonSolver newton_;
  Stepper stepper_;
  Drive drive_;
};

}  // namespace rodsim
