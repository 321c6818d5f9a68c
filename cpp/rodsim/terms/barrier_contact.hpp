// Wall contact: the IPC barrier kappa b(d, dhat) (barrier.hpp) on the gap d = sdf - r of every
// contact sample to every surface of the environment (contact.hpp), infinite at d = 0, so a line
// search keeps the wire inside. Records normal forces and contact points for the friction lag.
#pragma once
#include "term.hpp"

namespace rodsim {

class BarrierContact final : public EnergyTerm {
 public:
  using EnergyTerm::EnergyTerm;
  unsigned kind() const override { return kContact; }
  bool add(const VecX& q, Assembly& a, Record* rec) override;
};

}  // namespace rodsim
