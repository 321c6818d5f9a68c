// Inertia of backward Euler: |q - q_pred|^2_M / (2 h^2) with q_pred = q_n + h v_n and M the
// lumped diagonal mass (rod.hpp: node masses, rho J l per twist dof). Absent in a static solve.
#pragma once
#include "term.hpp"

namespace rodsim {

class Inertia final : public EnergyTerm {
 public:
  explicit Inertia(const TermContext& ctx) : EnergyTerm(ctx), qpred_(VecX::Zero(ctx.model.ndof)) {}
  unsigned kind() const override { return kInertia; }
  void begin_solve(const StepInfo& st) override;
  bool add(const VecX& q, Assembly& a, Record* rec) override;

 private:
  VecX qpred_;
  double w_ = 0.0;  // 1 / h^2, 0 in a static solve
};

}  // namespace rodsim
