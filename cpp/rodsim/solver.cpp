// Newton solve of the backward-Euler incremental potential; see solver.hpp.
#include "solver.hpp"

#include <cstdio>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <string>

namespace rodsim {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

void copy_state(SimState& dst, const SimState& src) {
  // Element-wise copies into existing storage: no allocation once sizes match.
  dst.q = src.q;
  dst.v = src.v;
  dst.a1 = src.a1;
  dst.tang = src.tang;
  dst.ref_twist = src.ref_twist;
  dst.end_angle = src.end_angle;
  if (dst.lag.size() != src.lag.size()) dst.lag.resize(src.lag.size());
  std::copy(src.lag.begin(), src.lag.begin() + src.nlag, dst.lag.begin());
  dst.nlag = src.nlag;
  dst.lag_valid = src.lag_valid;
  dst.target = src.target;
  dst.presc_vel = src.presc_vel;
  dst.drive = src.drive;
  dst.time = src.time;
  dst.steps = src.steps;
}

double end_angle_raw(const Vec3& e, const Vec3& axis) {
  const Vec3 u1 = any_perpendicular(axis), u2 = axis.cross(u1);
  return std::atan2(e.dot(u2), e.dot(u1));
}

// RODSIM_DEBUG=1 prints every Newton iteration to stderr (read once).
bool debug_enabled() {
  static const bool on = std::getenv("RODSIM_DEBUG") != nullptr;
  return on;
}

double wrap_pi(double a) { return a - 2.0 * M_PI * std::floor((a + M_PI) / (2.0 * M_PI)); }
}  // namespace

Simulator::Simulator(const RodSpec& spec, const SimParams& params) : m_(build_model(spec)), p_(params) {
  check_field(p_.dt > 0 && std::isfinite(p_.dt), "dt: must be positive");
  check_field(p_.dhat > 0 && p_.kappa > 0, "dhat, kappa: must be positive");
  check_field(p_.friction_eps > 0 && p_.friction_ys > 0, "friction_eps, friction_ys: must be positive");
  check_field(p_.max_newton > 0 && p_.max_halvings >= 0, "max_newton, max_halvings: invalid");
  const int n = m_.n, N = m_.ndof;
  std::vector<Vec3> x = spec.positions.empty() ? spec.rest_positions : spec.positions;
  check_field(static_cast<int>(x.size()) == n, "positions_mm: expected " + std::to_string(n) + " nodes, got " +
                                                   std::to_string(x.size()));
  for (const Vec3& xi : x) check_field(xi.allFinite(), "positions_mm: must be finite");
  s_.q = VecX::Zero(N);
  for (int i = 0; i < n; ++i) s_.q.segment<3>(m_.xdof(i)) = x[i];
  if (m_.closed)
    for (int j = 0; j < m_.ne; ++j) s_.q[m_.tdof(j)] = m_.total_twist * j / m_.ne;
  s_.v = VecX::Zero(N);
  // Initial reference frames: the rest frame of edge 0 carried onto the initial tangent, then
  // parallel transported along the rod in space.
  s_.tang.resize(m_.ne);
  s_.a1.resize(m_.ne);
  for (int j = 0; j < m_.ne; ++j) {
    const Vec3 e = x[m_.node_b(j)] - x[m_.node_a(j)];
    check_field(e.norm() > 1e-12, "positions_mm: zero-length edge " + std::to_string(j));
    s_.tang[j] = e.normalized();
  }
  const Vec3 rest_t0 = (spec.rest_positions[1] - spec.rest_positions[0]).normalized();
  check_field(rest_t0.dot(s_.tang[0]) > -0.999, "positions_mm: first edge reversed against the rest shape");
  s_.a1[0] = parallel_transport(m_.rest_a1[0], rest_t0, s_.tang[0]).normalized();
  for (int j = 1; j < m_.ne; ++j) {
    check_field(s_.tang[j - 1].dot(s_.tang[j]) > -0.99, "positions_mm: the rod folds back on itself at node " + std::to_string(j));
    Vec3 a = parallel_transport(s_.a1[j - 1], s_.tang[j - 1], s_.tang[j]);
    a -= a.dot(s_.tang[j]) * s_.tang[j];
    s_.a1[j] = a.normalized();
  }
  s_.ref_twist.resize(m_.nv);
  for (int v = 0; v < m_.nv; ++v) {
    const int e = m_.ve[v], f = m_.vf[v];
    s_.ref_twist[v] = reference_twist(s_.a1[e], s_.tang[e], s_.a1[f], s_.tang[f], 0.0);
  }
  s_.target = s_.q;
  s_.presc_vel = VecX::Zero(N);
  presc_.assign(N, 0);
  fext_.assign(n, Vec3::Zero());

  q_ = qn_ = qpred_ = g_ = dq_ = qtrial_ = qexp_ = g_rec_ = pstart_ = pend_ = pendall_ = VecX::Zero(N);
  if (m_.banded()) band_.resize(N, 10);
  else dense_ = Eigen::MatrixXd::Zero(N, N);
  a1w_ = ref_a1_ = s_.a1;
  tw_ = ref_tang_ = s_.tang;
  ref_rt_ = s_.ref_twist;
  m1_.assign(m_.ne, Vec3::Zero());
  m2_.assign(m_.ne, Vec3::Zero());
  rtw_ = s_.ref_twist;
  len_.assign(m_.ne, 0.0);
  fn_node_.assign(n, Vec3::Zero());
  ff_node_.assign(n, Vec3::Zero());
  guess_ = VecX::Zero(N);
  arc_.assign(n, 0.0);
  build_samples();
  environment_changed();
}

void Simulator::build_samples() {
  samples_.clear();
  for (int j = 0; j < m_.ne; ++j) {
    const int cnt = std::max(p_.min_samples, static_cast<int>(std::ceil(m_.rest_len[j] / p_.sample_spacing - 1e-9)));
    const int a = m_.node_a(j), b = m_.node_b(j);
    Sample smp;
    smp.edge = j;
    for (int k = 0; k < 3; ++k) {
      smp.idx[k] = m_.xdof(a) + k;
      smp.idx[4 + k] = m_.xdof(b) + k;
    }
    smp.idx[3] = m_.tdof(j);
    for (int k = 0; k < cnt; ++k) {
      smp.s = static_cast<double>(k) / cnt;
      samples_.push_back(smp);
    }
    if (!m_.closed && j == m_.ne - 1) {
      smp.s = 1.0;
      samples_.push_back(smp);
    }
  }
}

void Simulator::environment_changed() {
  check_field(env_.count() <= Environment::kMaxSurfaces, "too many contact surfaces (at most 16)");
  const size_t cap = samples_.size() * std::max(1, env_.count());
  s_.lag.assign(cap, ContactLag());
  lag_next_.assign(cap, ContactLag());
  lag_index_.assign(cap, -1);
  s_.nlag = 0;
  s_.lag_valid = false;
  for (auto& st : stack_) st.lag.assign(cap, ContactLag());
  stack_.resize(p_.max_halvings + 2);
  for (auto& st : stack_) copy_state(st, s_);
}

void Simulator::clamp(const std::vector<int>& nodes, const std::vector<int>& twist_edges) {
  for (int i : nodes) {
    check_field(i >= 0 && i < m_.n, "nodes: index " + std::to_string(i) + " out of range");
    for (int k = 0; k < 3; ++k) presc_[m_.xdof(i) + k] = 1;
    s_.target.segment<3>(m_.xdof(i)) = s_.q.segment<3>(m_.xdof(i));
  }
  for (int j : twist_edges) {
    check_field(j >= 0 && j < m_.ne, "twist_edges: index " + std::to_string(j) + " out of range");
    presc_[m_.tdof(j)] = 1;
    s_.target[m_.tdof(j)] = s_.q[m_.tdof(j)];
  }
  presc_list_.clear();
  for (int i = 0; i < m_.ndof; ++i)
    if (presc_[i]) presc_list_.push_back(i);
}

void Simulator::fix_coordinate(int axis) {
  check_field(axis >= 0 && axis < 3, "axis: must be 0, 1 or 2");
  for (int i = 0; i < m_.n; ++i) {
    presc_[m_.xdof(i) + axis] = 1;
    s_.target[m_.xdof(i) + axis] = s_.q[m_.xdof(i) + axis];
  }
  presc_list_.clear();
  for (int i = 0; i < m_.ndof; ++i)
    if (presc_[i]) presc_list_.push_back(i);
}

void Simulator::release_all() {
  std::fill(presc_.begin(), presc_.end(), 0);
  presc_list_.clear();
  s_.presc_vel.setZero();
  drive_nodes_ = 0;
}

void Simulator::set_prescribed_positions(const std::vector<int>& nodes, const std::vector<Vec3>& x) {
  check_field(nodes.size() == x.size(), "positions_mm: one position per node");
  for (size_t k = 0; k < nodes.size(); ++k) {
    const int i = nodes[k];
    check_field(i >= 0 && i < m_.n && presc_[m_.xdof(i)], "nodes: node " + std::to_string(i) + " is not clamped");
    check_field(x[k].allFinite(), "positions_mm: must be finite");
    s_.target.segment<3>(m_.xdof(i)) = x[k];
  }
}

void Simulator::set_prescribed_twist(const std::vector<int>& edges, const std::vector<double>& theta) {
  check_field(edges.size() == theta.size(), "twist: one value per edge");
  for (size_t k = 0; k < edges.size(); ++k) {
    const int j = edges[k];
    check_field(j >= 0 && j < m_.ne && presc_[m_.tdof(j)], "twist_edges: edge " + std::to_string(j) + " is not clamped");
    s_.target[m_.tdof(j)] = theta[k];
  }
}

void Simulator::set_prescribed_velocity(const std::vector<int>& nodes, const std::vector<Vec3>& v) {
  check_field(nodes.size() == v.size(), "velocities: one velocity per node");
  for (size_t k = 0; k < nodes.size(); ++k) {
    const int i = nodes[k];
    check_field(i >= 0 && i < m_.n && presc_[m_.xdof(i)], "nodes: node " + std::to_string(i) + " is not clamped");
    s_.presc_vel.segment<3>(m_.xdof(i)) = v[k];
  }
}

void Simulator::set_prescribed_twist_rate(const std::vector<int>& edges, const std::vector<double>& w) {
  check_field(edges.size() == w.size(), "twist_rate: one value per edge");
  for (size_t k = 0; k < edges.size(); ++k) {
    const int j = edges[k];
    check_field(j >= 0 && j < m_.ne && presc_[m_.tdof(j)], "twist_edges: edge " + std::to_string(j) + " is not clamped");
    s_.presc_vel[m_.tdof(j)] = w[k];
  }
}

void Simulator::set_node_forces(const std::vector<Vec3>& f) {
  check_field(static_cast<int>(f.size()) == m_.n, "forces: expected one force per node");
  for (const Vec3& v : f) check_field(v.allFinite(), "forces: must be finite");
  fext_ = f;
}

void Simulator::set_end_moment(double M, const Vec3& axis) {
  check_field(!m_.closed, "end moment: needs an open rod");
  check_field(std::isfinite(M) && axis.norm() > 0, "end moment: invalid moment or axis");
  end_moment_ = M;
  end_axis_ = axis.normalized();
  const int j = m_.ne - 1;
  const Vec3 e = s_.q.segment<3>(m_.xdof(m_.node_b(j))) - s_.q.segment<3>(m_.xdof(m_.node_a(j)));
  s_.end_angle = end_angle_raw(e, end_axis_);
}

void Simulator::set_drive(const std::vector<Vec3>& path, double s_base, int base_nodes) {
  check_field(path.size() >= 2, "catheter path: needs at least 2 points");
  check_field(base_nodes >= 1 && base_nodes < m_.n, "base_nodes: out of range");
  path_ = Path(path);
  drive_nodes_ = base_nodes;
  std::vector<int> nodes;
  for (int i = 0; i < base_nodes; ++i) nodes.push_back(i);
  clamp(nodes, {0});
  s_.drive = DriveState();
  s_.drive.s_base = s_base;
  s_.drive.theta_base = s_.q[m_.tdof(0)];
}

void Simulator::drive_targets(double s_base, double theta_base) {
  double S = 0.0;
  for (int i = 0; i < drive_nodes_; ++i) {
    s_.target.segment<3>(m_.xdof(i)) = path_.point(s_base + S);
    if (i < m_.ne) S += m_.rest_len[i];
  }
  s_.target[m_.tdof(0)] = theta_base;
}

void Simulator::restore(const SimState& s) {
  check_field(s.q.size() == s_.q.size(), "snapshot: taken from a different rod");
  copy_state(s_, s);
  if (s_.lag.size() != lag_next_.size()) {
    s_.lag.assign(lag_next_.size(), ContactLag());
    s_.nlag = 0;
    s_.lag_valid = false;
  }
}

std::vector<Vec3> Simulator::positions() const {
  std::vector<Vec3> x(m_.n);
  for (int i = 0; i < m_.n; ++i) x[i] = s_.q.segment<3>(m_.xdof(i));
  return x;
}

std::vector<double> Simulator::twist() const {
  std::vector<double> t(m_.ne);
  for (int j = 0; j < m_.ne; ++j) t[j] = s_.q[m_.tdof(j)];
  return t;
}

void Simulator::reset_reference() {
  ref_a1_ = s_.a1;
  ref_tang_ = s_.tang;
  ref_rt_ = s_.ref_twist;
  end_ref_ = s_.end_angle;
}

void Simulator::accept_reference() {
  // The DER gradient is the exact gradient of the energy only where the reference frames were
  // transported from, so the frames follow each accepted Newton iterate.
  ref_a1_ = a1w_;
  ref_tang_ = tw_;
  ref_rt_ = rtw_;
  end_ref_ = end_angle_w_;
}

bool Simulator::compute_frames(const VecX& q) {
  for (int j = 0; j < m_.ne; ++j) {
    const Vec3 e = q.segment<3>(m_.xdof(m_.node_b(j))) - q.segment<3>(m_.xdof(m_.node_a(j)));
    const double len = e.norm();
    // An edge squeezed below a tenth of its rest length is an invalid (not a stiff) state.
    if (!(len > 0.1 * m_.rest_len[j]) || !std::isfinite(len)) return false;
    const Vec3 t = e / len;
    if (t.dot(ref_tang_[j]) < -0.999) return false;  // an edge flipped within one step
    Vec3 a = parallel_transport(ref_a1_[j], ref_tang_[j], t);
    a -= a.dot(t) * t;
    a.normalize();
    tw_[j] = t;
    a1w_[j] = a;
    len_[j] = len;
    material_frame(a, t, q[m_.tdof(j)], m1_[j], m2_[j]);
  }
  for (int v = 0; v < m_.nv; ++v) {
    const int e = m_.ve[v], f = m_.vf[v];
    if (tw_[e].dot(tw_[f]) < -0.999) return false;  // a kink folded back
    rtw_[v] = reference_twist(a1w_[e], tw_[e], a1w_[f], tw_[f], ref_rt_[v]);
  }
  if (end_moment_ != 0.0 && !m_.closed) {
    const int j = m_.ne - 1;
    const Vec3 e = q.segment<3>(m_.xdof(m_.node_b(j))) - q.segment<3>(m_.xdof(m_.node_a(j)));
    end_angle_w_ = end_ref_ + wrap_pi(end_angle_raw(e, end_axis_) - end_ref_);
  }
  return true;
}

template <int M>
static inline void add_block(BandedLDLT& band, Eigen::MatrixXd& dense, bool banded, const std::array<int, M>& idx,
                             const Eigen::Matrix<double, M, M>& H) {
  if (banded) {
    for (int a = 0; a < M; ++a)
      for (int b = 0; b <= a; ++b) band.at(idx[a], idx[b]) += H(a, b);
  } else {
    for (int a = 0; a < M; ++a)
      for (int b = 0; b < M; ++b) dense(idx[a], idx[b]) += H(a, b);
  }
}

void Simulator::add_local11(const std::array<int, 11>& idx, const Mat11& H) { add_block<11>(band_, dense_, m_.banded(), idx, H); }
void Simulator::add_local7(const std::array<int, 7>& idx, const Eigen::Matrix<double, 7, 7>& H) {
  add_block<7>(band_, dense_, m_.banded(), idx, H);
}

double Simulator::evaluate(const VecX& q, const Terms& t, bool grad, bool hess) {
  if (!compute_frames(q)) return kInf;
  const bool banded = m_.banded();
  double E = 0.0;
  if (grad) g_.setZero();
  if (hess) {
    if (banded) band_.set_zero();
    else dense_.setZero();
  }
  // Inertia |q - q_pred|^2_M / (2 h^2).
  if (t.inertia_w > 0) {
    for (int i = 0; i < m_.ndof; ++i) {
      const double d = q[i] - qpred_[i];
      const double wm = t.inertia_w * m_.mass[i];
      E += 0.5 * wm * d * d;
      if (grad) g_[i] += wm * d;
      if (hess) {
        if (banded) band_.at(i, i) += wm;
        else dense_(i, i) += wm;
      }
    }
  }
  if (t.elastic) {
    Vec6 gs;
    Mat6 Hs;
    std::array<int, 6> ix;
    for (int j = 0; j < m_.ne; ++j) {
      const int a = m_.node_a(j), b = m_.node_b(j);
      E += stretch_energy(q.segment<3>(m_.xdof(a)), q.segment<3>(m_.xdof(b)), m_.EA[j], m_.rest_len[j],
                          grad ? &gs : nullptr, hess ? &Hs : nullptr);
      if (grad) {
        g_.segment<3>(m_.xdof(a)) += gs.segment<3>(0);
        g_.segment<3>(m_.xdof(b)) += gs.segment<3>(3);
      }
      if (hess) {
        for (int k = 0; k < 3; ++k) {
          ix[k] = m_.xdof(a) + k;
          ix[3 + k] = m_.xdof(b) + k;
        }
        if (banded) {
          add_block<6>(band_, dense_, true, ix, Hs);
        } else {
          add_block<6>(band_, dense_, false, ix, Hs);
        }
      }
    }
    Vec11 gl;
    Mat11 Hl;
    for (int v = 0; v < m_.nv; ++v) {
      const int e = m_.ve[v], f = m_.vf[v];
      const auto& ix11 = m_.vidx[v];
      const VertexGeometry geo = vertex_geometry(q.segment<3>(ix11[0]), q.segment<3>(ix11[4]), q.segment<3>(ix11[8]),
                                                 m1_[e], m2_[e], m1_[f], m2_[f]);
      double twist = q[m_.tdof(f)] - q[m_.tdof(e)] + rtw_[v];
      if (m_.closed && v == 0) twist += m_.total_twist;
      if (grad) gl.setZero();
      if (hess) Hl.setZero();
      E += bend_twist_energy(geo, m_.EIv[v], m_.GJv[v], m_.vor_len[v], m_.k1r[v], m_.k2r[v], twist, m_.twist_rest[v],
                             grad ? &gl : nullptr, hess ? &Hl : nullptr);
      if (grad)
        for (int k = 0; k < 11; ++k) g_[ix11[k]] += gl[k];
      if (hess) add_local11(ix11, Hl);
    }
  }
  if (t.external) {
    for (int i = 0; i < m_.n; ++i) {
      const Vec3 f = load_scale_ * (fext_[i] + m_.mass[m_.xdof(i)] * p_.gravity);
      E -= f.dot(q.segment<3>(m_.xdof(i)));
      if (grad) g_.segment<3>(m_.xdof(i)) -= f;
    }
    if (end_moment_ != 0.0 && !m_.closed) {
      // U = -M phi, phi the unwrapped angle of the last edge about the moment axis.
      const int j = m_.ne - 1;
      const int a = m_.node_a(j), b = m_.node_b(j);
      const Vec3 e = q.segment<3>(m_.xdof(b)) - q.segment<3>(m_.xdof(a));
      const Vec3 u1 = any_perpendicular(end_axis_), u2 = end_axis_.cross(u1);
      const double ca = e.dot(u1), cb = e.dot(u2), rho2 = ca * ca + cb * cb;
      const double Mz = load_scale_ * end_moment_;
      E -= Mz * end_angle_w_;
      const Vec3 w = (ca * u2 - cb * u1) / rho2;
      if (grad) {
        g_.segment<3>(m_.xdof(a)) += Mz * w;
        g_.segment<3>(m_.xdof(b)) -= Mz * w;
      }
      if (hess) {
        const Vec3 pvec = ca * u1 + cb * u2;
        Mat3 He = -Mz * ((u2 * u1.transpose() - u1 * u2.transpose()) / rho2 - 2.0 * (w * pvec.transpose()) / rho2);
        // -M d2phi has eigenvalues +-M/rho^2; its negative half made the total Hessian
        // indefinite past ~130 degrees of bending, so only the positive half is kept.
        Eigen::SelfAdjointEigenSolver<Mat3> eig(0.5 * (He + He.transpose()));
        He = eig.eigenvectors() * eig.eigenvalues().cwiseMax(0.0).asDiagonal() * eig.eigenvectors().transpose();
        std::array<int, 6> ix;
        Mat6 H6;
        H6 << He, -He, -He, He;
        for (int k = 0; k < 3; ++k) {
          ix[k] = m_.xdof(a) + k;
          ix[3 + k] = m_.xdof(b) + k;
        }
        add_block<6>(band_, dense_, banded, ix, H6);
      }
    }
  }
  const int ns = env_.count();
  if (t.record) {
    for (int i = 0; i < m_.n; ++i) {
      fn_node_[i].setZero();
      ff_node_[i].setZero();
    }
    nlag_next_ = 0;
    min_margin_rec_ = kInf;
    if (s_.lag_valid)
      for (int k = 0; k < s_.nlag; ++k) lag_index_[static_cast<size_t>(s_.lag[k].sample) * ns + s_.lag[k].surface] = k;
  }
  n_active_ = 0;
  if (hess) n_stick_ = n_slip_ = 0;
  if (t.contact && ns > 0) {
    SurfacePoint sp[Environment::kMaxSurfaces];
    Eigen::Matrix<double, 7, 7> H7;
    const bool need_derivs = grad || hess || t.record;
    for (int k = 0; k < static_cast<int>(samples_.size()); ++k) {
      const Sample& smp = samples_[k];
      const int j = smp.edge;
      const double s = smp.s, r = m_.radius[j];
      const Vec3 p = (1.0 - s) * q.segment<3>(smp.idx[0]) + s * q.segment<3>(smp.idx[4]);
      // One pass: derivatives only of the surfaces within the barrier zone, and only if needed
      // (with a margin far above round-off, so that every surface with sp.d - r < dhat has them).
      // A sample well inside the catheter needs no lumen evaluation (not when recording: the
      // recorded margin is exact).
      const double zone = r + p_.dhat + 1e-12;
      env_.evaluate(p, need_derivs ? zone : -kInf, sp, t.record ? kInf : zone);
      bool active = false;
      const double floor_d = p_.penalty > 0 ? -p_.max_penetration : 0.0;
      for (int c = 0; c < ns; ++c) {
        const double d = sp[c].d - r;
        if (!(d > floor_d)) return kInf;
        if (d < p_.dhat) active = true;
        if (t.record) min_margin_rec_ = std::min(min_margin_rec_, d);
      }
      if (!active) continue;
      ++n_active_;
      for (int c = 0; c < ns; ++c) {
        const double d = sp[c].d - r;
        if (d >= p_.dhat) continue;
        const BarrierValue bv = p_.penalty > 0 ? quadratic_penalty(d, p_.dhat, p_.penalty / p_.kappa) : ipc_barrier(d, p_.dhat);
        E += p_.kappa * bv.b;
        if (!need_derivs) continue;
        const Vec3 gp = p_.kappa * bv.db * sp[c].grad;
        if (grad) {
          g_.segment<3>(smp.idx[0]) += (1.0 - s) * gp;
          g_.segment<3>(smp.idx[4]) += s * gp;
        }
        if (hess) {
          const Mat3 Hp = p_.kappa * (bv.ddb * sp[c].grad * sp[c].grad.transpose() + bv.db * sp[c].hess);
          H7.setZero();
          H7.block<3, 3>(0, 0) = (1.0 - s) * (1.0 - s) * Hp;
          H7.block<3, 3>(0, 4) = (1.0 - s) * s * Hp;
          H7.block<3, 3>(4, 0) = (1.0 - s) * s * Hp;
          H7.block<3, 3>(4, 4) = s * s * Hp;
          add_local7(smp.idx, H7);
        }
        if (t.record) {
          fn_node_[m_.node_a(j)] -= (1.0 - s) * gp;
          fn_node_[m_.node_b(j)] -= s * gp;
          const double gn = sp[c].grad.norm();
          if (gn > 0 && nlag_next_ < static_cast<int>(lag_next_.size())) {
            ContactLag& L = lag_next_[nlag_next_++];
            const Vec3 nrm = sp[c].grad / gn;
            L.sample = k;
            L.surface = c;
            L.lambda = std::abs(p_.kappa * bv.db) * gn;
            L.mu_s = env_.mu_s(c) >= 0 ? env_.mu_s(c) : m_.mu_s[j];
            L.mu_k = env_.mu_k(c) >= 0 ? env_.mu_k(c) : m_.mu_k[j];
            if (L.mu_k > L.mu_s) L.mu_k = L.mu_s;
            L.t1 = any_perpendicular(nrm);
            L.t2 = nrm.cross(L.t1);
            L.c = -r * tw_[j].cross(nrm);
            L.p0 = p;
            L.theta0 = q[smp.idx[3]];
            // Keep the stick anchor of a contact that persists: static friction then holds a
            // sub-threshold load indefinitely instead of creeping by a fraction of eps per step.
            const int prev = s_.lag_valid ? lag_index_[static_cast<size_t>(k) * ns + c] : -1;
            if (prev >= 0) {
              const ContactLag& P = s_.lag[prev];
              Vec3 w = p - P.p0 + P.c * (L.theta0 - P.theta0);
              w -= w.dot(nrm) * nrm;
              const double wn = w.norm();
              if (wn <= p_.friction_eps) {
                L.p0 = p - w;  // same tangential offset, as an anchor on the current tangent plane
              } else {
                L.p0 = p - (p_.friction_eps / wn) * w;  // slipped: anchor dragged to eps behind
              }
            }
          }
        }
      }
    }
  }
  if (t.friction && p_.friction && s_.lag_valid) {
    const FrictionLaw law{p_.friction_eps, p_.friction_ys};
    Eigen::Vector2d gu;
    Eigen::Matrix2d Hu;
    Eigen::Matrix<double, 3, 2> T;
    Eigen::Matrix<double, 3, 7> J;
    for (int k = 0; k < s_.nlag; ++k) {
      const ContactLag& L = s_.lag[k];
      if (L.lambda <= 0 || L.mu_s <= 0) continue;
      const Sample& smp = samples_[L.sample];
      const double s = smp.s;
      const Vec3 p = (1.0 - s) * q.segment<3>(smp.idx[0]) + s * q.segment<3>(smp.idx[4]);
      const Vec3 w = p - L.p0 + L.c * (q[smp.idx[3]] - L.theta0);
      T.col(0) = L.t1;
      T.col(1) = L.t2;
      const Eigen::Vector2d u = T.transpose() * w;
      E += friction_term(u, L.lambda, L.mu_s, L.mu_k, law, (grad || t.record) ? &gu : nullptr, hess ? &Hu : nullptr);
      if (hess) ++(u.squaredNorm() < p_.friction_eps * p_.friction_eps ? n_stick_ : n_slip_);
      if (grad || t.record) {
        const Vec3 gw = T * gu;
        if (grad) {
          g_.segment<3>(smp.idx[0]) += (1.0 - s) * gw;
          g_.segment<3>(smp.idx[4]) += s * gw;
          g_[smp.idx[3]] += L.c.dot(gw);
        }
        if (t.record) {
          ff_node_[m_.node_a(smp.edge)] -= (1.0 - s) * gw;
          ff_node_[m_.node_b(smp.edge)] -= s * gw;
        }
      }
      if (hess) {
        const Mat3 Hw = T * Hu * T.transpose();
        J.setZero();
        J.block<3, 3>(0, 0) = (1.0 - s) * Mat3::Identity();
        J.col(3) = L.c;
        J.block<3, 3>(0, 4) = s * Mat3::Identity();
        const Eigen::Matrix<double, 7, 7> H7 = J.transpose() * Hw * J;
        add_local7(smp.idx, H7);
      }
    }
  }
  if (t.record) {
    if (s_.lag_valid)
      for (int k = 0; k < s_.nlag; ++k) lag_index_[static_cast<size_t>(s_.lag[k].sample) * ns + s_.lag[k].surface] = -1;
    max_force_rec_ = 0.0;
    for (int i = 0; i < m_.n; ++i) max_force_rec_ = std::max(max_force_rec_, (fn_node_[i] + ff_node_[i]).norm());
  }
  return std::isfinite(E) ? E : kInf;
}

bool Simulator::factor_and_solve() {
  if (m_.banded()) {
    bool ok = band_.factor(0.0);
    if (!ok) {
      double dmax = 0;
      for (int i = 0; i < m_.ndof; ++i) dmax = std::max(dmax, std::abs(band_.diag(i)));
      double shift = 1e-10 * std::max(dmax, 1e-12);
      for (int k = 0; k < 24 && !ok; ++k) {
        ok = band_.factor(shift);
        if (!ok) shift *= 10.0;
      }
      // The first positive-definite shift leaves a near-singular matrix whose Newton step shoots
      // along the (former) negative direction; twice that shift keeps the step moderate. (The
      // loop used to leave 100x the first positive-definite shift: a uniform shift that large
      // froze the twist dofs (~1e-3 N m/rad) and the floppy tip, and Newton crawled for hundreds
      // of iterations into a halving and a rolled-back command; 2x: no such failure in 3,000
      // soak commands, 10x: 5.)
      if (ok) ok = band_.factor(2.0 * shift);
      if (debug_enabled()) std::fprintf(stderr, "regularised shift %.3e ok %d\n", shift, ok);
      if (!ok) return false;
    }
    band_.solve(dq_);
    return dq_.allFinite();
  }
  llt_.compute(dense_);
  if (llt_.info() != Eigen::Success) {
    const double dmax = std::max(dense_.diagonal().cwiseAbs().maxCoeff(), 1e-12);
    double shift = 1e-10 * dmax, applied = 0.0;
    bool ok = false;
    for (int k = 0; k < 24 && !ok; ++k, shift *= 10.0) {
      dense_.diagonal().array() += shift - applied;  // total added = shift
      applied = shift;
      llt_.compute(dense_);
      ok = llt_.info() == Eigen::Success;
    }
    if (!ok) return false;
  }
  dq_ = llt_.solve(dq_);
  return dq_.allFinite();
}

void Simulator::pin_prescribed() {
  for (int i : presc_list_) {
    g_[i] = 0.0;
    if (m_.banded()) band_.pin(i);
    else {
      dense_.row(i).setZero();
      dense_.col(i).setZero();
      dense_(i, i) = 1.0;
    }
  }
}

bool Simulator::solve_increment(double h, bool dynamic, int& iterations) {
  qn_ = s_.q;
  if (dynamic) qpred_ = qn_ + h * s_.v;
  Terms t;
  t.inertia_w = dynamic ? 1.0 / (h * h) : 0.0;
  reset_reference();
  double E = kInf;
  if (use_guess_) {
    // Start Newton from the drive's predictor (the wire slid along itself) when it is feasible;
    // else from the predictor with the tip held back (it would slide into a wall).
    for (int attempt = 0; attempt < 1 && !std::isfinite(E); ++attempt) {
      if (attempt == 1) predict_slide(guess_ds_, guess_dphi_, false);
      q_ = guess_;
      for (int i : presc_list_) q_[i] = pend_[i];
      E = evaluate(q_, t, true, true);
    }
  }
  if (!std::isfinite(E)) {
    q_ = s_.q;
    for (int i : presc_list_) q_[i] = pend_[i];
    E = evaluate(q_, t, true, true);
  }
  if (!std::isfinite(E)) return false;
  for (int it = 0; it < p_.max_newton; ++it) {
    ++iterations;
    pin_prescribed();
    dq_ = -g_;
    if (!factor_and_solve()) return false;
    double mx = 0, mt = 0;
    int imx = 0, imt = 0;
    for (int i = 0; i < m_.n; ++i) {
      const double v = dq_.segment<3>(m_.xdof(i)).cwiseAbs().maxCoeff();
      if (v > mx) { mx = v; imx = i; }
    }
    for (int j = 0; j < m_.ne; ++j)
      if (std::abs(dq_[m_.tdof(j)]) > mt) { mt = std::abs(dq_[m_.tdof(j)]); imt = j; }
    if (mx > p_.max_step) {
      // Trust-region cap on the position update (a line search alone would accept an overshoot).
      const double sc = p_.max_step / mx;
      dq_ *= sc;
      mx *= sc;
      mt *= sc;
    }
    const bool conv = mx < p_.tol_x && mt < p_.tol_theta;
    const double gd = g_.dot(dq_);
    double alpha = 1.0, Et = kInf;
    bool accepted = false, derivs = false;
    for (int ls = 0; ls < p_.line_search_max; ++ls) {
      qtrial_ = q_ + alpha * dq_;
      // The full step is accepted in most iterations: evaluate it with the gradient and Hessian
      // at once. Its frames are transported from q_, which is exactly what the re-evaluation
      // after accept_reference() would compute, so that evaluation is saved.
      derivs = ls == 0 && !conv;
      Et = evaluate(qtrial_, t, derivs, derivs);
      if (std::isfinite(Et) && Et <= E + 1e-4 * alpha * gd + 1e-13 * std::abs(E)) {
        accepted = true;
        break;
      }
      alpha *= 0.5;
    }
    if (!accepted) {
      // Within round-off of the minimum: keep q_ as the solution.
      return conv || (mx < 100.0 * p_.tol_x && mt < 100.0 * p_.tol_theta);
    }
    if (derivs && p_.expand_steps > 0 && g_.dot(dq_) < 0.5 * gd) {
      // The energy still falls at more than half its initial rate at the end of the full step:
      // the quadratic model is too stiff along dq (a wedged tip creeping along a wall, an
      // approach to a snap), where Newton crawls for hundreds of iterations. Try doubling the
      // step while that lowers the energy further (within the step cap).
      double best = Et, a = 1.0;
      for (int k = 0; k < p_.expand_steps && 2.0 * a * mx <= p_.max_step; ++k) {
        qexp_ = q_ + (2.0 * a) * dq_;
        const double Ee = evaluate(qexp_, t, false, false);
        if (!(Ee < best)) break;
        best = Ee;
        a *= 2.0;
      }
      if (a > 1.0) {
        qtrial_ = q_ + a * dq_;
        Et = evaluate(qtrial_, t, true, true);
        if (!std::isfinite(Et)) return false;
        alpha = a;
      } else {
        compute_frames(qtrial_);  // the frames of the full step (the trials moved them)
      }
    }
    if (debug_enabled()) std::fprintf(stderr, "it %d E %.6e gd %.3e alpha %g mx %.3e @%d mt %.3e @%d active %d stick %d slip %d\n", it, E, gd, alpha, mx, imx, mt, imt, n_active_, n_stick_, n_slip_);
    q_ = qtrial_;
    accept_reference();
    if (conv) return true;
    if (derivs) {
      E = Et;
      continue;
    }
    // Re-evaluate with frames transported from the new iterate (exact gradient there).
    E = evaluate(q_, t, true, true);
    if (!std::isfinite(E)) return false;
  }
  return false;
}

bool Simulator::finite_state() const { return s_.q.allFinite() && s_.v.allFinite(); }

void Simulator::commit(double h, bool dynamic) {
  Terms t;
  t.inertia_w = dynamic ? 1.0 / (h * h) : 0.0;
  t.record = true;
  const double E = evaluate(q_, t, true, false);
  (void)E;
  g_rec_ = g_;
  if (dynamic) s_.v = (q_ - qn_) / h;
  else s_.v.setZero();
  s_.q = q_;
  s_.a1 = a1w_;
  s_.tang = tw_;
  s_.ref_twist = rtw_;
  s_.end_angle = end_ref_;
  std::swap(s_.lag, lag_next_);
  s_.nlag = nlag_next_;
  s_.lag_valid = true;
  s_.time += dynamic ? h : 0.0;
  s_.steps += 1;
}

void Simulator::refresh_lag() {
  if (s_.lag_valid || env_.count() == 0) return;
  Terms t;
  t.inertia_w = 0;
  t.friction = false;
  t.record = true;
  reset_reference();
  if (std::isfinite(evaluate(s_.q, t, false, false))) {
    std::swap(s_.lag, lag_next_);
    s_.nlag = nlag_next_;
  } else {
    s_.nlag = 0;
  }
  s_.lag_valid = true;
}

bool Simulator::step_interval(double h, bool dynamic, double f0, double f1, int depth, CommandResult& res) {
  copy_state(stack_[depth], s_);
  // The drive's predictor, scaled to this (possibly halved) interval.
  if (slide_active_ && p_.predictor) predict_slide((f1 - f0) * slide_ds_, 0.0, true);
  use_guess_ = slide_active_ && p_.predictor && guess_valid_;
  if (spin_ != 0.0 && depth == 0 && p_.spin_predictor) {
    predict_spin(spin_);
    use_guess_ = guess_valid_;
  }
  for (int i : presc_list_) pend_[i] = pstart_[i] + f1 * (pendall_[i] - pstart_[i]);
  // A static solve that is halved also ramps the loads (continuation).
  load_scale_ = dynamic ? 1.0 : load0_ + f1 * (load1_ - load0_);
  int it = 0;
  bool ok = solve_increment(h, dynamic, it);
  res.iterations += it;
  if (ok) {
    commit(h, dynamic);
    ok = finite_state() && std::isfinite(max_force_rec_);
    if (ok) {
      res.max_wall_force = std::max(res.max_wall_force, max_force_rec_);
      return true;
    }
  }
  copy_state(s_, stack_[depth]);
  if (depth >= p_.max_halvings) return false;
  res.halvings += 1;
  const double fm = 0.5 * (f0 + f1);
  return step_interval(0.5 * h, dynamic, f0, fm, depth + 1, res) && step_interval(0.5 * h, dynamic, fm, f1, depth + 1, res);
}

CommandResult Simulator::step(int nsteps) {
  CommandResult res;
  for (int k = 0; k < nsteps; ++k) {
    refresh_lag();
    copy_state(stack_.back(), s_);
    for (int i : presc_list_) s_.target[i] += s_.presc_vel[i] * p_.dt;
    pstart_ = s_.q;
    pendall_ = s_.target;
    if (!step_interval(p_.dt, true, 0.0, 1.0, 0, res)) {
      copy_state(s_, stack_.back());
      res.ok = false;
      return res;
    }
  }
  return res;
}

CommandResult Simulator::static_solve(int load_steps, int max_iterations) {
  CommandResult res;
  refresh_lag();
  copy_state(stack_.back(), s_);
  const int keep = p_.max_newton;
  if (max_iterations > 0) p_.max_newton = max_iterations;
  pstart_ = s_.q;
  pendall_ = s_.target;
  const int steps = std::max(1, load_steps);
  for (int k = 1; k <= steps && res.ok; ++k) {
    load0_ = static_cast<double>(k - 1) / steps;
    load1_ = static_cast<double>(k) / steps;
    const VecX start = s_.q;
    // Prescribed targets ramp with the loads.
    for (int i : presc_list_) pstart_[i] = start[i];
    for (int i : presc_list_) pendall_[i] = stack_.back().q[i] + load1_ * (s_.target[i] - stack_.back().q[i]);
    if (!step_interval(1.0, false, 0.0, 1.0, 0, res)) {
      copy_state(s_, stack_.back());
      res.ok = false;
    }
  }
  load_scale_ = 1.0;
  p_.max_newton = keep;
  return res;
}

CommandResult Simulator::command(double advance, double rotate, int substeps, double duration) {
  CommandResult res;
  if (drive_nodes_ == 0 || substeps < 1 || !(duration > 0) || !std::isfinite(advance) || !std::isfinite(rotate)) {
    res.ok = false;
    return res;
  }
  const double h = duration / substeps;
  refresh_lag();
  copy_state(stack_.back(), s_);
  const DriveState d0 = s_.drive;
  for (int k = 1; k <= substeps; ++k) {
    refresh_lag();
    const double frac = static_cast<double>(k) / substeps;
    drive_targets(d0.s_base + advance * frac, d0.theta_base + rotate * frac);
    slide_active_ = true;
    slide_ds_ = advance / substeps;
    spin_ = advance == 0.0 ? rotate / substeps : 0.0;
    pstart_ = s_.q;
    pendall_ = s_.target;
    const bool ok = step_interval(h, true, 0.0, 1.0, 0, res);
    slide_active_ = false;
    spin_ = 0.0;
    guess_valid_ = false;
    if (!ok) {
      copy_state(s_, stack_.back());
      res.ok = false;
      return res;
    }
  }
  s_.drive.s_base = d0.s_base + advance;
  s_.drive.theta_base = d0.theta_base + rotate;
  s_.drive.inserted = d0.inserted + advance;
  s_.drive.rotated = d0.rotated + rotate;
  return res;
}

void Simulator::push_guess_inside(int first) {
  // Push predicted nodes (from node first on) that would lie in a wall back to a small gap
  // (along the SDF gradient).
  const int n = m_.n, ns = env_.count();
  if (ns > 0) {
    SurfacePoint sp[Environment::kMaxSurfaces];
    for (int i = first; i < n; ++i) {
      if (presc_[m_.xdof(i)]) continue;
      const double r = m_.radius[std::min(i, m_.ne - 1)];
      Vec3 p = guess_.segment<3>(m_.xdof(i));
      for (int pass = 0; pass < 3; ++pass) {
        env_.evaluate(p, true, sp);
        bool moved = false;
        for (int c = 0; c < ns; ++c) {
          const double gap = sp[c].d - r, want = 0.5 * p_.dhat;
          const double g2 = sp[c].grad.squaredNorm();
          if (gap < want && g2 > 1e-12) {
            p += (want - gap) * sp[c].grad / g2;
            moved = true;
          }
        }
        if (!moved) break;
      }
      guess_.segment<3>(m_.xdof(i)) = p;
    }
  }
}

void Simulator::predict_spin(double dphi) {
  // The wire spun rigidly about itself by dphi: every material frame turns by dphi about its
  // edge, and the pre-curved distal part (from the first vertex with a rest curvature) turns
  // rigidly about the tangent there. What a free tip does; Newton corrects for the walls.
  guess_ = s_.q;
  guess_valid_ = false;
  if (m_.closed) return;
  int v0 = -1;
  for (int v = 0; v < m_.nv && v0 < 0; ++v)
    if (std::hypot(m_.k1r[v], m_.k2r[v]) > 1e-3) v0 = v;
  const int c = v0 >= 0 ? m_.vn[v0] : m_.n;
  const Vec3 o = s_.q.segment<3>(m_.xdof(std::min(c, m_.n - 1)));
  const Vec3 axis = v0 >= 0 ? s_.tang[m_.ve[v0]] : Vec3::UnitX();
  for (int i = c + 1; i < m_.n; ++i)
    guess_.segment<3>(m_.xdof(i)) = o + rotate_about(s_.q.segment<3>(m_.xdof(i)) - o, axis, dphi);
  for (int j = 0; j < m_.ne; ++j) {
    if (m_.node_a(j) < c) {
      guess_[m_.tdof(j)] += dphi;
      continue;
    }
    // A turned edge: the twist that makes its material frame the turned one, measured from
    // the reference frame that compute_frames will transport onto the new tangent.
    const Vec3 tn = (guess_.segment<3>(m_.xdof(m_.node_b(j))) - guess_.segment<3>(m_.xdof(m_.node_a(j)))).normalized();
    Vec3 a = parallel_transport(s_.a1[j], s_.tang[j], tn);
    a = (a - a.dot(tn) * tn).normalized();
    const Vec3 want = rotate_about(s_.a1[j], axis, dphi);
    guess_[m_.tdof(j)] += signed_angle(a, want, tn);
  }
  // (Pushing turned nodes out of the walls, as the slide predictor does, sent Newton to other
  // equilibria: the tip ended in another branch of the benchmark lumen. An infeasible guess
  // is dropped instead and Newton starts from the unturned wire.)
  guess_valid_ = guess_.allFinite();
}

void Simulator::predict_slide(double ds, double dphi, bool extrapolate) {
  guess_ds_ = ds;
  guess_dphi_ = dphi;
  // Each node moves ds along the current centreline (extrapolated straight past both ends) and
  // every edge turns by dphi: what the wire does when it slides freely through the catheter.
  const int n = m_.n;
  if (m_.closed || n < 2) {
    guess_valid_ = false;
    return;
  }
  arc_[0] = 0.0;
  for (int i = 1; i < n; ++i) arc_[i] = arc_[i - 1] + (s_.q.segment<3>(m_.xdof(i)) - s_.q.segment<3>(m_.xdof(i - 1))).norm();
  guess_ = s_.q;
  int seg = 0;
  for (int i = 0; i < n; ++i) {
    const double target = extrapolate ? arc_[i] + ds : std::min(arc_[i] + ds, arc_[n - 1]);
    while (seg < n - 2 && arc_[seg + 1] < target) ++seg;
    while (seg > 0 && arc_[seg] > target) --seg;
    const Vec3 a = s_.q.segment<3>(m_.xdof(seg)), b = s_.q.segment<3>(m_.xdof(seg + 1));
    const double L = arc_[seg + 1] - arc_[seg];
    const double u = L > 0 ? (target - arc_[seg]) / L : 0.0;
    guess_.segment<3>(m_.xdof(i)) = a + u * (b - a);
  }
  (void)dphi;  // turning every edge with the base was measured to give no fewer iterations
  push_guess_inside(0);
  guess_valid_ = guess_.allFinite();
}

double Simulator::infeasible_margin() const {
  SurfacePoint sp[Environment::kMaxSurfaces];
  double m = kInf;
  const int ns = env_.count();
  for (const Sample& smp : samples_) {
    const double s = smp.s;
    const Vec3 p = (1.0 - s) * s_.q.segment<3>(smp.idx[0]) + s * s_.q.segment<3>(smp.idx[4]);
    env_.evaluate(p, false, sp);
    for (int c = 0; c < ns; ++c) m = std::min(m, sp[c].d - m_.radius[smp.edge]);
  }
  return m;
}

double Simulator::total_energy(const VecX& q, VecX* grad, Eigen::MatrixXd* hess) {
  // Static potential (elastic + external + contact + lagged friction) at q, frames from the state.
  check_field(q.size() == m_.ndof, "q: wrong size");
  Terms t;
  reset_reference();
  qn_ = s_.q;
  const double E = evaluate(q, t, grad != nullptr, hess != nullptr);
  if (grad) *grad = g_;
  if (hess) {
    if (!m_.banded()) {
      *hess = dense_;
    } else {
      *hess = Eigen::MatrixXd::Zero(m_.ndof, m_.ndof);
      for (int i = 0; i < m_.ndof; ++i)
        for (int j = std::max(0, i - band_.half_bandwidth()); j <= i; ++j) (*hess)(i, j) = (*hess)(j, i) = band_.at(i, j);
    }
  }
  return E;
}

double Simulator::elastic_energy(const VecX& q) {
  check_field(q.size() == m_.ndof, "q: wrong size");
  Terms t;
  t.external = t.contact = t.friction = false;
  reset_reference();
  return evaluate(q, t, false, false);
}

VecX Simulator::elastic_gradient(const VecX& q) {
  check_field(q.size() == m_.ndof, "q: wrong size");
  Terms t;
  t.external = t.contact = t.friction = false;
  reset_reference();
  evaluate(q, t, true, false);
  return g_;
}

Eigen::MatrixXd Simulator::elastic_hessian(const VecX& q) {
  check_field(q.size() == m_.ndof, "q: wrong size");
  Terms t;
  t.external = t.contact = t.friction = false;
  reset_reference();
  evaluate(q, t, false, true);
  if (!m_.banded()) return dense_;
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(m_.ndof, m_.ndof);
  for (int i = 0; i < m_.ndof; ++i)
    for (int j = std::max(0, i - band_.half_bandwidth()); j <= i; ++j) H(i, j) = H(j, i) = band_.at(i, j);
  return H;
}

}  // namespace rodsim
