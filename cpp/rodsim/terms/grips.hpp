// Grips: what holds the wire by friction at a fixed station of the drive line, the robot's roller
// pair (its surface moves with the commands) and the hemostasis valve at the catheter hub (fixed).
// A grip pinches whatever material lies at its station now (the wire slides through it):
//   - laterally a stiff spring pulls that point onto the grip axis (the rollers centre the wire);
//   - axially and in rotation a regularised Coulomb tie (friction.hpp) to the grip surface, with
//     capacity F = mu N (N the total normal force of the grip) and torque capacity T = mu N r (r
//     the wire radius there). The tie's stick regime is the grip's own elastic compliance (roller
//     rubber and drive train axially, the rotation stage in rotation): f1's initial stiffness is
//     2 F_s / eps, so eps = 2 F_s / k for a grip of stiffness k. Beyond eps it slips at
//     mu(y) from mu_s to mu_k, and a slipped tie's rest point is dragged along (as friction's
//     anchor is), so a stuck grip keeps its elastic deflection across steps and commands.
// The tie's rest point is stored in the grip surface's frame (SimState::grips), so the roller's
// motion over a step (DriveState::grip_from .. grip_to, ramped with StepInfo::ramp) moves it.
// Axial and rotational capacities are not coupled (a robot either advances or rotates).
#pragma once
#include <vector>
#include "term.hpp"

namespace rodsim {

struct GripSpec {
  Vec3 point = Vec3::Zero();   // station on the drive line [m]
  Vec3 axis = Vec3::UnitX();   // the drive line's direction there (unit)
  double normal_force = 0.0;   // total normal force pressing on the wire [N]
  double mu_s = 0.0, mu_k = 0.0;
  double axial_stiffness = 1e4;      // stick stiffness along the wire [N/m]
  double torsional_stiffness = 1e-3; // stick stiffness in rotation [N m/rad]
  double lateral_stiffness = 1e4;    // centring spring [N/m]
  bool driven = false;         // moves with the robot's commands (the rollers) or stays (a valve)
};

void validate(const GripSpec& g);

class Grips final : public EnergyTerm {
 public:
  using EnergyTerm::EnergyTerm;
  unsigned kind() const override { return kGrip; }

  // Adds a grip and locates its material point in s (rest at the current position: no deflection).
  void add_grip(const GripSpec& g, SimState& s);
  void clear(SimState& s);
  int count() const { return static_cast<int>(specs_.size()); }
  const GripSpec& spec(int k) const { return specs_[k]; }
  // The slip at which grip k's tie reaches its static capacity [m] and [rad] (infinite without friction).
  double slip_tolerance(int k) const;
  double slip_tolerance_angle(int k) const;

  void begin_solve(const StepInfo& st) override;
  bool add(const VecX& q, Assembly& a, Record* rec) override;
  void end_step(const Record&, SimState& s) override;
  void renew_lag(const Record&, SimState& s) override;

 private:
  struct Tie {
    double eps_a, eps_t, ys_t;  // slip tolerances [m], [rad]
  };
  Tie tie(int k) const;
  // Surface advance [m] and rotation [rad] of grip k at the end of the step being solved.
  double surface_advance(int k) const;
  double surface_angle(int k) const;
  // The edge and parameter of the material point at grip k's station, searched from `edge`.
  bool locate(int k, const VecX& q, int edge, int& out_edge, double& out_t) const;
  // Commit grip k at q: forces, drag of a slipped tie, and the material point moved to the station.
  void commit(int k, const VecX& q, GripLag& g, double adv, double ang, bool keep) const;

  std::vector<GripSpec> specs_;
  double ramp_ = 1.0;
};

}  // namespace rodsim
