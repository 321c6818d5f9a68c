// See external_loads.hpp.
#include "external_loads.hpp"

#include <Eigen/Eigenvalues>

#include "../elastic.hpp"

namespace rodsim {

namespace {
double wrap_pi(double a) { return a - 2.0 * M_PI * std::floor((a + M_PI) / (2.0 * M_PI)); }
}  // namespace

void ExternalLoads::set_node_forces(const std::vector<Vec3>& f) {
  check_field(static_cast<int>(f.size()) == ctx_.model.n, "forces: expected one force per node");
  for (const Vec3& v : f) check_field(v.allFinite(), "forces: must be finite");
  force_ = f;
}

double ExternalLoads::set_end_moment(double M, const Vec3& axis, const VecX& q) {
  check_field(!ctx_.model.closed, "end moment: needs an open rod");
  check_field(std::isfinite(M) && axis.allFinite() && axis.norm() > 0, "end moment: invalid moment or axis");
  moment_ = M;
  axis_ = axis.normalized();
  return raw_angle(q);
}

double ExternalLoads::raw_angle(const VecX& q) const {
  const RodModel& m = ctx_.model;
  const int j = m.ne - 1;
  const Vec3 e = q.segment<3>(m.xdof(m.node_b(j))) - q.segment<3>(m.xdof(m.node_a(j)));
  const Vec3 u1 = any_perpendicular(axis_), u2 = axis_.cross(u1);
  return std::atan2(e.dot(u2), e.dot(u1));
}

void ExternalLoads::begin_solve(const StepInfo& st) {
  scale_ = st.load_scale;
  angle_ref_ = ctx_.state.end_angle;
}

bool ExternalLoads::prepare(const VecX& q) {
  if (has_moment()) angle_ = angle_ref_ + wrap_pi(raw_angle(q) - angle_ref_);
  return true;
}

bool ExternalLoads::add(const VecX& q, Assembly& a, Record*) {
  const RodModel& m = ctx_.model;
  const bool grad = a.wants_gradient(), hess = a.wants_hessian();
  VecX& g = a.gradient();
  const Vec3& gravity = ctx_.params.gravity;
  for (int i = 0; i < m.n; ++i) {
    const Vec3 f = scale_ * (force_[i] + m.mass[m.xdof(i)] * gravity);
    a.add_energy(-f.dot(q.segment<3>(m.xdof(i))));
    if (grad) g.segment<3>(m.xdof(i)) -= f;
  }
  if (!has_moment()) return true;
  // U = -M phi; grad phi = w = (ca u2 - cb u1) / rho^2 with respect to the edge vector.
  const int j = m.ne - 1;
  const int na = m.node_a(j), nb = m.node_b(j);
  const Vec3 e = q.segment<3>(m.xdof(nb)) - q.segment<3>(m.xdof(na));
  const Vec3 u1 = any_perpendicular(axis_), u2 = axis_.cross(u1);
  const double ca = e.dot(u1), cb = e.dot(u2), rho2 = ca * ca + cb * cb;
  const double Mz = scale_ * moment_;
  a.add_energy(-Mz * angle_);
  const Vec3 w = (ca * u2 - cb * u1) / rho2;
  if (grad) {
    g.segment<3>(m.xdof(na)) += Mz * w;
    g.segment<3>(m.xdof(nb)) -= Mz * w;
  }
  if (hess) {
    const Vec3 pvec = ca * u1 + cb * u2;
    Mat3 He = -Mz * ((u2 * u1.transpose() - u1 * u2.transpose()) / rho2 - 2.0 * (w * pvec.transpose()) / rho2);
    // -M d2phi has eigenvalues +-M/rho^2; its negative half made the total Hessian indefinite
    // past ~130 degrees of bending, so only the positive half is kept.
    Eigen::SelfAdjointEigenSolver<Mat3> eig(0.5 * (He + He.transpose()));
    He = eig.eigenvectors() * eig.eigenvalues().cwiseMax(0.0).asDiagonal() * eig.eigenvectors().transpose();
    Mat6 H6;
    H6 << He, -He, -He, He;
    a.add_hessian<6>(m.pair_dofs(na, nb), H6);
  }
  return true;
}

}  // namespace rodsim
