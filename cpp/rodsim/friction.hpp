// Regularised Coulomb friction as a potential on the tangential slip u (a displacement over one
// time step), after IPC (Li et al. 2020) with a static coefficient above the kinetic one:
// friction force magnitude phi(y) = lambda * mu(y) * f1(y), y = |u|, where
//   f1(y) = 2y/eps - y^2/eps^2 (y < eps), 1 otherwise   (stick: a stiff spring up to slip eps)
//   mu(y) = mu_s (y <= eps), mu_k + (mu_s - mu_k) exp(-(y - eps)/y_s) beyond (static -> kinetic).
// D(y) = integral of phi, so the friction force derives from a potential and the Newton line
// search can use it. lambda (normal force) and the tangent plane are lagged from the step start.
#pragma once
#include <cmath>
#include "vec.hpp"

namespace rodsim {

struct FrictionLaw {
  double eps;  // slip tolerance [m]
  double ys;   // static-to-kinetic transition slip [m]
};

// Returns D(y); sets phi = D'(y) and dphi = D''(y).
inline double friction_potential(double y, double lambda, double mu_s, double mu_k, const FrictionLaw& law,
                                 double& phi, double& dphi) {
  const double eps = law.eps;
  if (y < eps) {
    const double f0 = -y * y * y / (3.0 * eps * eps) + y * y / eps;  // integral of f1
    phi = lambda * mu_s * (2.0 * y / eps - y * y / (eps * eps));
    dphi = lambda * mu_s * (2.0 / eps - 2.0 * y / (eps * eps));
    return lambda * mu_s * f0;
  }
  const double D0 = lambda * mu_s * (2.0 * eps / 3.0);
  const double ex = std::exp(-(y - eps) / law.ys);
  const double dm = mu_s - mu_k;
  phi = lambda * (mu_k + dm * ex);
  dphi = -lambda * dm * ex / law.ys;
  return D0 + lambda * (mu_k * (y - eps) + dm * law.ys * (1.0 - ex));
}

// Potential, gradient and (positive semi-definite) Hessian with respect to the 2D slip u.
inline double friction_term(const Eigen::Vector2d& u, double lambda, double mu_s, double mu_k,
                            const FrictionLaw& law, Eigen::Vector2d* g, Eigen::Matrix2d* H) {
  const double y = u.norm();
  double phi, dphi;
  const double D = friction_potential(y, lambda, mu_s, mu_k, law, phi, dphi);
  if (!g && !H) return D;
  if (y < law.eps) {
    // phi / y = lambda mu_s (2/eps - y/eps^2) is smooth at y = 0.
    const double a = lambda * mu_s * (2.0 / law.eps - y / (law.eps * law.eps));
    if (g) *g = a * u;
    if (H) {
      *H = a * Eigen::Matrix2d::Identity();
      if (y > 0) *H -= (lambda * mu_s / (law.eps * law.eps * y)) * (u * u.transpose());
    }
    return D;
  }
  const Eigen::Vector2d uh = u / y;
  if (g) *g = phi * uh;
  if (H) {
    const Eigen::Matrix2d uu = uh * uh.transpose();
    *H = (phi / y) * (Eigen::Matrix2d::Identity() - uu) + std::max(0.0, dphi) * uu;
  }
  return D;
}

}  // namespace rodsim
