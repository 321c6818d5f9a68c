// The free space the rod lives in, as a set of signed distance functions ("surfaces"), each
// positive in free space: a 2D lumen (mask SDF) confined between two channel plates, or a 3D
// tube tree, each united with the guiding catheter's interior (max of the SDFs); plus planes
// and cylinders for validation set-ups. Contact is an IPC barrier on d = sdf - r per sample.
// Where the catheter's interior gives a surface its value, the contact is with the catheter wall
// (SurfacePoint::catheter), whose friction coefficients may differ from the vessel's.
#pragma once
#include <limits>
#include <vector>
#include "sdf2d.hpp"
#include "tubes.hpp"

namespace rodsim {

struct SurfacePoint {
  double d;     // signed distance, positive in free space [m]
  Vec3 grad;    // gradient of d
  Mat3 hess;    // Hessian of d
  bool catheter = false;  // d is the catheter interior's (the wall touched is the catheter's)
};

struct Plane {
  Vec3 point, normal;  // free side: normal . (p - point) > 0
  double mu_s, mu_k;   // < 0: use the rod's per-edge coefficients
};

struct Cylinder {
  Vec3 point, axis;  // solid cylinder; free space outside radius
  double radius;
  double mu_s, mu_k;
};

enum class SurfaceKind { LumenWall, PlateTop, PlateBottom, TubeLumen, Catheter, Plane, Cylinder };

class Environment {
 public:
  static constexpr int kMaxSurfaces = 16;

  void set_lumen2d(Sdf2d sdf, double depth) {
    sdf2d_ = std::move(sdf);
    depth_ = depth;
    tubes_ = TubeSet();
    rebuild();
  }
  void set_tube_lumen(TubeSet tubes) {
    tubes_ = std::move(tubes);
    sdf2d_ = Sdf2d();
    rebuild();
  }
  // The catheter interior; mu < 0: the rod's own coefficients against its wall.
  void set_catheter(TubeSet cath, double mu_s = -1.0, double mu_k = -1.0) {
    cath_ = std::move(cath);
    cath_mu_s_ = mu_s;
    cath_mu_k_ = mu_k;
    rebuild();
  }
  void clear_lumen() {
    sdf2d_ = Sdf2d();
    tubes_ = TubeSet();
    cath_ = TubeSet();
    rebuild();
  }
  void add_plane(const Plane& p) {
    planes_.push_back(p);
    rebuild();
  }
  void add_cylinder(const Cylinder& c) {
    cylinders_.push_back(c);
    rebuild();
  }
  void clear_obstacles() {
    planes_.clear();
    cylinders_.clear();
    rebuild();
  }

  int count() const { return static_cast<int>(kinds_.size()); }
  SurfaceKind kind(int k) const { return kinds_[k]; }
  // Friction coefficients of surface k, negative when the rod's own apply.
  double mu_s(int k) const { return mus_[k]; }
  double mu_k(int k) const { return muk_[k]; }
  // Friction coefficients against the catheter wall, negative when the rod's own apply.
  double catheter_mu_s() const { return cath_mu_s_; }
  double catheter_mu_k() const { return cath_mu_k_; }
  // A bound on |grad| of every surface's value where it is positive, and a counter that changes
  // whenever the environment does (for caches of surface values, terms/barrier_contact.hpp).
  double lipschitz() const { return lipschitz_; }
  unsigned long generation() const { return generation_; }
  bool has_lumen() const { return !sdf2d_.empty() || !tubes_.empty() || !cath_.empty(); }
  const Sdf2d& sdf2d() const { return sdf2d_; }
  const TubeSet& tubes() const { return tubes_; }
  const TubeSet& catheter() const { return cath_; }
  double depth() const { return depth_; }

  // Evaluate every surface at p into out[0 .. count()). Derivatives only if derivs.
  void evaluate(const Vec3& p, bool derivs, SurfacePoint* out) const {
    evaluate(p, derivs ? std::numeric_limits<double>::infinity() : -std::numeric_limits<double>::infinity(), out);
  }

  // Evaluate every surface at p into out[0 .. count()); gradient and Hessian only of the
  // surfaces whose value lies below deriv_below (the ones in contact), in one pass. Where the
  // catheter interior alone gives a value of at least skip_above, the lumen surfaces united
  // with it (wall and plates, or the tube tree) report that value, a lower bound of their own
  // (their union with the catheter is a max), without evaluating the lumen.
  void evaluate(const Vec3& p, double deriv_below, SurfacePoint* out,
                double skip_above = std::numeric_limits<double>::infinity()) const {
    const bool has_cath = !cath_.empty();
    TubeSet::Hit ch;
    if (has_cath) ch = cath_.nearest(p);
    const bool covered = has_cath && ch.value >= skip_above && ch.value >= deriv_below;
    bool cath_done = false;
    Vec3 cath_grad = Vec3::Zero();
    Mat3 cath_hess = Mat3::Zero();
    // The union with the catheter interior: true if the catheter is the larger (then sp holds
    // its value and, when wanted, its derivatives).
    auto unite = [&](SurfacePoint& sp) {
      sp.catheter = false;
      if (!(has_cath && ch.value > sp.d)) return false;
      sp.d = ch.value;
      sp.catheter = true;
      if (sp.d < deriv_below) {
        if (!cath_done && ch.seg >= 0) cath_.derivs(p, ch, cath_grad, cath_hess);
        cath_done = true;
        sp.grad = cath_grad;
        sp.hess = cath_hess;
      }
      return true;
    };
    int k = 0;
    if (covered && !sdf2d_.empty()) {
      for (int c = 0; c < 3; ++c) {
        out[k].d = ch.value;
        out[k++].catheter = true;
      }
    } else if (covered && !tubes_.empty()) {
      out[k].d = ch.value;
      out[k++].catheter = true;
    } else if (!sdf2d_.empty()) {
      SurfacePoint& w = out[k++];
      w.d = sdf2d_.value(p.x(), p.y());
      if (!unite(w) && w.d < deriv_below) {
        const Sdf2dSample s = sdf2d_.eval(p.x(), p.y());
        w.d = s.value;
        w.grad = Vec3(s.grad.x(), s.grad.y(), 0.0);
        w.hess.setZero();
        w.hess.topLeftCorner<2, 2>() = s.hess;
      }
      SurfacePoint& top = out[k++];
      top.d = 0.5 * depth_ - p.z();
      if (!unite(top) && top.d < deriv_below) {
        top.grad = Vec3(0, 0, -1);
        top.hess.setZero();
      }
      SurfacePoint& bot = out[k++];
      bot.d = 0.5 * depth_ + p.z();
      if (!unite(bot) && bot.d < deriv_below) {
        bot.grad = Vec3(0, 0, 1);
        bot.hess.setZero();
      }
    } else if (!tubes_.empty()) {
      SurfacePoint& w = out[k++];
      const TubeSet::Hit h = tubes_.nearest(p);
      w.d = h.value;
      if (!unite(w) && w.d < deriv_below) {
        w.grad.setZero();
        w.hess.setZero();
        if (h.seg >= 0) tubes_.derivs(p, h, w.grad, w.hess);
      }
    } else if (has_cath) {
      SurfacePoint& w = out[k++];
      w.d = ch.value;
      w.catheter = true;
      if (w.d < deriv_below) {
        w.grad.setZero();
        w.hess.setZero();
        if (ch.seg >= 0) cath_.derivs(p, ch, w.grad, w.hess);
      }
    }
    for (const Plane& pl : planes_) {
      SurfacePoint& s = out[k++];
      s.catheter = false;
      s.d = pl.normal.dot(p - pl.point);
      if (s.d < deriv_below) {
        s.grad = pl.normal;
        s.hess.setZero();
      }
    }
    for (const Cylinder& c : cylinders_) {
      SurfacePoint& s = out[k++];
      s.catheter = false;
      const Vec3 w = p - c.point;
      const Vec3 radial = w - w.dot(c.axis) * c.axis;
      const double rho = std::max(radial.norm(), 1e-12);
      s.d = rho - c.radius;
      if (s.d < deriv_below) {
        const Vec3 n = radial / rho;
        s.grad = n;
        s.hess = (Mat3::Identity() - c.axis * c.axis.transpose() - n * n.transpose()) / rho;
      }
    }
  }

 private:
  void rebuild() {
    kinds_.clear();
    mus_.clear();
    muk_.clear();
    auto push = [&](SurfaceKind k, double ms, double mk) {
      kinds_.push_back(k);
      mus_.push_back(ms);
      muk_.push_back(mk);
    };
    if (!sdf2d_.empty()) {
      push(SurfaceKind::LumenWall, -1, -1);
      push(SurfaceKind::PlateTop, -1, -1);
      push(SurfaceKind::PlateBottom, -1, -1);
    } else if (!tubes_.empty()) {
      push(SurfaceKind::TubeLumen, -1, -1);
    } else if (!cath_.empty()) {
      push(SurfaceKind::Catheter, -1, -1);
    }
    for (const Plane& p : planes_) push(SurfaceKind::Plane, p.mu_s, p.mu_k);
    for (const Cylinder& c : cylinders_) push(SurfaceKind::Cylinder, c.mu_s, c.mu_k);
    // Plates, planes and cylinders: 1; a union (max) keeps the largest constant of its parts.
    lipschitz_ = 1.0;
    if (!sdf2d_.empty()) lipschitz_ = std::max(lipschitz_, sdf2d_.lipschitz());
    if (!tubes_.empty()) lipschitz_ = std::max(lipschitz_, tubes_.lipschitz());
    if (!cath_.empty()) lipschitz_ = std::max(lipschitz_, cath_.lipschitz());
    ++generation_;
  }

  Sdf2d sdf2d_;
  double depth_ = 0.0;
  TubeSet tubes_, cath_;
  double cath_mu_s_ = -1.0, cath_mu_k_ = -1.0;
  std::vector<Plane> planes_;
  std::vector<Cylinder> cylinders_;
  std::vector<SurfaceKind> kinds_;
  std::vector<double> mus_, muk_;
  double lipschitz_ = 1.0;
  unsigned long generation_ = 0;
};

}  // namespace rodsim
