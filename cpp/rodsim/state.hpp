// Everything that evolves during a simulation, as one value: snapshot() and restore() copy it
// whole, the stepper keeps copies for step halving and rollback.
#pragma once
#include <algorithm>
#include <vector>
#include "vec.hpp"

namespace rodsim {

// The robot drive's position (drive.hpp).
struct DriveState {
  double s_base = 0.0;      // catheter-path arc length of node 0 [m]
  double theta_base = 0.0;  // material angle of edge 0 [rad]
  double inserted = 0.0;    // total advance applied [m]
  double roller_angle = 0.0;  // total rotation applied [rad]
  // Roller drive (terms/grips.hpp): the driven grip surface's advance [m] and rotation [rad] at the
  // start and the end of the step being solved (equal outside a command).
  double grip_from = 0.0, grip_to = 0.0;
  double grip_angle_from = 0.0, grip_angle_to = 0.0;
};

// A grip's hold on the wire (terms/grips.hpp): the material point at its station and the tie's
// anchors in the frame of the grip surface, so that a stuck grip keeps its elastic deflection.
struct GripLag {
  int edge = -1;          // edge holding the material point at the station (-1: none)
  double t = 0.0;         // its position along the edge in [0, 1]
  double anchor = 0.0;    // axial coordinate of the tie's rest point, relative to the grip surface [m]
  double anchor_angle = 0.0;  // the edge angle at the tie's rest, relative to the grip surface [rad]
  double force = 0.0;     // axial force the grip exerts on the wire at the last committed step [N]
  double torque = 0.0;    // torque about the wire axis it exerts [N m]
  double slipped = 0.0;   // total axial slip of the wire through the grip so far [m]
  double slipped_angle = 0.0;  // total rotational slip [rad]
};

// A friction contact lagged from the start of a step: normal force and tangent plane frozen.
struct ContactLag {
  int sample = 0, surface = 0;
  double lambda = 0, mu_s = 0, mu_k = 0;  // normal force [N] and friction coefficients
  Vec3 t1, t2;    // tangent basis at the contact
  Vec3 c;         // surface-point displacement per unit twist: -r (t x n) [m/rad]
  Vec3 p0;        // stick anchor: where the contact point sat at the step start [m]
  double theta0 = 0;  // edge twist at the anchor [rad]
};

struct SimState {
  VecX q, v;                      // dofs (x0, theta0, x1, theta1, ...) and their rates
  std::vector<Vec3> a1, tang;     // time-parallel reference frames and tangents per edge
  std::vector<double> ref_twist;  // per vertex [rad]
  double end_angle = 0;           // unwrapped angle of the last edge about the end-moment axis [rad]
  std::vector<ContactLag> lag;    // lagged friction contacts (size = capacity, nlag used)
  int nlag = 0;
  bool lag_valid = false;         // false: rebuild the lag from the state before the next step
  VecX target, presc_vel;         // prescribed dof values at the end of the next step, and their rates
  DriveState drive;
  std::vector<GripLag> grips;     // one per grip, in the order they were added
  double time = 0;                // simulated time [s]
  long steps = 0;                 // committed steps
};

// dst = src, element-wise into existing storage: no allocation once the sizes match.
inline void assign(SimState& dst, const SimState& src) {
  dst.q = src.q;
  dst.v = src.v;
  dst.a1 = src.a1;
  dst.tang = src.tang;
  dst.ref_twist = src.ref_twist;
  dst.end_angle = src.end_angle;
  if (dst.lag.size() != src.lag.size()) dst.lag.resize(src.lag.size());
  std::copy(src.lag.begin(), src.lag.begin() + src.nlag, dst.lag.begin());
  dst.nlag = src.nlag;
  dst.lag_valid = src.lag_valid;
  dst.target = src.target;
  dst.presc_vel = src.presc_vel;
  dst.drive = src.drive;
  dst.grips = src.grips;
  dst.time = src.time;
  dst.steps = src.steps;
}

}  // namespace rodsim
