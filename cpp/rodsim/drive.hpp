// The robot's roller drive as a prescribed proximal boundary: the base nodes sit on the
// catheter path at arc length s_base + S_k (S_k their rest arc length from node 0) and the base
// edge's material angle is theta_base; a command advances s_base and turns theta_base, ramped
// over its substeps. A command beyond the drive's step limits (SimParams::max_command_advance,
// max_command_rotation) runs as the fewest equal sub-commands within them, each exactly like a
// command of its own (so rotate(90 deg) is rotate(45 deg) twice, and the simulated time grows
// with the count); one that would need more than max_subcommands is rejected. A rotation starts
// Newton from the wire spun rigidly about itself (the spin predictor).
// Two ways to hold the wire: attach() prescribes the base nodes on the path (the wire driven
// rigidly at its base), attach_rollers() leaves the whole wire free and moves the surface of the
// driven grip (terms/grips.hpp: the roller pair, which grips by friction and can slip).
#pragma once
#include <vector>
#include "constraints.hpp"
#include "params.hpp"
#include "path.hpp"
#include "rod.hpp"
#include "state.hpp"
#include "stepper.hpp"

namespace rodsim {

// Roller steps per sub-command at most (a bound on the work one command can ask for).
constexpr int kMaxRollerSubsteps = 10000;

class Drive {
 public:
  Drive(const RodModel& m, const SimParams& p, Constraints& constraints, Stepper& stepper, SimState& state);

  // Clamp nodes 0 .. base_nodes-1 and edge 0's twist to the path, node 0 at arc length s_base [m].
  void attach(const std::vector<Vec3>& path, double s_base, int base_nodes);
  // Drive the surface of the driven grip instead (its advance and rotation start at zero). A step
  // moves it at most step_advance [m] and step_rotation [rad], the grip's slip tolerance eps: from a
  // relaxed tie such a step stays within its stick range, where the tie is convex (friction.hpp); a
  // larger jump would start Newton with the grip already slipping, past the static peak of its tie,
  // and a load above mu_k N would then run away. A grip whose tolerance would take more than
  // kMaxRollerSubsteps steps for one sub-command (max_command_advance, max_command_rotation) is
  // refused, naming its fields (here and, if the limits change later, at the command).
  void attach_rollers(double step_advance, double step_rotation);
  void detach() {
    base_nodes_ = 0;
    rollers_ = false;
  }
  bool rollers() const { return rollers_; }

  // Advance [m] and rotate [rad] at the base over `substeps` implicit steps of duration/substeps
  // [s]; all or nothing (a failure rolls the whole command back and reports it).
  StepResult command(double advance, double rotate, int substeps, double duration);

 private:
  bool subcommand(double advance, double rotate, int substeps, double h, StepResult& res);
  // Roller steps a sub-command of this advance [m] and rotation [rad] needs; more than
  // kMaxRollerSubsteps throws std::invalid_argument naming the grip's fields.
  int roller_substeps(double advance, double rotate) const;
  void set_targets(double s_base, double theta_base);
  bool predict_spin(double dphi);

  const RodModel& m_;
  const SimParams& p_;
  Constraints& cons_;
  Stepper& stepper_;
  SimState& s_;
  Path path_;
  int base_nodes_ = 0;
  bool rollers_ = false;
  double roller_step_ = 0.0, roller_step_angle_ = 0.0;
  int bend_vertex_ = -1;  // first vertex with a rest curvature (the angled tip), -1 if none
  VecX guess_;            // the spin predictor's Newton start (allocated once)
};

}  // namespace rodsim
