// One physical term of the incremental potential that each Newton step minimises,
//   E(q) = |q - q_pred|^2_M / (2 h^2) + U_stretch + U_bend-twist + U_external + U_contact + U_friction
// (backward Euler as minimisation, Bergou et al. 2010; IPC, Li et al. 2020). A term adds its
// energy, gradient and Hessian at an iterate into the Assembly; the potential (potential.hpp)
// evaluates its terms in order. A new mechanism (a catheter, a roller grip, a shaft model) is a
// new term added in Simulator's constructor, not an edit of the solver:
//   - per-iterate kinematics of its own (the end moment's unwrapped angle) go in prepare()/accept(),
//     reset from the state in begin_solve() and stored into the state in end_step();
//   - quantities lagged over a step (friction's normal forces) are built in end_step() from the
//     Record of the committed state, and kept in SimState so that snapshots hold them;
//   - a term coupled to the robot drive reads TermContext::state.drive and the prescribed targets;
//   - a term with dofs of its own (a condensed shaft) would get them in the dof vector: placed
//     before x0, next to the drive, they keep the banded Hessian within Assembly's half bandwidth
//     (RodModel's xdof/tdof then take an offset; not needed by any term yet).
// Units SI. Nothing in add() may allocate.
#pragma once
#include <vector>
#include "../assembly.hpp"
#include "../contact.hpp"
#include "../params.hpp"
#include "../rod.hpp"
#include "../rod_frames.hpp"
#include "../samples.hpp"
#include "../state.hpp"

namespace rodsim {

// Term kinds, so that a diagnostic or a lag rebuild can evaluate a subset.
enum TermKind : unsigned {
  kInertia = 1u,
  kElastic = 2u,
  kExternal = 4u,
  kContact = 8u,
  kFriction = 16u,
  kGrip = 32u,
  kAllTerms = ~0u,
};

// What every term may read: the rod, the settings, the free space, the state the step starts
// from, the contact samples and the frames of the current iterate. Owned by the Simulator.
struct TermContext {
  const RodModel& model;
  const SimParams& params;
  const Environment& env;
  const SimState& state;
  const std::vector<Sample>& samples;
  const RodFrames& frames;
};

// The solve a term is about to take part in.
struct StepInfo {
  double h = 0.0;           // time step [s]; unused by a static solve
  bool dynamic = false;     // false: a static solve (no inertia)
  double load_scale = 1.0;  // fraction of the dead loads applied (static continuation)
  double ramp = 1.0;        // fraction of the step's prescribed motion reached at its end (a halved step: < 1)
};

// A wall contact of the committed state, recorded for the friction lag.
struct ContactPoint {
  int sample = 0, surface = 0;
  double lambda = 0;  // normal force [N]
  Vec3 normal;        // unit normal into free space
  Vec3 p;             // contact point [m]
  double theta = 0;   // twist of the sample's edge [rad]
  bool catheter = false;  // the wall touched is the catheter's
};

// Forces at the committed state of a step (filled when an evaluation is asked to record).
struct Record {
  std::vector<Vec3> normal_force, friction_force;  // per node [N]
  std::vector<ContactPoint> contacts;              // capacity reserved; never reallocates
  double max_force = 0.0;                          // max over nodes |normal + friction| [N]

  void resize(int nodes, size_t max_contacts) {
    normal_force.assign(nodes, Vec3::Zero());
    friction_force.assign(nodes, Vec3::Zero());
    contacts.clear();
    contacts.reserve(max_contacts);
  }
  void clear() {
    for (Vec3& f : normal_force) f.setZero();
    for (Vec3& f : friction_force) f.setZero();
    contacts.clear();
  }
  bool contacts_full() const { return contacts.size() >= contacts.capacity(); }
};

class EnergyTerm {
 public:
  explicit EnergyTerm(const TermContext& ctx) : ctx_(ctx) {}
  virtual ~EnergyTerm() = default;
  EnergyTerm(const EnergyTerm&) = delete;
  EnergyTerm& operator=(const EnergyTerm&) = delete;

  virtual unsigned kind() const = 0;
  // A solve starts from ctx.state.
  virtual void begin_solve(const StepInfo&) {}
  // Kinematics of an iterate q (after the frames); false: q lies outside the term's domain.
  virtual bool prepare(const VecX&) { return true; }
  // The iterate last prepared was accepted by Newton.
  virtual void accept() {}
  // Second-order correction of a Newton step dq from the iterate of the last Hessian evaluation:
  // adds to c the O(|dq|^2) displacement that keeps the term's constraint values (a wall gap) at
  // their linear prediction along a curved constraint (Nocedal & Wright, Numerical Optimization,
  // 2nd ed., sec. 15.6 and 18.3: the Maratos effect). Steps then follow q + a dq + a^2 c.
  virtual void curve(const VecX&, VecX&) {}
  // Adds energy (and gradient / Hessian as a asks) at the prepared iterate q; records forces
  // when rec is given. false: q is infeasible (infinite energy).
  virtual bool add(const VecX& q, Assembly& a, Record* rec) = 0;
  // Adds the exact Hessian at q minus the one add() gives, for a term whose add() projects its
  // Hessian to keep Newton's direction a descent one (the solver's saddle test needs the exact one).
  virtual void add_exact_remainder(const VecX&, Assembly&) {}
  // The step was committed into s (q, v and frames are the new ones; rec holds its forces).
  virtual void end_step(const Record&, SimState&) {}
  // The lag is rebuilt from the state (after the environment changed or a restore).
  virtual void renew_lag(const Record&, SimState&) {}

 protected:
  const TermContext& ctx_;
};

}  // namespace rodsim
