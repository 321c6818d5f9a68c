// The rod's frames at a Newton iterate: unit tangents, time-parallel reference frames (a1, a2 =
// t x a1), material frames (m1, m2) and reference twists (Bergou et al. 2010, section 4). The
// frames of an iterate are parallel-transported from a reference, the state's frames at the start
// of a solve, then each accepted iterate's: the DER gradient is the exact gradient of the energy
// only where the frames were transported from.
#pragma once
#include <vector>
#include "rod.hpp"
#include "state.hpp"

namespace rodsim {

class RodFrames {
 public:
  explicit RodFrames(const RodModel& m)
      : m_(m), a1w_(m.ne, Vec3::Zero()), tw_(m.ne, Vec3::Zero()), m1_(m.ne, Vec3::Zero()), m2_(m.ne, Vec3::Zero()),
        rtw_(m.nv, 0.0), ref_a1_(m.ne, Vec3::Zero()), ref_tang_(m.ne, Vec3::Zero()), ref_rt_(m.nv, 0.0) {}

  // The state's positions, reference frames and twists from the description's initial shape
  // (the rest frame of edge 0 carried onto the initial tangent, then transported along the rod).
  static void initial_state(const RodModel& m, const RodSpec& spec, SimState& s);

  void reset(const SimState& s);  // reference = the state's frames
  bool compute(const VecX& q);    // frames of q from the reference; false: q is not a valid rod
  void accept();                  // reference = the frames last computed
  void store(SimState& s) const;  // the frames last computed into the state

  const Vec3& tangent(int edge) const { return tw_[edge]; }
  const Vec3& m1(int edge) const { return m1_[edge]; }
  const Vec3& m2(int edge) const { return m2_[edge]; }
  double reference_twist(int vertex) const { return rtw_[vertex]; }
  const std::vector<Vec3>& reference_a1() const { return ref_a1_; }
  const std::vector<Vec3>& reference_tangents() const { return ref_tang_; }

 private:
  const RodModel& m_;
  std::vector<Vec3> a1w_, tw_, m1_, m2_;  // of the last computed iterate
  std::vector<double> rtw_;
  std::vector<Vec3> ref_a1_, ref_tang_;   // transported from
  std::vector<double> ref_rt_;
};

}  // namespace rodsim
