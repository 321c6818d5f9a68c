// Prescribed dofs (clamps, planar constraints, the drive's base): a mask over the dofs and their
// targets (SimState::target, reached at the end of the next step, ramped linearly over it) and
// rates (SimState::presc_vel, added to the targets every step).
#pragma once
#include <vector>
#include "rod.hpp"
#include "state.hpp"

namespace rodsim {

class Constraints {
 public:
  explicit Constraints(const RodModel& m) : m_(m), mask_(m.ndof, 0) {}

  // Prescribe node positions and edge twists at their current values.
  void clamp(const std::vector<int>& nodes, const std::vector<int>& twist_edges, SimState& s);
  // Hold coordinate `axis` of every node (a planar problem).
  void constrain_to_plane(int axis, SimState& s);
  void release(SimState& s);

  void set_prescribed_positions(const std::vector<int>& nodes, const std::vector<Vec3>& x, SimState& s) const {
    set_node_values(nodes, x, "positions_mm", s.target);  // [m]
  }
  void set_prescribed_twist(const std::vector<int>& edges, const std::vector<double>& theta, SimState& s) const {
    set_edge_values(edges, theta, "twist", s.target);  // [rad]
  }
  void set_prescribed_velocity(const std::vector<int>& nodes, const std::vector<Vec3>& v, SimState& s) const {
    set_node_values(nodes, v, "velocities", s.presc_vel);  // [m/s]
  }
  void set_prescribed_twist_rate(const std::vector<int>& edges, const std::vector<double>& w, SimState& s) const {
    set_edge_values(edges, w, "twist_rate", s.presc_vel);  // [rad/s]
  }

  bool prescribed(int dof) const { return mask_[dof] != 0; }
  const std::vector<char>& mask() const { return mask_; }
  const std::vector<int>& list() const { return list_; }

 private:
  void rebuild_list();
  void check_node(int i) const;
  void check_edge(int j) const;
  // Values of clamped nodes' positions (or edges' twists) into a dof vector, checked.
  void set_node_values(const std::vector<int>& nodes, const std::vector<Vec3>& x, const char* name, VecX& into) const;
  void set_edge_values(const std::vector<int>& edges, const std::vector<double>& x, const char* name, VecX& into) const;

  const RodModel& m_;
  std::vector<char> mask_;
  std::vector<int> list_;
};

}  // namespace rodsim
