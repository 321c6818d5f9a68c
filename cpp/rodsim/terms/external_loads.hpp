// Dead loads: node forces F_i and gravity m_i g, U = -sum (F_i + m_i g) . x_i, and a dead end
// moment M about a fixed axis on the last edge, U = -M phi with phi the edge's unwrapped angle
// about the axis (the planar pure-bending problem). Both are scaled by the static continuation.
#pragma once
#include <vector>
#include "term.hpp"

namespace rodsim {

class ExternalLoads final : public EnergyTerm {
 public:
  explicit ExternalLoads(const TermContext& ctx) : EnergyTerm(ctx), force_(ctx.model.n, Vec3::Zero()) {}
  unsigned kind() const override { return kExternal; }

  void set_node_forces(const std::vector<Vec3>& f);  // [N] per node
  // Moment [N m] about axis on the last edge of an open rod; returns the edge's current angle
  // about the axis, the start of the unwrapped angle kept in SimState::end_angle.
  double set_end_moment(double M, const Vec3& axis, const VecX& q);

  void begin_solve(const StepInfo& st) override;
  bool prepare(const VecX& q) override;
  void accept() override { angle_ref_ = angle_; }
  bool add(const VecX& q, Assembly& a, Record* rec) override;
  void end_step(const Record&, SimState& s) override { s.end_angle = angle_ref_; }

 private:
  bool has_moment() const { return moment_ != 0.0 && !ctx_.model.closed; }
  double raw_angle(const VecX& q) const;

  std::vector<Vec3> force_;
  double moment_ = 0.0;
  Vec3 axis_ = Vec3::UnitZ();
  double scale_ = 1.0;
  double angle_ = 0.0, angle_ref_ = 0.0;  // unwrapped angle of the iterate and of its reference
};

}  // namespace rodsim
