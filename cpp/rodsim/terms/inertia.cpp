// See inertia.hpp.
#include "inertia.hpp"

namespace rodsim {

void Inertia::begin_solve(const StepInfo& st) {
  w_ = st.dynamic ? 1.0 / (st.h * st.h) : 0.0;
  if (st.dynamic) qpred_ = ctx_.state.q + st.h * ctx_.state.v;
}

bool Inertia::add(const VecX& q, Assembly& a, Record*) {
  if (!(w_ > 0)) return true;
  const VecX& mass = ctx_.model.mass;
  const bool grad = a.wants_gradient(), hess = a.wants_hessian();
  VecX& g = a.gradient();
  for (int i = 0; i < ctx_.model.ndof; ++i) {
    const double d = q[i] - qpred_[i];
    const double wm = w_ * mass[i];
    a.add_energy(0.5 * wm * d * d);
    if (grad) g[i] += wm * d;
    if (hess) a.add_hessian_diagonal(i, wm);
  }
  return true;
}

}  // namespace rodsim
