// Regularised Coulomb friction (friction.hpp) at the wall contacts of the step start: normal force
// lambda, tangent plane and stick anchor lagged, the slip u the tangential motion of the contact
// point, surface rotation r dtheta included (rotation against a wall feels friction). The lag is
// rebuilt from the contacts of each committed step; a contact that persists keeps its anchor, so
// static friction holds a sub-threshold load indefinitely instead of creeping.
#pragma once
#include <vector>
#include "term.hpp"

namespace rodsim {

class LaggedFriction final : public EnergyTerm {
 public:
  using EnergyTerm::EnergyTerm;
  unsigned kind() const override { return kFriction; }
  // Capacity: one lag entry per (sample, surface) pair.
  void resize(size_t capacity);
  bool add(const VecX& q, Assembly& a, Record* rec) override;
  void end_step(const Record& rec, SimState& s) override { build(rec, s); }
  void renew_lag(const Record& rec, SimState& s) override { build(rec, s); }

 private:
  void build(const Record& rec, SimState& s);
  std::vector<ContactLag> next_;
  std::vector<int> index_;  // (sample, surface) -> entry of the state's lag, -1 if none
};

}  // namespace rodsim
