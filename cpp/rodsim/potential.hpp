// The incremental potential a Newton solve minimises: the rod's frames at the iterate and the
// energy terms (terms/), evaluated in the order they were added into one Assembly.
#pragma once
#include <memory>
#include <vector>
#include "assembly.hpp"
#include "rod_frames.hpp"
#include "terms/term.hpp"

namespace rodsim {

class Potential {
 public:
  explicit Potential(RodFrames& frames) : frames_(frames) {}

  template <class Term>
  Term& add(std::unique_ptr<Term> t) {
    Term& ref = *t;
    terms_.push_back(std::move(t));
    return ref;
  }

  // A solve starts from s: frames and every term's references reset.
  void begin_solve(const StepInfo& st, const SimState& s);
  // Frames and per-term kinematics of q; false: q is not a valid configuration.
  bool prepare(const VecX& q);
  // Energy at q (+inf if infeasible), with the gradient / Hessian in a as asked; forces into rec
  // if given. Only terms whose kind() is in `kinds` take part.
  double evaluate(const VecX& q, Assembly& a, bool gradient, bool hessian, Record* rec = nullptr,
                  unsigned kinds = kAllTerms);
  void accept();
  // Every term's exact minus assembled Hessian at q into a (EnergyTerm::add_exact_remainder).
  void add_exact_remainder(const VecX& q, Assembly& a);
  // c = the terms' second-order correction of the step dq (EnergyTerm::curve); false if it is zero.
  bool curve(const VecX& dq, VecX& c);
  // The committed state s (q and v updated): its frames become those of the last evaluation and
  // the terms store what they carry over.
  void end_step(const Record& rec, SimState& s);
  // Rebuild the lagged quantities (friction) from the state s, with frames from s.
  void renew_lag(SimState& s, Assembly& a, Record& rec);

 private:
  RodFrames& frames_;
  std::vector<std::unique_ptr<EnergyTerm>> terms_;
};

}  // namespace rodsim
