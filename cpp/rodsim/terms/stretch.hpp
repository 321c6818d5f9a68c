// Stretching of every edge, E = EA (|e| - l0 - l0 ln(|e| / l0)) (elastic.hpp: stretch_energy).
#pragma once
#include "term.hpp"

namespace rodsim {

class Stretch final : public EnergyTerm {
 public:
  using EnergyTerm::EnergyTerm;
  unsigned kind() const override { return kElastic; }
  bool add(const VecX& q, Assembly& a, Record* rec) override;
  void add_exact_remainder(const VecX& q, Assembly& a) override;
};

}  // namespace rodsim
