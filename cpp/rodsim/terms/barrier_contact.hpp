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
  // A straight step along a curved wall (a node sliding round a tube's cross-section) cuts into
  // the wall by dp^T Hess(d) dp / 2, which the log barrier turns into tiny Newton steps; the
  // correction moves each node back along the wall normal by that amount (averaged over its
  // samples), so the gap keeps its linear prediction.
  void curve(const VecX& dq, VecX& c) override;

 private:
  struct Active {
    int a, b;       // first position dof of the edge's two nodes
    double s;       // position along the edge
    Vec3 grad;      // gradient of the gap
    Mat3 hess;      // its Hessian (the wall's curvature)
  };
  std::vector<Active> active_;  // of the last Hessian evaluation (capacity reserved once)
  std::vector<double> weight_;  // per position dof block, work space of curve()
  // Broad phase: per sample, the point of its last surface evaluation and the least surface value
  // there (-inf: none yet), valid for the environment of generation env_gen_.
  std::vector<Vec3> last_p_;
  std::vector<double> last_v_;
  unsigned long env_gen_ = 0;
};

}  // namespace rodsim
