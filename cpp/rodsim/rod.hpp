// Rod description (materials per edge, rest shape) and the derived discrete model: dof layout
// x0, theta0, x1, theta1, ... (so the Hessian is banded), Voronoi lengths, lumped masses, rest
// curvatures and twists measured in a space-parallel reference frame of the rest shape.
#pragma once
#include <array>
#include <string>
#include <vector>
#include "check.hpp"
#include "elastic.hpp"
#include "frames.hpp"

namespace rodsim {

struct RodSpec {
  std::vector<Vec3> rest_positions;  // n nodes [m]
  std::vector<Vec3> positions;       // initial positions (empty: rest) [m]
  // Per edge: radius [m], EI and GJ [N m^2], EA [N], density [kg/m^3], friction coefficients mu_s >= mu_k.
  std::vector<double> radius, EI, GJ, EA, density, mu_s, mu_k;
  bool closed = false;
  double total_twist = 0.0;  // closed rods: twist added at the closing vertex [rad]
  bool straight_rest = false;  // rest curvature zero (naturally straight) whatever the rest shape
  // Per edge: contact samples at most this far apart [m] (empty: SimParams::sample_spacing for all),
  // so that edges that only ever lie in a gently curved catheter are sampled sparsely.
  std::vector<double> sample_spacing;
};

struct RodModel {
  int n = 0;       // nodes
  int ne = 0;      // edges
  int nv = 0;      // interior vertices carrying bending/twist
  int ndof = 0;
  bool closed = false;
  double total_twist = 0.0;
  std::vector<double> radius, EI, GJ, EA, density, mu_s, mu_k;  // per edge
  std::vector<double> sample_spacing;                           // per edge, or empty
  std::vector<double> rest_len;                                 // per edge
  // Vertex v couples edges ve[v] (e) and vf[v] (f) around node vn[v].
  std::vector<int> ve, vf, vn;
  std::vector<double> vor_len, EIv, GJv, k1r, k2r, twist_rest;  // per vertex
  std::vector<std::array<int, 11>> vidx;                        // global dofs of each stencil
  VecX mass;                                                    // diagonal mass per dof
  std::vector<Vec3> rest_a1;                                    // rest reference frames

  int xdof(int node) const { return 4 * node; }  // first of the node's three position dofs [m]
  int tdof(int edge) const { return 4 * edge + 3; }  // the edge's material angle [rad]
  int node_a(int edge) const { return edge; }
  int node_b(int edge) const { return (edge + 1) % n; }
  // The six position dofs of nodes a and b (ascending for a < b).
  std::array<int, 6> pair_dofs(int a, int b) const {
    return {xdof(a), xdof(a) + 1, xdof(a) + 2, xdof(b), xdof(b) + 1, xdof(b) + 2};
  }
  bool banded() const { return !closed; }
};

inline RodModel build_model(const RodSpec& spec) {
  RodModel m;
  m.n = static_cast<int>(spec.rest_positions.size());
  m.closed = spec.closed;
  check_field(m.n >= (spec.closed ? 3 : 2), "rest_positions_mm: need at least 2 nodes (3 for a closed rod)");
  m.ne = spec.closed ? m.n : m.n - 1;
  m.nv = spec.closed ? m.n : m.n - 2;
  m.ndof = spec.closed ? 4 * m.n : 4 * m.n - 1;
  m.total_twist = spec.total_twist;
  auto per_edge = [&](const std::vector<double>& v, const char* name, bool positive) {
    check_field(static_cast<int>(v.size()) == m.ne,
                std::string(name) + ": expected one value per edge (" + std::to_string(m.ne) + "), got " +
                    std::to_string(v.size()));
    for (double x : v) {
      check_field(std::isfinite(x), std::string(name) + ": must be finite");
      check_field(positive ? x > 0.0 : x >= 0.0, std::string(name) + (positive ? ": must be positive" : ": must be non-negative"));
    }
    return v;
  };
  m.radius = per_edge(spec.radius, "radius_mm", true);
  m.EI = per_edge(spec.EI, "EI", true);
  m.GJ = per_edge(spec.GJ, "GJ", true);
  m.EA = per_edge(spec.EA, "EA", true);
  m.density = per_edge(spec.density, "density", true);
  m.mu_s = per_edge(spec.mu_s, "mu_s", false);
  m.mu_k = per_edge(spec.mu_k, "mu_k", false);
  for (int j = 0; j < m.ne; ++j)
    check_field(m.mu_k[j] <= m.mu_s[j], "mu_k: kinetic friction must not exceed static friction (mu_s)");
  if (!spec.sample_spacing.empty()) m.sample_spacing = per_edge(spec.sample_spacing, "sample_spacing_mm", true);

  const auto& X = spec.rest_positions;
  for (const Vec3& x : X) check_field(x.allFinite(), "rest_positions_mm: must be finite");
  if (!spec.positions.empty()) {
    check_field(spec.positions.size() == X.size(), "positions_mm: expected " + std::to_string(m.n) + " nodes, got " +
                                                       std::to_string(spec.positions.size()));
    for (const Vec3& x : spec.positions) check_field(x.allFinite(), "positions_mm: must be finite");
  }
  m.rest_len.resize(m.ne);
  std::vector<Vec3> t(m.ne);
  for (int j = 0; j < m.ne; ++j) {
    const Vec3 e = X[m.node_b(j)] - X[m.node_a(j)];
    m.rest_len[j] = e.norm();
    check_field(m.rest_len[j] > 1e-9, "rest_positions_mm: zero-length edge " + std::to_string(j));
    t[j] = e / m.rest_len[j];
  }
  // Space-parallel reference frame along the rest shape; material frame = reference (theta = 0).
  m.rest_a1.resize(m.ne);
  m.rest_a1[0] = any_perpendicular(t[0]);
  for (int j = 1; j < m.ne; ++j) {
    check_field(t[j - 1].dot(t[j]) > -0.99, "rest_positions_mm: the rest shape folds back on itself at node " + std::to_string(j));
    m.rest_a1[j] = parallel_transport(m.rest_a1[j - 1], t[j - 1], t[j]).normalized();
  }

  m.ve.resize(m.nv);
  m.vf.resize(m.nv);
  m.vn.resize(m.nv);
  m.vor_len.resize(m.nv);
  m.EIv.resize(m.nv);
  m.GJv.resize(m.nv);
  m.k1r.resize(m.nv);
  m.k2r.resize(m.nv);
  m.twist_rest.resize(m.nv);
  m.vidx.resize(m.nv);
  for (int v = 0; v < m.nv; ++v) {
    const int node = m.closed ? v : v + 1;
    const int e = m.closed ? (v + m.n - 1) % m.n : v;
    const int f = m.closed ? v : v + 1;
    m.ve[v] = e;
    m.vf[v] = f;
    m.vn[v] = node;
    m.vor_len[v] = 0.5 * (m.rest_len[e] + m.rest_len[f]);
    m.EIv[v] = 0.5 * (m.EI[e] + m.EI[f]);
    m.GJv[v] = 0.5 * (m.GJ[e] + m.GJ[f]);
    const int nprev = m.node_a(e), nnext = m.node_b(f);
    auto& ix = m.vidx[v];
    for (int k = 0; k < 3; ++k) {
      ix[k] = m.xdof(nprev) + k;
      ix[4 + k] = m.xdof(node) + k;
      ix[8 + k] = m.xdof(nnext) + k;
    }
    ix[3] = m.tdof(e);
    ix[7] = m.tdof(f);
    Vec3 m1e, m2e, m1f, m2f;
    material_frame(m.rest_a1[e], t[e], 0.0, m1e, m2e);
    material_frame(m.rest_a1[f], t[f], 0.0, m1f, m2f);
    const VertexGeometry g = vertex_geometry(X[nprev], X[node], X[nnext], m1e, m2e, m1f, m2f);
    curvatures(g, m.k1r[v], m.k2r[v]);
    if (spec.straight_rest) m.k1r[v] = m.k2r[v] = 0.0;
    // The rest twist is zero for a space-parallel frame, except at the closing vertex of a
    // closed rod where the frame's holonomy appears.
    m.twist_rest[v] = spec.straight_rest ? 0.0 : reference_twist(m.rest_a1[e], t[e], m.rest_a1[f], t[f], 0.0);
  }

  m.mass = VecX::Zero(m.ndof);
  for (int j = 0; j < m.ne; ++j) {
    const double r = m.radius[j];
    const double A = M_PI * r * r;
    const double me = m.density[j] * A * m.rest_len[j];
    m.mass[m.xdof(m.node_a(j))] += 0.5 * me;
    m.mass[m.xdof(m.node_b(j))] += 0.5 * me;
    m.mass[m.tdof(j)] = me * 0.5 * r * r;  // rho J l with J = A r^2 / 2
  }
  for (int i = 0; i < m.n; ++i) {
    m.mass[m.xdof(i) + 1] = m.mass[m.xdof(i)];
    m.mass[m.xdof(i) + 2] = m.mass[m.xdof(i)];
  }
  return m;
}

}  // namespace rodsim
