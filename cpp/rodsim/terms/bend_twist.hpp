// Bending against the rest curvature (the pre-angled tip) and twisting at every interior vertex
// (elastic.hpp: bend_twist_energy, Bergou et al. 2008), with the material frames and reference
// twists of the iterate (rod_frames.hpp). A closed rod adds its total twist at vertex 0.
#pragma once
#include "term.hpp"

namespace rodsim {

class BendTwist final : public EnergyTerm {
 public:
  using EnergyTerm::EnergyTerm;
  unsigned kind() const override { return kElastic; }
  bool add(const VecX& q, Assembly& a, Record* rec) override;
};

}  // namespace rodsim
