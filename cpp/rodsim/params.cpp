// Checks of SimParams (see params.hpp): positive tolerances and gaps, bounded counts (a setting must
// not make the core allocate or iterate without bound).
#include "params.hpp"

#include <string>
#include "check.hpp"

namespace rodsim {

namespace {
void positive(double v, const char* name) {
  check_field(std::isfinite(v) && v > 0.0, std::string(name) + ": must be positive and finite, got " + std::to_string(v));
}
void count(int v, int lo, int hi, const char* name) {
  check_field(v >= lo && v <= hi, std::string(name) + ": must lie in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                                      "], got " + std::to_string(v));
}
}  // namespace

void validate(const SimParams& p) {
  positive(p.dt, "dt");
  check_field(p.gravity.allFinite(), "gravity: expected three finite components [m/s^2]");
  positive(p.tol_x, "tol_x");
  positive(p.tol_theta, "tol_theta");
  count(p.max_newton, 1, 100000, "max_newton");
  count(p.max_newton_static, 1, 100000, "max_newton_static");
  count(p.line_search_max, 1, 200, "line_search_max");
  count(p.expand_steps, 0, 60, "expand_steps");
  positive(p.max_step, "max_step");
  count(p.max_halvings, 0, 30, "max_halvings");
  positive(p.dhat, "dhat");
  positive(p.kappa, "kappa");
  positive(p.sample_spacing, "sample_spacing");
  count(p.min_samples, 1, 1000, "min_samples");
  positive(p.friction_eps, "friction_eps");
  positive(p.friction_ys, "friction_ys");
  positive(p.max_command_advance, "max_command_advance");
  positive(p.max_command_rotation, "max_command_rotation");
  count(p.max_subcommands, 1, 1000000, "max_subcommands");
}

}  // namespace rodsim
