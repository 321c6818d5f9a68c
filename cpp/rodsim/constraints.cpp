// See constraints.hpp.
#include "constraints.hpp"

#include <string>

namespace rodsim {

void Constraints::rebuild_list() {
  list_.clear();
  for (int i = 0; i < m_.ndof; ++i)
    if (mask_[i]) list_.push_back(i);
}

void Constraints::clamp(const std::vector<int>& nodes, const std::vector<int>& twist_edges, SimState& s) {
  for (int i : nodes) check_field(i >= 0 && i < m_.n, "nodes: index " + std::to_string(i) + " out of range");
  for (int j : twist_edges) check_field(j >= 0 && j < m_.ne, "twist_edges: index " + std::to_string(j) + " out of range");
  for (int i : nodes) {
    for (int k = 0; k < 3; ++k) mask_[m_.xdof(i) + k] = 1;
    s.target.segment<3>(m_.xdof(i)) = s.q.segment<3>(m_.xdof(i));
  }
  for (int j : twist_edges) {
    mask_[m_.tdof(j)] = 1;
    s.target[m_.tdof(j)] = s.q[m_.tdof(j)];
  }
  rebuild_list();
}

void Constraints::constrain_to_plane(int axis, SimState& s) {
  check_field(axis >= 0 && axis < 3, "axis: must be 0, 1 or 2");
  for (int i = 0; i < m_.n; ++i) {
    mask_[m_.xdof(i) + axis] = 1;
    s.target[m_.xdof(i) + axis] = s.q[m_.xdof(i) + axis];
  }
  rebuild_list();
}

void Constraints::release(SimState& s) {
  std::fill(mask_.begin(), mask_.end(), 0);
  list_.clear();
  s.presc_vel.setZero();
}

void Constraints::check_node(int i) const {
  check_field(i >= 0 && i < m_.n && mask_[m_.xdof(i)], "nodes: node " + std::to_string(i) + " is not clamped");
}

void Constraints::check_edge(int j) const {
  check_field(j >= 0 && j < m_.ne && mask_[m_.tdof(j)], "twist_edges: edge " + std::to_string(j) + " is not clamped");
}

void Constraints::set_node_values(const std::vector<int>& nodes, const std::vector<Vec3>& x, const char* name,
                                  VecX& into) const {
  check_field(nodes.size() == x.size(), std::string(name) + ": one value per node");
  for (size_t k = 0; k < nodes.size(); ++k) {
    check_node(nodes[k]);
    check_field(x[k].allFinite(), std::string(name) + ": must be finite");
  }
  for (size_t k = 0; k < nodes.size(); ++k) into.segment<3>(m_.xdof(nodes[k])) = x[k];
}

void Constraints::set_edge_values(const std::vector<int>& edges, const std::vector<double>& x, const char* name,
                                  VecX& into) const {
  check_field(edges.size() == x.size(), std::string(name) + ": one value per edge");
  for (size_t k = 0; k < edges.size(); ++k) {
    check_edge(edges[k]);
    check_field(std::isfinite(x[k]), std::string(name) + ": must be finite");
  }
  for (size_t k = 0; k < edges.size(); ++k) into[m_.tdof(edges[k])] = x[k];
}

}  // namespace rodsim
