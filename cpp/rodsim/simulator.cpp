// See simulator.hpp.
#include "simulator.hpp"

#include <limits>
#include <string>

#include "terms/barrier_contact.hpp"
#include "terms/bend_twist.hpp"
#include "terms/inertia.hpp"
#include "terms/stretch.hpp"

namespace rodsim {

namespace {
SimParams checked(const SimParams& p) {
  validate(p);
  return p;
}

SimState initial_state(const RodModel& m, const RodSpec& spec) {
  SimState s;
  RodFrames::initial_state(m, spec, s);
  return s;
}

std::vector<char> angle_dofs(const RodModel& m) {
  std::vector<char> a(m.ndof, 0);
  for (int j = 0; j < m.ne; ++j) a[m.tdof(j)] = 1;
  return a;
}

void check_tubes(const std::vector<TubeSegment>& t) {
  for (const TubeSegment& s : t)
    check_field(s.ra > 0 && s.rb > 0 && std::isfinite(s.ra) && std::isfinite(s.rb) && s.a.allFinite() && s.b.allFinite(),
                "radii_mm: tube radii must be positive and points finite");
}
}  // namespace

void validate(const RodSpec& spec) { initial_state(build_model(spec), spec); }

Simulator::Simulator(const RodSpec& spec, const SimParams& params)
    : m_(build_model(spec)),
      p_(checked(params)),
      s_(initial_state(m_, spec)),
      samples_(contact_samples(m_, p_.sample_spacing, p_.min_samples)),
      frames_(m_),
      ctx_{m_, p_, env_, s_, samples_, frames_},
      potential_(frames_),
      cons_(m_),
      newton_(p_, potential_, assembly_, angle_dofs(m_)),
      stepper_(p_, potential_, newton_, assembly_, cons_, s_, rec_),
      drive_(m_, p_, cons_, stepper_, s_) {
  assembly_.resize(m_.ndof, m_.banded());
  // Evaluation order: the order of the incremental potential in terms/term.hpp.
  potential_.add(std::make_unique<Inertia>(ctx_));
  potential_.add(std::make_unique<Stretch>(ctx_));
  potential_.add(std::make_unique<BendTwist>(ctx_));
  loads_ = &potential_.add(std::make_unique<ExternalLoads>(ctx_));
  potential_.add(std::make_unique<BarrierContact>(ctx_));
  friction_ = &potential_.add(std::make_unique<LaggedFriction>(ctx_));
  grips_ = &potential_.add(std::make_unique<Grips>(ctx_));
  environment_changed();
}

void Simulator::set_params(const SimParams& p) {
  validate(p);
  const double spacing = p_.sample_spacing;
  const int min_samples = p_.min_samples;
  p_ = p;
  p_.sample_spacing = spacing;
  p_.min_samples = min_samples;
}

void Simulator::environment_changed() {
  check_field(env_.count() <= Environment::kMaxSurfaces, "too many contact surfaces (at most 16)");
  const size_t cap = samples_.size() * std::max(1, env_.count());
  s_.lag.assign(cap, ContactLag());
  s_.nlag = 0;
  s_.lag_valid = false;
  friction_->resize(cap);
  rec_.resize(m_.n, cap);
  stepper_.resize_lag(cap);
}

void Simulator::set_lumen2d(std::vector<double> sdf, int rows, int cols, double spacing, double depth) {
  check_field(!sdf.empty() && rows > 0 && cols > 0 && sdf.size() == static_cast<size_t>(rows) * cols,
              "mask: empty distance field");
  for (double v : sdf) check_field(std::isfinite(v), "mask: distance field must be finite");
  check_field(std::isfinite(spacing) && spacing > 0, "mm_per_px: must be positive");
  check_field(std::isfinite(depth) && depth > 0, "depth_mm: must be positive");
  env_.set_lumen2d(Sdf2d(std::move(sdf), rows, cols, spacing), depth);
  environment_changed();
}

void Simulator::set_tube_lumen(std::vector<TubeSegment> tubes) {
  check_tubes(tubes);
  env_.set_tube_lumen(TubeSet(std::move(tubes)));
  environment_changed();
}

void Simulator::set_catheter(std::vector<TubeSegment> tubes, double mu_s, double mu_k) {
  check_tubes(tubes);
  check_field(std::isfinite(mu_s) && std::isfinite(mu_k) && (mu_s < 0 || mu_k <= mu_s),
              "catheter mu_k: kinetic friction must not exceed static friction (mu_s)");
  env_.set_catheter(TubeSet(std::move(tubes)), mu_s, mu_k < 0 && mu_s >= 0 ? mu_s : mu_k);
  environment_changed();
}

void Simulator::clear_lumen() {
  env_.clear_lumen();
  environment_changed();
}

void Simulator::add_plane(const Vec3& point, const Vec3& normal, double mu_s, double mu_k) {
  check_field(point.allFinite() && normal.allFinite() && normal.norm() > 0, "normal: must be non-zero");
  env_.add_plane(Plane{point, normal.normalized(), mu_s, mu_k});
  environment_changed();
}

void Simulator::add_cylinder(const Vec3& point, const Vec3& axis, double radius, double mu_s, double mu_k) {
  check_field(point.allFinite() && axis.allFinite() && axis.norm() > 0 && std::isfinite(radius) && radius > 0,
              "cylinder: axis non-zero, radius_mm positive");
  env_.add_cylinder(Cylinder{point, axis.normalized(), radius, mu_s, mu_k});
  environment_changed();
}

void Simulator::clear_obstacles() {
  env_.clear_obstacles();
  environment_changed();
}

void Simulator::clamp(const std::vector<int>& nodes, const std::vector<int>& twist_edges) { cons_.clamp(nodes, twist_edges, s_); }
void Simulator::constrain_to_plane(int axis) { cons_.constrain_to_plane(axis, s_); }

void Simulator::release() {
  cons_.release(s_);
  drive_.detach();
}

void Simulator::set_prescribed_positions(const std::vector<int>& nodes, const std::vector<Vec3>& x) {
  cons_.set_prescribed_positions(nodes, x, s_);
}
void Simulator::set_prescribed_twist(const std::vector<int>& edges, const std::vector<double>& theta) {
  cons_.set_prescribed_twist(edges, theta, s_);
}
void Simulator::set_prescribed_velocity(const std::vector<int>& nodes, const std::vector<Vec3>& v) {
  cons_.set_prescribed_velocity(nodes, v, s_);
}
void Simulator::set_prescribed_twist_rate(const std::vector<int>& edges, const std::vector<double>& w) {
  cons_.set_prescribed_twist_rate(edges, w, s_);
}

void Simulator::set_node_forces(const std::vector<Vec3>& f) { loads_->set_node_forces(f); }
void Simulator::set_end_moment(double M, const Vec3& axis) { s_.end_angle = loads_->set_end_moment(M, axis, s_.q); }
void Simulator::set_drive(const std::vector<Vec3>& path, double s_base, int base_nodes) {
  drive_.attach(path, s_base, base_nodes);
}

int Simulator::add_grip(const GripSpec& g) {
  grips_->add_grip(g, s_);
  stepper_.resize_lag(s_.lag.size());  // the snapshots take the grips' state too
  return grips_->count() - 1;
}

void Simulator::clear_grips() {
  grips_->clear(s_);
  stepper_.resize_lag(s_.lag.size());
}

void Simulator::set_roller_drive() {
  int k = 0;
  while (k < grips_->count() && !grips_->spec(k).driven) ++k;
  check_field(k < grips_->count(), "roller drive: add a driven grip (the rollers) first");
  const double eps_a = grips_->slip_tolerance(k), eps_t = grips_->slip_tolerance_angle(k);
  drive_.attach_rollers(eps_a, eps_t);
}

StepResult Simulator::step(int nsteps) { return stepper_.step(nsteps); }
StepResult Simulator::static_solve(int load_steps) { return stepper_.static_solve(load_steps); }
StepResult Simulator::command(double advance, double rotate, int substeps, double duration) {
  return drive_.command(advance, rotate, substeps, duration);
}

void Simulator::restore(const SimState& s) {
  check_field(s.q.size() == s_.q.size(), "snapshot: taken from a different rod");
  check_field(s.grips.size() == s_.grips.size(), "snapshot: taken with different grips");
  const size_t cap = s_.lag.size();
  assign(s_, s);
  if (s_.lag.size() != cap) {
    // Taken before the environment changed: rebuild the lag from the state.
    s_.lag.assign(cap, ContactLag());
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

double Simulator::clearance() const {
  SurfacePoint sp[Environment::kMaxSurfaces];
  double c = std::numeric_limits<double>::infinity();
  const int ns = env_.count();
  for (const Sample& smp : samples_) {
    env_.evaluate(sample_point(smp, s_.q), false, sp);
    for (int k = 0; k < ns; ++k) c = std::min(c, sp[k].d - m_.radius[smp.edge]);
  }
  return c;
}

double Simulator::evaluate_elastic(const VecX& q, bool gradient, bool hessian) {
  check_field(q.size() == m_.ndof, "q: expected " + std::to_string(m_.ndof) + " dofs");
  potential_.begin_solve(StepInfo{}, s_);
  return potential_.evaluate(q, assembly_, gradient, hessian, nullptr, kElastic);
}

double Simulator::elastic_energy(const VecX& q) { return evaluate_elastic(q, false, false); }

VecX Simulator::elastic_gradient(const VecX& q) {
  evaluate_elastic(q, true, false);
  return assembly_.gradient();
}

Eigen::MatrixXd Simulator::elastic_hessian(const VecX& q) {
  evaluate_elastic(q, false, true);
  return assembly_.hessian_dense();
}

VecX Simulator::reactions() const {
  const VecX& g = stepper_.last_gradient();
  VecX r = VecX::Zero(g.size());
  for (int i : cons_.list()) r[i] = g[i];  // the constraint balances the rod's force -g there
  return r;
}

}  // namespace rodsim
