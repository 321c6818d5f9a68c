// Elastic energies of the discrete elastic rod with analytic gradients and Hessians
// (Bergou et al. 2008; formulas as in Jawed, Novelia & O'Reilly, "A primer on the kinematics
// of discrete elastic rods", 2018). Local dof order of a vertex stencil (11 dofs):
// x_{i-1}(3), theta_e, x_i(3), theta_f, x_{i+1}(3), with e = edge i-1 and f = edge i.
#pragma once
#include <algorithm>
#include "vec.hpp"

namespace rodsim {

using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Vec11 = Eigen::Matrix<double, 11, 1>;
using Mat11 = Eigen::Matrix<double, 11, 11>;

// Stretching of one edge: E = EA (|e| - l0 - l0 ln(|e| / l0)), i.e. an axial force
// N = EA (1 - l0 / |e|) so an end force F gives delta = F L / (EA - F) (physics.md case 8); for
// small strain e it is EA l0 e^2 / 2 as in Bergou et al., and it diverges as an edge collapses.
inline double stretch_energy(const Vec3& xa, const Vec3& xb, double EA, double l0, Vec6* g, Mat6* H) {
  const Vec3 e = xb - xa;
  const double len = e.norm();
  const double ratio = len / l0;
  if (g || H) {
    const Vec3 t = e / len;
    const double N = EA * (1.0 - l0 / len);
    if (g) {
      g->segment<3>(0) = -N * t;
      g->segment<3>(3) = N * t;
    }
    if (H) {
      // Exact: EA l0/|e|^2 t t^T + N/|e| (I - t t^T). Under compression (N < 0) the transverse
      // term is negative and, for the strains a moved boundary imposes on a first iterate, larger
      // than the bending stiffness; it is clamped at zero there so Newton's direction stays a
      // descent direction without a regularising shift.
      const Mat3 tt = t * t.transpose();
      const Mat3 He = (EA * l0 / (len * len)) * tt + (std::max(0.0, N) / len) * (Mat3::Identity() - tt);
      H->block<3, 3>(0, 0) = He;
      H->block<3, 3>(3, 3) = He;
      H->block<3, 3>(0, 3) = -He;
      H->block<3, 3>(3, 0) = -He;
    }
  }
  // EA l0 (e - ln(1 + e)) with e the strain, without the cancellation of len - l0 - l0 ln(len / l0):
  // that left a round-off of ~1e-15 J per edge, above the energy decrease of Newton's last
  // iterations, so the line search stalled on noise.
  const double st = ratio - 1.0;
  const double f = std::abs(st) < 1e-3 ? st * st * (0.5 - st * (1.0 / 3.0 - st * (0.25 - st * 0.2)))
                                       : st - std::log1p(st);
  return EA * l0 * f;
}

// Geometry shared by the bending and twisting terms of one interior vertex.
struct VertexGeometry {
  Vec3 te, tf;            // unit tangents of edges e and f
  double ne, nf;          // edge lengths
  double chi;             // 1 + te . tf
  Vec3 kb;                // curvature binormal 2 te x tf / chi
  Vec3 tt;                // tilde t = (te + tf) / chi
  Vec3 m1e, m2e, m1f, m2f;  // material frames
};

inline VertexGeometry vertex_geometry(const Vec3& x0, const Vec3& x1, const Vec3& x2, const Vec3& m1e,
                                      const Vec3& m2e, const Vec3& m1f, const Vec3& m2f) {
  VertexGeometry g;
  const Vec3 e = x1 - x0, f = x2 - x1;
  g.ne = e.norm();
  g.nf = f.norm();
  g.te = e / g.ne;
  g.tf = f / g.nf;
  g.chi = 1.0 + g.te.dot(g.tf);
  g.kb = 2.0 * g.te.cross(g.tf) / g.chi;
  g.tt = (g.te + g.tf) / g.chi;
  g.m1e = m1e;
  g.m2e = m2e;
  g.m1f = m1f;
  g.m2f = m2f;
  return g;
}

// Material curvatures kappa1 = kb . (m2e + m2f)/2, kappa2 = -kb . (m1e + m1f)/2.
inline void curvatures(const VertexGeometry& g, double& k1, double& k2) {
  k1 = 0.5 * g.kb.dot(g.m2e + g.m2f);
  k2 = -0.5 * g.kb.dot(g.m1e + g.m1f);
}

// Place the 3x3 edge-space blocks (De2, DeDf, Df2) of a function of (e, f) into the 11x11
// stencil using e = x1 - x0, f = x2 - x1.
inline void scatter_edge_hessian(const Mat3& Dee, const Mat3& Def, const Mat3& Dff, Mat11& H) {
  const Mat3 Dfe = Def.transpose();
  H.block<3, 3>(0, 0) += Dee;
  H.block<3, 3>(0, 4) += -Dee + Def;
  H.block<3, 3>(0, 8) += -Def;
  H.block<3, 3>(4, 0) += -Dee + Dfe;
  H.block<3, 3>(4, 4) += Dee - Def - Dfe + Dff;
  H.block<3, 3>(4, 8) += Def - Dff;
  H.block<3, 3>(8, 0) += -Dfe;
  H.block<3, 3>(8, 4) += Dfe - Dff;
  H.block<3, 3>(8, 8) += Dff;
}

inline void scatter_edge_theta(const Vec3& De, const Vec3& Df, int col, Mat11& H) {
  const Vec3 c0 = -De, c1 = De - Df, c2 = Df;
  H.block<3, 1>(0, col) += c0;
  H.block<3, 1>(4, col) += c1;
  H.block<3, 1>(8, col) += c2;
  H.block<1, 3>(col, 0) += c0.transpose();
  H.block<1, 3>(col, 4) += c1.transpose();
  H.block<1, 3>(col, 8) += c2.transpose();
}

// Isotropic bending at one vertex: E = EI / (2 lv) [(k1 - k1r)^2 + (k2 - k2r)^2],
// lv the Voronoi (rest) length of the vertex, (k1r, k2r) the rest curvature (pre-angled tip).
// Twisting: E = GJ / (2 lv) (m - mr)^2 with m = theta_f - theta_e + reference twist.
// Gradient and Hessian accumulate into g, H (11-vectors/matrices).
inline double bend_twist_energy(const VertexGeometry& g, double EI, double GJ, double lv, double k1r,
                                double k2r, double twist, double twist_rest, Vec11* grad, Mat11* H) {
  double k1, k2;
  curvatures(g, k1, k2);
  const double d1 = k1 - k1r, d2 = k2 - k2r, dm = twist - twist_rest;
  const double kbend = EI / lv, ktw = GJ / lv;
  const double energy = 0.5 * kbend * (d1 * d1 + d2 * d2) + 0.5 * ktw * dm * dm;
  if (!grad && !H) return energy;

  const Vec3 td1 = (g.m1e + g.m1f) / g.chi;
  const Vec3 td2 = (g.m2e + g.m2f) / g.chi;
  const double ine = 1.0 / g.ne, inf = 1.0 / g.nf;
  const Vec3 Dk1De = ine * (-k1 * g.tt + g.tf.cross(td2));
  const Vec3 Dk1Df = inf * (-k1 * g.tt - g.te.cross(td2));
  const Vec3 Dk2De = ine * (-k2 * g.tt - g.tf.cross(td1));
  const Vec3 Dk2Df = inf * (-k2 * g.tt + g.te.cross(td1));

  Vec11 gk1 = Vec11::Zero(), gk2 = Vec11::Zero(), gm = Vec11::Zero();
  gk1.segment<3>(0) = -Dk1De;
  gk1.segment<3>(4) = Dk1De - Dk1Df;
  gk1.segment<3>(8) = Dk1Df;
  gk2.segment<3>(0) = -Dk2De;
  gk2.segment<3>(4) = Dk2De - Dk2Df;
  gk2.segment<3>(8) = Dk2Df;
  gk1(3) = -0.5 * g.kb.dot(g.m1e);
  gk1(7) = -0.5 * g.kb.dot(g.m1f);
  gk2(3) = -0.5 * g.kb.dot(g.m2e);
  gk2(7) = -0.5 * g.kb.dot(g.m2f);
  const Vec3 DmDe = 0.5 * ine * g.kb, DmDf = 0.5 * inf * g.kb;
  gm.segment<3>(0) = -DmDe;
  gm.segment<3>(4) = DmDe - DmDf;
  gm.segment<3>(8) = DmDf;
  gm(3) = -1.0;
  gm(7) = 1.0;

  if (grad) *grad += kbend * (d1 * gk1 + d2 * gk2) + ktw * dm * gm;
  if (!H) return energy;

  // Second derivatives of the curvatures and the twist, each weighted by its factor in the
  // Hessian (kbend d1, kbend d2, ktw dm), summed in edge space and scattered once.
  const Mat3 I = Mat3::Identity();
  const double ne2 = g.ne * g.ne, nf2 = g.nf * g.nf, nenf = g.ne * g.nf;
  const Mat3 tt_tt = g.tt * g.tt.transpose();
  const Mat3 Pe = I - g.te * g.te.transpose(), Pf = I - g.tf * g.tf.transpose();
  const Mat3 Ief = I + g.te * g.tf.transpose();
  const double w1 = kbend * d1, w2 = kbend * d2, wm = ktw * dm;
  Mat3 Dee, Def, Dff;
  Vec3 DeTe, DeTf, DfTe, DfTf;
  double H33, H77;
  {
    const Vec3 a = g.tf.cross(td2), b = g.te.cross(td2);
    const Mat3 a_tt = a * g.tt.transpose(), b_tt = b * g.tt.transpose();
    const Mat3 kb_m2e = g.kb * g.m2e.transpose(), kb_m2f = g.kb * g.m2f.transpose();
    Dee = w1 * ((2.0 * k1 * tt_tt - a_tt - a_tt.transpose()) / ne2 - k1 / (g.chi * ne2) * Pe +
                (kb_m2e + kb_m2e.transpose()) / (4.0 * ne2));
    Dff = w1 * ((2.0 * k1 * tt_tt + b_tt + b_tt.transpose()) / nf2 - k1 / (g.chi * nf2) * Pf +
                (kb_m2f + kb_m2f.transpose()) / (4.0 * nf2));
    Def = w1 * (-k1 / (g.chi * nenf) * Ief + (2.0 * k1 * tt_tt - a_tt + b_tt.transpose() - cross_matrix(td2)) / nenf);
    H33 = w1 * (-0.5 * g.kb.dot(g.m2e));
    H77 = w1 * (-0.5 * g.kb.dot(g.m2f));
    DeTe = w1 * ine * (0.5 * g.kb.dot(g.m1e) * g.tt - g.tf.cross(g.m1e) / g.chi);
    DeTf = w1 * ine * (0.5 * g.kb.dot(g.m1f) * g.tt - g.tf.cross(g.m1f) / g.chi);
    DfTe = w1 * inf * (0.5 * g.kb.dot(g.m1e) * g.tt + g.te.cross(g.m1e) / g.chi);
    DfTf = w1 * inf * (0.5 * g.kb.dot(g.m1f) * g.tt + g.te.cross(g.m1f) / g.chi);
  }
  {
    const Vec3 a = g.tf.cross(td1), b = g.te.cross(td1);
    const Mat3 a_tt = a * g.tt.transpose(), b_tt = b * g.tt.transpose();
    const Mat3 kb_m1e = g.kb * g.m1e.transpose(), kb_m1f = g.kb * g.m1f.transpose();
    Dee += w2 * ((2.0 * k2 * tt_tt + a_tt + a_tt.transpose()) / ne2 - k2 / (g.chi * ne2) * Pe -
                 (kb_m1e + kb_m1e.transpose()) / (4.0 * ne2));
    Dff += w2 * ((2.0 * k2 * tt_tt - b_tt - b_tt.transpose()) / nf2 - k2 / (g.chi * nf2) * Pf -
                 (kb_m1f + kb_m1f.transpose()) / (4.0 * nf2));
    Def += w2 * (-k2 / (g.chi * nenf) * Ief + (2.0 * k2 * tt_tt + a_tt - b_tt.transpose() + cross_matrix(td1)) / nenf);
    H33 += w2 * (0.5 * g.kb.dot(g.m1e));
    H77 += w2 * (0.5 * g.kb.dot(g.m1f));
    DeTe += w2 * ine * (0.5 * g.kb.dot(g.m2e) * g.tt - g.tf.cross(g.m2e) / g.chi);
    DeTf += w2 * ine * (0.5 * g.kb.dot(g.m2f) * g.tt - g.tf.cross(g.m2f) / g.chi);
    DfTe += w2 * inf * (0.5 * g.kb.dot(g.m2e) * g.tt + g.te.cross(g.m2e) / g.chi);
    DfTf += w2 * inf * (0.5 * g.kb.dot(g.m2f) * g.tt + g.te.cross(g.m2f) / g.chi);
  }
  {
    // Second derivatives of the reference twist.
    const Vec3 te_tt = g.te + g.tt, tf_tt = g.tf + g.tt;
    Dee += (-0.25 * wm / ne2) * (g.kb * te_tt.transpose() + te_tt * g.kb.transpose());
    Dff += (-0.25 * wm / nf2) * (g.kb * tf_tt.transpose() + tf_tt * g.kb.transpose());
    Def += (0.5 * wm / nenf) * (2.0 / g.chi * cross_matrix(g.te) - g.kb * g.tt.transpose());
  }
  scatter_edge_hessian(Dee, Def, Dff, *H);
  (*H)(3, 3) += H33;
  (*H)(7, 7) += H77;
  scatter_edge_theta(DeTe, DfTe, 3, *H);
  scatter_edge_theta(DeTf, DfTf, 7, *H);
  H->noalias() += kbend * (gk1 * gk1.transpose() + gk2 * gk2.transpose()) + ktw * (gm * gm.transpose());
  return energy;
}

}  // namespace rodsim
