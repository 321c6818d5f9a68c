// Settings of the simulator and the outcome of a solve, SI units. Every setting is declared here
// once: the bindings expose this struct as it is and gwtool.rodsim.SimParams only converts units.
#pragma once
#include <cmath>
#include "vec.hpp"

namespace rodsim {

struct SimParams {
  // --- integrator: backward Euler, damping a mode of angular frequency w at about w^2 dt / 2 per s
  double dt = 1e-3;             // time step of Simulator::step [s]
  Vec3 gravity = Vec3::Zero();  // [m/s^2]
  // --- Newton (newton.cpp)
  double tol_x = 1e-8;          // converged when every position update is below this [m]
  double tol_theta = 1e-6;      // ... and every twist update below this [rad]
  int max_newton = 100;         // iterations per step; a snap-through or a tip rolling along a wall converges slowly but steadily
  int max_newton_static = 200;  // iterations per load increment of a static solve
  int line_search_max = 30;     // backtracking halvings of one Newton step
  int expand_steps = 4;         // doublings of a full step along which the energy still falls steeply (0: never)
  double max_step = 1e-3;       // cap on any node's position update per Newton iteration [m]
  // --- stepper (stepper.cpp)
  int max_halvings = 4;         // a failed step is retried as 2, 4, ... 2^max_halvings steps
  // --- contact: IPC barrier kappa b(d, dhat) on d = sdf - r at samples along the edges
  double dhat = 1e-4;           // barrier activation gap [m]
  double kappa = 100.0;         // barrier stiffness [N/m]
  double sample_spacing = 6e-4; // contact samples at most this far apart along an edge [m] (fixed at construction)
  int min_samples = 2;          // contact samples per edge at least (fixed at construction)
  // --- friction: regularised Coulomb with the normal force lagged from the step start
  bool friction = true;
  double friction_eps = 1e-6;   // slip per step below which friction sticks [m]
  double friction_ys = 1e-5;    // slip over which mu falls from static to kinetic [m]
  // --- robot drive (drive.cpp); the paper's robot step is 0.4 mm or 33 deg
  bool spin_predictor = true;   // start rotation commands from the wire spun rigidly about itself
  double max_command_advance = 2e-3;       // a larger advance runs as equal sub-commands within this [m]
  double max_command_rotation = M_PI / 4;  // ... and a larger rotation [rad]
  int max_subcommands = 1000;   // a command that needs more sub-commands is rejected
};

// Throws std::invalid_argument naming the first invalid field.
void validate(const SimParams& p);

// Outcome of a step, a static solve or a robot command.
struct StepResult {
  bool ok = true;               // false: failed at the smallest step and rolled back (state unchanged)
  int iterations = 0;           // Newton iterations, all steps together
  int halvings = 0;             // how often a step was halved
  double max_wall_force = 0.0;  // largest per-node contact + friction force over the steps [N]
};

}  // namespace rodsim
