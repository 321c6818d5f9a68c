// See drive.hpp.
#include "drive.hpp"

#include <cstdio>
#include <string>

namespace rodsim {

namespace {
std::string format(const char* fmt, double a, double b, double c, int limit) {
  char buf[256];
  std::snprintf(buf, sizeof buf, fmt, a, b, c, limit);
  return buf;
}
}  // namespace

Drive::Drive(const RodModel& m, const SimParams& p, Constraints& constraints, Stepper& stepper, SimState& state)
    : m_(m), p_(p), cons_(constraints), stepper_(stepper), s_(state), guess_(VecX::Zero(m.ndof)) {
  for (int v = 0; v < m_.nv && bend_vertex_ < 0; ++v)
    if (std::hypot(m_.k1r[v], m_.k2r[v]) > 1e-3) bend_vertex_ = v;
}

void Drive::attach(const std::vector<Vec3>& path, double s_base, int base_nodes) {
  check_field(path.size() >= 2, "catheter path: needs at least 2 points");
  for (const Vec3& x : path) check_field(x.allFinite(), "catheter path: must be finite");
  check_field(std::isfinite(s_base), "s_base: must be finite");
  check_field(base_nodes >= 1 && base_nodes < m_.n, "base_nodes: out of range");
  path_ = Path(path);
  base_nodes_ = base_nodes;
  std::vector<int> nodes;
  for (int i = 0; i < base_nodes; ++i) nodes.push_back(i);
  cons_.clamp(nodes, {0}, s_);
  s_.drive = DriveState();
  s_.drive.s_base = s_base;
  s_.drive.theta_base = s_.q[m_.tdof(0)];
}

void Drive::attach_rollers(double step_advance, double step_rotation) {
  check_field(step_advance > 0 && step_rotation > 0, "roller drive: the grip's slip tolerances must be positive");
  base_nodes_ = 0;
  rollers_ = true;
  roller_step_ = step_advance;
  roller_step_angle_ = step_rotation;
  s_.drive = DriveState();
  try {
    roller_substeps(p_.max_command_advance, p_.max_command_rotation);
  } catch (...) {
    rollers_ = false;
    throw;
  }
}

int Drive::roller_substeps(double advance, double rotate) const {
  const double need = std::max(std::abs(advance) / roller_step_, std::abs(rotate) / roller_step_angle_);
  if (!(need <= kMaxRollerSubsteps + 1e-9)) {
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "drive.rollers: the grip's slip tolerance (2 mu_s normal_force_n / axial_stiffness_n_per_m = %g mm, "
                  "2 mu_s normal_force_n r / torsional_stiffness_nm_per_rad = %g deg) would take %.0f roller steps for "
                  "one sub-command, more than %d: raise normal_force_n or mu_s, or lower the stiffnesses",
                  roller_step_ * 1e3, roller_step_angle_ * 180.0 / M_PI, std::ceil(need), kMaxRollerSubsteps);
    check_field(false, buf);
  }
  return static_cast<int>(std::ceil(need - 1e-9));
}

void Drive::set_targets(double s_base, double theta_base) {
  double S = 0.0;
  for (int i = 0; i < base_nodes_; ++i) {
    s_.target.segment<3>(m_.xdof(i)) = path_.point(s_base + S);
    if (i < m_.ne) S += m_.rest_len[i];
  }
  s_.target[m_.tdof(0)] = theta_base;
}

StepResult Drive::command(double advance, double rotate, int substeps, double duration) {
  check_field(base_nodes_ > 0 || rollers_, "drive: no drive attached (set_drive or set_roller_drive first)");
  check_field(substeps >= 1 && substeps <= 10000, "substeps: must lie in [1, 10000]");
  check_field(std::isfinite(duration) && duration > 0, "command_duration_s: must be positive");
  check_field(std::isfinite(advance), "advance_mm: must be finite");
  check_field(std::isfinite(rotate), "rotate_deg: must be finite");
  const double need_a = std::ceil(std::abs(advance) / p_.max_command_advance - 1e-9);
  const double need_r = std::ceil(std::abs(rotate) / p_.max_command_rotation - 1e-9);
  const int limit = p_.max_subcommands;
  check_field(need_a <= limit, format("advance_mm: %g mm in one command would run as %.0f sub-commands of at most %g mm, "
                                      "more than max_subcommands (%d)",
                                      advance * 1e3, need_a, p_.max_command_advance * 1e3, limit));
  check_field(need_r <= limit, format("rotate_deg: %g deg in one command would run as %.0f sub-commands of at most %g deg, "
                                      "more than max_subcommands (%d)",
                                      rotate * 180.0 / M_PI, need_r, p_.max_command_rotation * 180.0 / M_PI, limit));
  const int pieces = std::max(1, static_cast<int>(std::max(need_a, need_r)));
  if (rollers_) roller_substeps(advance / pieces, rotate / pieces);  // refused before any step
  StepResult res;
  stepper_.save();
  const double h = duration / substeps;
  for (int k = 0; k < pieces; ++k) {
    if (!subcommand(advance / pieces, rotate / pieces, substeps, h, res)) {
      stepper_.rollback();
      res.ok = false;
      return res;
    }
  }
  return res;
}

bool Drive::subcommand(double advance, double rotate, int substeps, double h, StepResult& res) {
  const DriveState d0 = s_.drive;
  if (rollers_) {
    // Steps no longer than the grip's stick range (see attach_rollers), over the same duration.
    const int more = roller_substeps(advance, rotate);
    if (more > substeps) {
      h *= static_cast<double>(substeps) / more;
      substeps = more;
    }
  }
  for (int k = 1; k <= substeps; ++k) {
    const double frac = static_cast<double>(k) / substeps;
    if (rollers_) {
      // The roller surface's motion over this step; the grip term ties the wire to it.
      const double prev = static_cast<double>(k - 1) / substeps;
      s_.drive.grip_from = d0.inserted + advance * prev;
      s_.drive.grip_to = d0.inserted + advance * frac;
      s_.drive.grip_angle_from = d0.roller_angle + rotate * prev;
      s_.drive.grip_angle_to = d0.roller_angle + rotate * frac;
    } else {
      set_targets(d0.s_base + advance * frac, d0.theta_base + rotate * frac);
    }
    const double spin = advance == 0.0 ? rotate / substeps : 0.0;
    const bool guess = spin != 0.0 && p_.spin_predictor && predict_spin(spin);
    if (!stepper_.substep(h, guess ? &guess_ : nullptr, res)) return false;
  }
  s_.drive.s_base = d0.s_base + advance;
  s_.drive.theta_base = d0.theta_base + rotate;
  s_.drive.inserted = d0.inserted + advance;
  s_.drive.roller_angle = d0.roller_angle + rotate;
  s_.drive.grip_from = s_.drive.grip_to = s_.drive.inserted;
  s_.drive.grip_angle_from = s_.drive.grip_angle_to = s_.drive.roller_angle;
  return true;
}

bool Drive::predict_spin(double dphi) {
  // The wire spun rigidly about itself by dphi: every material frame turns by dphi about its
  // edge, and the pre-curved distal part (from the first vertex with a rest curvature) turns
  // rigidly about the tangent there. What a free tip does; Newton corrects for the walls.
  // (Pushing turned nodes out of the walls sent Newton to other equilibria; an infeasible guess
  // is dropped instead and Newton starts from the unturned wire.)
  if (m_.closed) return false;
  guess_ = s_.q;
  const int c = bend_vertex_ >= 0 ? m_.vn[bend_vertex_] : m_.n;
  const Vec3 o = s_.q.segment<3>(m_.xdof(std::min(c, m_.n - 1)));
  const Vec3 axis = bend_vertex_ >= 0 ? s_.tang[m_.ve[bend_vertex_]] : Vec3::UnitX();
  for (int i = c + 1; i < m_.n; ++i)
    guess_.segment<3>(m_.xdof(i)) = o + rotate_about(s_.q.segment<3>(m_.xdof(i)) - o, axis, dphi);
  for (int j = 0; j < m_.ne; ++j) {
    if (m_.node_a(j) < c) {
      guess_[m_.tdof(j)] += dphi;
      continue;
    }
    // A turned edge: the twist that makes its material frame the turned one, measured from the
    // reference frame that the frames will transport onto the new tangent.
    const Vec3 tn = (guess_.segment<3>(m_.xdof(m_.node_b(j))) - guess_.segment<3>(m_.xdof(m_.node_a(j)))).normalized();
    Vec3 a = parallel_transport(s_.a1[j], s_.tang[j], tn);
    a = (a - a.dot(tn) * tn).normalized();
    const Vec3 want = rotate_about(s_.a1[j], axis, dphi);
    guess_[m_.tdof(j)] += signed_angle(a, want, tn);
  }
  return guess_.allFinite();
}

}  // namespace rodsim
