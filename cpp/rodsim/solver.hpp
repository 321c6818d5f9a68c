// Implicit discrete-elastic-rod simulator: backward Euler written as minimisation of the
// incremental potential E(q) = |q - q_pred|^2_M / (2 h^2) + U_elastic + U_contact + U_friction
// + U_external, solved by Newton with a backtracking line search on a banded LDL^T.
// Backward Euler damps a mode of angular frequency w at a rate of about w^2 h / 2 per second.
// Robustness: a failed solve halves the step (bounded); a failure at the smallest step rolls
// the state back to the last good one and reports it; nothing throws out of a step.
#pragma once
#include <array>
#include <vector>
#include "banded_ldlt.hpp"
#include "barrier.hpp"
#include "contact.hpp"
#include "drive.hpp"
#include "elastic.hpp"
#include "friction.hpp"
#include "rod.hpp"

namespace rodsim {

struct SimParams {
  double dt = 1e-3;                 // time step of step() [s]
  Vec3 gravity = Vec3::Zero();      // [m/s^2]
  double tol_x = 1e-8;              // Newton stops when every position update is below this [m]
  double tol_theta = 1e-6;          // ... and every twist update below this [rad]
  int max_newton = 100;  // a snap-through or a tip rolling along a wall converges slowly but steadily
  int max_halvings = 4;             // a failed step is retried as 2, 4, ... 2^max_halvings steps
  int line_search_max = 30;
  int expand_steps = 4;             // an accepted full Newton step may be doubled up to this often (0: never)
  bool predictor = false;           // start drive commands from the slid wire (measured: more iterations)
  bool spin_predictor = true;       // start rotation commands from the wire spun rigidly about itself
  double max_step = 1e-3;           // cap on any node's position update per Newton iteration [m]
  double dhat = 1e-4;               // barrier activation gap [m]
  double kappa = 100.0;             // barrier stiffness [N/m]
  double penalty = 0.0;             // > 0: quadratic penalty of this stiffness instead of the barrier [N/m]
  double max_penetration = 2e-4;    // penalty only: a state deeper than this into a wall is rejected [m]
  double friction_eps = 1e-6;       // slip below which friction sticks (a displacement per step) [m]
  double friction_ys = 1e-5;        // slip over which mu falls from static to kinetic [m]
  bool friction = true;
  double sample_spacing = 6e-4;     // contact samples along edges at most this far apart [m]
  int min_samples = 2;              // contact samples per edge at least
};

// A friction contact lagged from the start of a step: normal force and tangent plane frozen.
struct ContactLag {
  int sample = 0, surface = 0;
  double lambda = 0, mu_s = 0, mu_k = 0;
  Vec3 t1, t2;   // tangent basis at the contact
  Vec3 c;        // surface-point displacement per unit twist: -r (t x n)
  Vec3 p0;       // contact point at the step start
  double theta0 = 0;
};

// Everything that evolves; snapshot()/restore() copy it whole.
struct SimState {
  VecX q, v;                      // dofs and their velocities
  std::vector<Vec3> a1, tang;     // time-parallel reference frames and tangents per edge
  std::vector<double> ref_twist;  // per vertex
  double end_angle = 0;           // unwrapped angle of the last edge (end moment)
  std::vector<ContactLag> lag;    // lagged friction contacts (size = capacity)
  int nlag = 0;
  bool lag_valid = false;
  VecX target, presc_vel;         // prescribed values at the end of the next step, and rates
  DriveState drive;
  double time = 0;
  long steps = 0;
};

struct Sample {
  int edge;
  double s;                 // position along the edge in [0, 1]
  std::array<int, 7> idx;   // x_a(3), theta_edge, x_b(3)
};

struct CommandResult {
  bool ok = true;           // false: rolled back
  int iterations = 0;
  int halvings = 0;
  double max_wall_force = 0;
};

class Simulator {
 public:
  Simulator(const RodSpec& spec, const SimParams& params);

  // --- set-up -------------------------------------------------------------
  const RodModel& model() const { return m_; }
  SimParams& params() { return p_; }
  Environment& environment() { return env_; }
  void environment_changed();                   // call after editing the environment
  void clamp(const std::vector<int>& nodes, const std::vector<int>& twist_edges);
  void fix_coordinate(int axis);               // hold one coordinate of every node (planar problems)
  void release_all();
  void set_prescribed_positions(const std::vector<int>& nodes, const std::vector<Vec3>& x);
  void set_prescribed_twist(const std::vector<int>& edges, const std::vector<double>& theta);
  void set_prescribed_velocity(const std::vector<int>& nodes, const std::vector<Vec3>& v);
  void set_prescribed_twist_rate(const std::vector<int>& edges, const std::vector<double>& w);
  void set_node_forces(const std::vector<Vec3>& f);
  void set_end_moment(double M, const Vec3& axis);
  void set_drive(const std::vector<Vec3>& path, double s_base, int base_nodes);

  // --- time stepping -------------------------------------------------------
  CommandResult step(int nsteps);               // nsteps of dt
  // Minimise U (no inertia) from the current state, ramping loads and prescribed motion over
  // load_steps (continuation); max_iterations > 0 overrides max_newton for this solve.
  CommandResult static_solve(int load_steps = 1, int max_iterations = 0);
  CommandResult command(double advance, double rotate, int substeps, double duration);

  // --- state and diagnostics -------------------------------------------------
  const SimState& state() const { return s_; }
  void restore(const SimState& s);
  std::vector<Vec3> positions() const;
  std::vector<double> twist() const;
  double infeasible_margin() const;             // min over samples and surfaces of (sdf - r) [m]
  double total_energy(const VecX& q, VecX* grad, Eigen::MatrixXd* hess);
  double elastic_energy(const VecX& q);
  VecX elastic_gradient(const VecX& q);
  Eigen::MatrixXd elastic_hessian(const VecX& q);
  const VecX& last_gradient() const { return g_rec_; }   // full gradient of the last step's final state
  const std::vector<Vec3>& contact_forces() const { return fn_node_; }
  const std::vector<Vec3>& friction_forces() const { return ff_node_; }
  const std::vector<Sample>& samples() const { return samples_; }
  bool is_prescribed(int dof) const { return presc_[dof] != 0; }
  const std::vector<char>& prescribed_mask() const { return presc_; }

 private:
  struct Terms {
    double inertia_w = 0;   // 1/h^2, or 0 for a static solve
    bool elastic = true, external = true, contact = true, friction = true;
    bool record = false;    // record contact/friction forces and build the next friction lag
  };
  double evaluate(const VecX& q, const Terms& t, bool grad, bool hess);
  bool compute_frames(const VecX& q);
  void reset_reference();
  void accept_reference();
  void add_local11(const std::array<int, 11>& idx, const Mat11& H);
  void add_local7(const std::array<int, 7>& idx, const Eigen::Matrix<double, 7, 7>& H);
  bool factor_and_solve();
  void pin_prescribed();
  bool solve_increment(double h, bool dynamic, int& iterations);
  bool step_interval(double h, bool dynamic, double f0, double f1, int depth, CommandResult& res);
  void apply_prescribed_fraction(double f0, double f1);
  void build_samples();
  void refresh_lag();
  void commit(double h, bool dynamic);
  bool finite_state() const;
  void drive_targets(double s_base, double theta_base);
  void predict_slide(double ds, double dphi, bool extrapolate);
  void predict_spin(double dphi);
  void push_guess_inside(int first);

  RodModel m_;
  SimParams p_;
  Environment env_;
  SimState s_;
  std::vector<char> presc_;
  std::vector<int> presc_list_;
  std::vector<Vec3> fext_;
  double end_moment_ = 0;
  double load_scale_ = 1.0, load0_ = 0.0, load1_ = 1.0;  // static continuation
  Vec3 end_axis_ = Vec3::UnitZ();
  Path path_;
  int drive_nodes_ = 0;
  std::vector<Sample> samples_;

  // Work space (allocated once).
  VecX q_, qn_, qpred_, g_, dq_, qtrial_, qexp_, g_rec_, pstart_, pend_, pendall_;
  BandedLDLT band_;
  Eigen::MatrixXd dense_;
  Eigen::LLT<Eigen::MatrixXd> llt_;
  std::vector<Vec3> a1w_, tw_, m1_, m2_;
  std::vector<double> rtw_, len_;
  std::vector<Vec3> ref_a1_, ref_tang_;   // frames the current iterate's frames are transported from
  std::vector<double> ref_rt_;
  double end_angle_w_ = 0, end_ref_ = 0;
  std::vector<ContactLag> lag_next_;
  int nlag_next_ = 0;
  std::vector<int> lag_index_;  // (sample, surface) -> entry of the current lag, -1 if none
  std::vector<Vec3> fn_node_, ff_node_;
  double max_force_rec_ = 0, min_margin_rec_ = 0;
  std::vector<SimState> stack_;   // saved states for halving and rollback
  VecX guess_;                    // Newton start predicted by the drive
  std::vector<double> arc_;
  bool guess_valid_ = false, use_guess_ = false;
  double guess_ds_ = 0, guess_dphi_ = 0, slide_ds_ = 0;
  bool slide_active_ = false;
  double spin_ = 0.0;  // rotation of the current drive substep when it only rotates
  int n_active_ = 0;  // contact samples inside the barrier zone at the last evaluation
  int n_stick_ = 0, n_slip_ = 0;  // lagged friction contacts sticking / slipping there (debug output)
};

}  // namespace rodsim
