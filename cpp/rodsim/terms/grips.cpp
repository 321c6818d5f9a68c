// See grips.hpp.
#include "grips.hpp"

#include <limits>
#include <string>

#include "../check.hpp"
#include "../friction.hpp"

namespace rodsim {

void validate(const GripSpec& g) {
  check_field(g.point.allFinite(), "grip point_mm: must be finite");
  check_field(g.axis.allFinite() && g.axis.norm() > 0, "grip axis: must be non-zero");
  check_field(std::isfinite(g.normal_force) && g.normal_force >= 0, "grip normal_force: must be >= 0 and finite");
  check_field(std::isfinite(g.mu_s) && std::isfinite(g.mu_k) && g.mu_k >= 0 && g.mu_s >= g.mu_k,
              "grip mu_k: friction coefficients must satisfy 0 <= mu_k <= mu_s");
  for (double k : {g.axial_stiffness, g.torsional_stiffness, g.lateral_stiffness})
    check_field(std::isfinite(k) && k > 0, "grip stiffness: axial, torsional and lateral stiffness must be positive");
}

void Grips::add_grip(const GripSpec& spec, SimState& s) {
  validate(spec);
  GripSpec g = spec;
  g.axis.normalize();
  specs_.push_back(g);
  s.grips.push_back(GripLag());
  const int k = count() - 1;
  GripLag& L = s.grips[k];
  if (locate(k, s.q, -1, L.edge, L.t)) {
    const RodModel& m = ctx_.model;
    const Vec3 xm = (1.0 - L.t) * s.q.segment<3>(m.xdof(m.node_a(L.edge))) + L.t * s.q.segment<3>(m.xdof(m.node_b(L.edge)));
    L.anchor = g.axis.dot(xm) - surface_advance(k);
    L.anchor_angle = s.q[m.tdof(L.edge)] - surface_angle(k);
  }
}

void Grips::clear(SimState& s) {
  specs_.clear();
  s.grips.clear();
}

Grips::Tie Grips::tie(int k) const {
  const GripSpec& g = specs_[k];
  const GripLag& L = ctx_.state.grips[k];
  const double r = L.edge >= 0 ? ctx_.model.radius[L.edge] : ctx_.model.radius[0];
  const double F = std::max(g.mu_s * g.normal_force, 1e-300);
  // f1's stick stiffness 2 lambda mu_s / eps equals the grip's stiffness.
  return Tie{2.0 * F / g.axial_stiffness, 2.0 * F * r / g.torsional_stiffness, ctx_.params.friction_ys / r};
}

double Grips::slip_tolerance(int k) const {
  const GripSpec& g = specs_[k];
  return g.mu_s > 0 && g.normal_force > 0 ? tie(k).eps_a : std::numeric_limits<double>::infinity();
}

double Grips::slip_tolerance_angle(int k) const {
  const GripSpec& g = specs_[k];
  return g.mu_s > 0 && g.normal_force > 0 ? tie(k).eps_t : std::numeric_limits<double>::infinity();
}

double Grips::surface_advance(int k) const {
  if (!specs_[k].driven) return 0.0;
  const DriveState& d = ctx_.state.drive;
  return d.grip_from + ramp_ * (d.grip_to - d.grip_from);
}

double Grips::surface_angle(int k) const {
  if (!specs_[k].driven) return 0.0;
  const DriveState& d = ctx_.state.drive;
  return d.grip_angle_from + ramp_ * (d.grip_angle_to - d.grip_angle_from);
}

bool Grips::locate(int k, const VecX& q, int edge, int& out_edge, double& out_t) const {
  const RodModel& m = ctx_.model;
  const GripSpec& g = specs_[k];
  int e = std::clamp(edge, 0, m.ne - 1);
  int prev = -2;
  for (int it = 0; it <= m.ne; ++it) {
    const double sa = g.axis.dot(q.segment<3>(m.xdof(m.node_a(e))) - g.point);
    const double sb = g.axis.dot(q.segment<3>(m.xdof(m.node_b(e))) - g.point);
    // The wire runs along +axis through the station: the edge whose ends straddle its normal plane.
    int next = e;
    if (sa > 0.0) next = e - 1;
    else if (sb <= 0.0) next = e + 1;
    if (next == e) {
      out_edge = e;
      out_t = sb > sa ? std::clamp(-sa / (sb - sa), 0.0, 1.0) : 0.0;
      return true;
    }
    if (next < 0 || next >= m.ne || next == prev) break;  // off an end, or the wire folds at the station
    prev = e;
    e = next;
  }
  out_edge = -1;
  out_t = 0.0;
  return false;
}

void Grips::begin_solve(const StepInfo& st) { ramp_ = st.ramp; }

bool Grips::add(const VecX& q, Assembly& a, Record*) {
  const RodModel& m = ctx_.model;
  const SimParams& p = ctx_.params;
  const bool grad = a.wants_gradient(), hess = a.wants_hessian();
  VecX& gv = a.gradient();
  Eigen::Vector2d gu, gw;
  Eigen::Matrix2d Hu, Hw;
  Eigen::Matrix<double, 7, 7> H7;
  for (int k = 0; k < count(); ++k) {
    const GripSpec& g = specs_[k];
    const GripLag& L = ctx_.state.grips[k];
    if (L.edge < 0) {
      if (g.driven) return false;  // the wire left the rollers: nothing drives it
      continue;
    }
    const int na = m.node_a(L.edge), nb = m.node_b(L.edge);
    const double t = L.t;
    const Vec3 xm = (1.0 - t) * q.segment<3>(m.xdof(na)) + t * q.segment<3>(m.xdof(nb));
    const Vec3 d = xm - g.point;
    const Vec3 dperp = d - d.dot(g.axis) * g.axis;
    a.add_energy(0.5 * g.lateral_stiffness * dperp.squaredNorm());
    Vec3 gx = g.lateral_stiffness * dperp;
    Mat3 Hx = g.lateral_stiffness * (Mat3::Identity() - g.axis * g.axis.transpose());
    double gth = 0.0, hth = 0.0;
    if (g.mu_s > 0 && g.normal_force > 0) {
      const Tie tv = tie(k);
      const double r = m.radius[L.edge];
      const double u = g.axis.dot(xm) - (L.anchor + surface_advance(k));
      const double w = q[m.tdof(L.edge)] - (L.anchor_angle + surface_angle(k));
      const bool want = grad || hess;
      a.add_energy(friction_term(Eigen::Vector2d(u, 0.0), g.normal_force, g.mu_s, g.mu_k, FrictionLaw{tv.eps_a, p.friction_ys},
                                 want ? &gu : nullptr, hess ? &Hu : nullptr));
      a.add_energy(friction_term(Eigen::Vector2d(w, 0.0), g.normal_force * r, g.mu_s, g.mu_k, FrictionLaw{tv.eps_t, tv.ys_t},
                                 want ? &gw : nullptr, hess ? &Hw : nullptr));
      if (want) {
        gx += gu[0] * g.axis;
        gth = gw[0];
      }
      if (hess) {
        Hx += Hu(0, 0) * (g.axis * g.axis.transpose());
        hth = Hw(0, 0);
      }
    }
    const std::array<int, 7> idx = {m.xdof(na), m.xdof(na) + 1, m.xdof(na) + 2, m.tdof(L.edge),
                                    m.xdof(nb), m.xdof(nb) + 1, m.xdof(nb) + 2};
    if (grad) {
      gv.segment<3>(idx[0]) += (1.0 - t) * gx;
      gv.segment<3>(idx[4]) += t * gx;
      gv[idx[3]] += gth;
    }
    if (hess) {
      H7.setZero();
      H7.block<3, 3>(0, 0) = (1.0 - t) * (1.0 - t) * Hx;
      H7.block<3, 3>(0, 4) = (1.0 - t) * t * Hx;
      H7.block<3, 3>(4, 0) = (1.0 - t) * t * Hx;
      H7.block<3, 3>(4, 4) = t * t * Hx;
      H7(3, 3) = hth;
      a.add_hessian<7>(idx, H7);
    }
  }
  return true;
}

void Grips::commit(int k, const VecX& q, GripLag& L, double adv, double ang, bool drag) const {
  const RodModel& m = ctx_.model;
  const GripSpec& g = specs_[k];
  auto point = [&](int e, double t) {
    return Vec3((1.0 - t) * q.segment<3>(m.xdof(m.node_a(e))) + t * q.segment<3>(m.xdof(m.node_b(e))));
  };
  if (L.edge < 0) {
    // Not holding the wire: take hold of whatever lies at the station now, undeflected.
    if (!locate(k, q, -1, L.edge, L.t)) return;
    L.anchor = g.axis.dot(point(L.edge, L.t)) - adv;
    L.anchor_angle = q[m.tdof(L.edge)] - ang;
    L.force = L.torque = 0.0;
    return;
  }
  double rest = L.anchor + adv, rest_angle = L.anchor_angle + ang;  // the tie's rest in space
  const double xa = g.axis.dot(point(L.edge, L.t));
  const double th = q[m.tdof(L.edge)];
  const double u = xa - rest, w = th - rest_angle;
  if (g.mu_s > 0 && g.normal_force > 0) {
    const Tie tv = tie(k);
    const double r = m.radius[L.edge];
    Eigen::Vector2d gu, gw;
    friction_term(Eigen::Vector2d(u, 0.0), g.normal_force, g.mu_s, g.mu_k, FrictionLaw{tv.eps_a, ctx_.params.friction_ys}, &gu,
                  nullptr);
    friction_term(Eigen::Vector2d(w, 0.0), g.normal_force * r, g.mu_s, g.mu_k, FrictionLaw{tv.eps_t, tv.ys_t}, &gw, nullptr);
    L.force = -gu[0];
    L.torque = -gw[0];
    if (drag && std::abs(u) > tv.eps_a) {
      // Slipped: the rest point follows to eps behind the material (as a friction anchor does).
      const double sg = u > 0 ? 1.0 : -1.0;
      L.slipped += u - sg * tv.eps_a;
      rest = xa - sg * tv.eps_a;
    }
    if (drag && std::abs(w) > tv.eps_t) {
      const double sg = w > 0 ? 1.0 : -1.0;
      L.slipped_angle += w - sg * tv.eps_t;
      rest_angle = th - sg * tv.eps_t;
    }
  } else {
    // No friction: the wire slides freely, there is no deflection to keep.
    L.force = L.torque = 0.0;
    rest = xa;
    rest_angle = th;
  }
  // The wire slid through the station: hold the material that lies there now, with the same
  // elastic deflection (the grip is uniform along the wire).
  const double du = xa - rest, dw = th - rest_angle;
  int e;
  double t;
  if (!locate(k, q, L.edge, e, t)) {
    L.edge = -1;
    return;
  }
  L.edge = e;
  L.t = t;
  L.anchor = g.axis.dot(point(e, t)) - du - adv;
  L.anchor_angle = q[m.tdof(e)] - dw - ang;
}

void Grips::end_step(const Record&, SimState& s) {
  for (int k = 0; k < count(); ++k) commit(k, s.q, s.grips[k], surface_advance(k), surface_angle(k), true);
}

void Grips::renew_lag(const Record&, SimState& s) {
  // The state at rest between steps: the grip surface sits where the step would start.
  const DriveState& d = s.drive;
  for (int k = 0; k < count(); ++k) {
    const bool drv = specs_[k].driven;
    commit(k, s.q, s.grips[k], drv ? d.grip_from : 0.0, drv ? d.grip_angle_from : 0.0, false);
  }
}

}  // namespace rodsim
