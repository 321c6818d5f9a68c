// See potential.hpp.
#include "potential.hpp"

#include <limits>

namespace rodsim {

void Potential::begin_solve(const StepInfo& st, const SimState& s) {
  frames_.reset(s);
  for (auto& t : terms_) t->begin_solve(st);
}

bool Potential::prepare(const VecX& q) {
  if (!frames_.compute(q)) return false;
  for (auto& t : terms_)
    if (!t->prepare(q)) return false;
  return true;
}

double Potential::evaluate(const VecX& q, Assembly& a, bool gradient, bool hessian, Record* rec, unsigned kinds) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  if (!prepare(q)) return kInf;
  a.begin(gradient, hessian);
  if (rec) rec->clear();
  for (auto& t : terms_)
    if ((t->kind() & kinds) && !t->add(q, a, rec)) return kInf;
  if (rec) {
    rec->max_force = 0.0;
    for (size_t i = 0; i < rec->normal_force.size(); ++i)
      rec->max_force = std::max(rec->max_force, (rec->normal_force[i] + rec->friction_force[i]).norm());
  }
  const double E = a.energy();
  return std::isfinite(E) ? E : kInf;
}

void Potential::accept() {
  frames_.accept();
  for (auto& t : terms_) t->accept();
}

void Potential::add_exact_remainder(const VecX& q, Assembly& a) {
  for (auto& t : terms_) t->add_exact_remainder(q, a);
}

bool Potential::curve(const VecX& dq, VecX& c) {
  c.setZero();
  for (auto& t : terms_) t->curve(dq, c);
  return c.squaredNorm() > 0.0;
}

void Potential::end_step(const Record& rec, SimState& s) {
  frames_.store(s);
  for (auto& t : terms_) t->end_step(rec, s);
}

void Potential::renew_lag(SimState& s, Assembly& a, Record& rec) {
  // The lag of a static configuration: no inertia, no friction (it is what is being built).
  begin_solve(StepInfo{}, s);
  if (std::isfinite(evaluate(s.q, a, false, false, &rec, kAllTerms & ~kFriction))) {
    for (auto& t : terms_) t->renew_lag(rec, s);
  } else {
    s.nlag = 0;
  }
  s.lag_valid = true;
}

}  // namespace rodsim
