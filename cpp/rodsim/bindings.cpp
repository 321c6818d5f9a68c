// pybind11 bindings of the rodsim core (module gwtool._rodsim), SI units: the C++ structs as they
// are, arrays in and out as numpy, std::invalid_argument as ValueError. No logic lives here.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdio>
#include <string>

#include "simulator.hpp"

namespace py = pybind11;
using namespace rodsim;

namespace {
using RowMat3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using RowMatX = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

std::vector<Vec3> to_points(const RowMat3& a) {
  std::vector<Vec3> p(a.rows());
  for (Eigen::Index i = 0; i < a.rows(); ++i) p[i] = a.row(i).transpose();
  return p;
}
RowMat3 from_points(const std::vector<Vec3>& p) {
  RowMat3 a(p.size(), 3);
  for (size_t i = 0; i < p.size(); ++i) a.row(i) = p[i].transpose();
  return a;
}
std::vector<TubeSegment> to_segments(const RowMatX& a) {
  if (a.rows() > 0 && a.cols() != 8) throw std::invalid_argument("segments: expected a (k, 8) array ax ay az bx by bz ra rb");
  std::vector<TubeSegment> s(a.rows());
  for (Eigen::Index i = 0; i < a.rows(); ++i)
    s[i] = TubeSegment{Vec3(a(i, 0), a(i, 1), a(i, 2)), Vec3(a(i, 3), a(i, 4), a(i, 5)), a(i, 6), a(i, 7)};
  return s;
}
template <class T, class F>
auto points_property(F T::*field) {
  return std::make_pair([field](const T& t) { return from_points(t.*field); },
                        [field](T& t, const RowMat3& a) { t.*field = to_points(a); });
}
}  // namespace

PYBIND11_MODULE(_rodsim, m) {
  m.doc() = "rodsim: implicit discrete-elastic-rod core (SI units)";
  m.attr("MAX_ROLLER_SUBSTEPS") = kMaxRollerSubsteps;  // drive.hpp: roller steps per sub-command at most

  m.def(
      "banded_solve",
      [](const Eigen::MatrixXd& A, int half_bandwidth, Eigen::VectorXd rhs) {
        // Factor the band of a symmetric matrix and solve (exposed for tests of the LDL^T).
        const int n = static_cast<int>(A.rows());
        BandedLDLT band(n, half_bandwidth);
        for (int i = 0; i < n; ++i)
          for (int j = std::max(0, i - half_bandwidth); j <= i; ++j) band.at(i, j) = A(i, j);
        if (!band.factor()) throw std::invalid_argument("matrix: not positive definite");
        band.solve(rhs);
        return rhs;
      },
      py::arg("A"), py::arg("half_bandwidth"), py::arg("rhs"));
  m.def(
      "banded_negative_curvature",
      [](const Eigen::MatrixXd& A, int half_bandwidth) {
        // The direction of negative curvature a failed LDL^T gives (exposed for tests): (v, v'Av),
        // or v = 0 and +inf when A is positive definite.
        const int n = static_cast<int>(A.rows());
        BandedLDLT band(n, half_bandwidth);
        for (int i = 0; i < n; ++i)
          for (int j = std::max(0, i - half_bandwidth); j <= i; ++j) band.at(i, j) = A(i, j);
        band.factor();
        Eigen::VectorXd v(n);
        const double curvature = band.negative_curvature(v);
        return py::make_tuple(v, curvature);
      },
      py::arg("A"), py::arg("half_bandwidth"));

  py::class_<SimParams>(m, "SimParams")
      .def(py::init<>())
      .def_readwrite("dt", &SimParams::dt)
      .def_property(
          "gravity", [](const SimParams& p) { return p.gravity; }, [](SimParams& p, const Vec3& g) { p.gravity = g; })
      .def_readwrite("tol_x", &SimParams::tol_x)
      .def_readwrite("tol_theta", &SimParams::tol_theta)
      .def_readwrite("max_newton", &SimParams::max_newton)
      .def_readwrite("max_newton_static", &SimParams::max_newton_static)
      .def_readwrite("line_search_max", &SimParams::line_search_max)
      .def_readwrite("expand_steps", &SimParams::expand_steps)
      .def_readwrite("max_step", &SimParams::max_step)
      .def_readwrite("max_halvings", &SimParams::max_halvings)
      .def_readwrite("dhat", &SimParams::dhat)
      .def_readwrite("kappa", &SimParams::kappa)
      .def_readwrite("sample_spacing", &SimParams::sample_spacing)
      .def_readwrite("min_samples", &SimParams::min_samples)
      .def_readwrite("friction", &SimParams::friction)
      .def_readwrite("friction_eps", &SimParams::friction_eps)
      .def_readwrite("friction_ys", &SimParams::friction_ys)
      .def_readwrite("spin_predictor", &SimParams::spin_predictor)
      .def_readwrite("max_command_advance", &SimParams::max_command_advance)
      .def_readwrite("max_command_rotation", &SimParams::max_command_rotation)
      .def_readwrite("max_subcommands", &SimParams::max_subcommands)
      .def("validate", [](const SimParams& p) { validate(p); });

  auto rest = points_property(&RodSpec::rest_positions);
  auto pos = points_property(&RodSpec::positions);
  py::class_<RodSpec>(m, "RodSpec")
      .def(py::init<>())
      .def_property("rest_positions", rest.first, rest.second)
      .def_property("positions", pos.first, pos.second)
      .def_readwrite("radius", &RodSpec::radius)
      .def_readwrite("EI", &RodSpec::EI)
      .def_readwrite("GJ", &RodSpec::GJ)
      .def_readwrite("EA", &RodSpec::EA)
      .def_readwrite("density", &RodSpec::density)
      .def_readwrite("mu_s", &RodSpec::mu_s)
      .def_readwrite("mu_k", &RodSpec::mu_k)
      .def_readwrite("closed", &RodSpec::closed)
      .def_readwrite("total_twist", &RodSpec::total_twist)
      .def_readwrite("straight_rest", &RodSpec::straight_rest)
      .def_readwrite("sample_spacing", &RodSpec::sample_spacing)
      .def("validate", [](const RodSpec& s) { validate(s); });

  py::class_<StepResult>(m, "StepResult")
      .def_readonly("ok", &StepResult::ok)
      .def_readonly("iterations", &StepResult::iterations)
      .def_readonly("halvings", &StepResult::halvings)
      .def_readonly("max_wall_force", &StepResult::max_wall_force)
      .def("__repr__", [](const StepResult& r) {
        char buf[160];
        std::snprintf(buf, sizeof buf, "StepResult(ok=%s, iterations=%d, halvings=%d, max_wall_force=%.6g)",
                      r.ok ? "True" : "False", r.iterations, r.halvings, r.max_wall_force);
        return std::string(buf);
      });

  py::class_<DriveState>(m, "DriveState")
      .def_readonly("s_base", &DriveState::s_base)
      .def_readonly("theta_base", &DriveState::theta_base)
      .def_readonly("inserted", &DriveState::inserted)
      .def_readonly("roller_angle", &DriveState::roller_angle);

  py::class_<GripSpec>(m, "GripSpec")
      .def(py::init<>())
      .def_property(
          "point", [](const GripSpec& g) { return g.point; }, [](GripSpec& g, const Vec3& v) { g.point = v; })
      .def_property(
          "axis", [](const GripSpec& g) { return g.axis; }, [](GripSpec& g, const Vec3& v) { g.axis = v; })
      .def_readwrite("normal_force", &GripSpec::normal_force)
      .def_readwrite("mu_s", &GripSpec::mu_s)
      .def_readwrite("mu_k", &GripSpec::mu_k)
      .def_readwrite("axial_stiffness", &GripSpec::axial_stiffness)
      .def_readwrite("torsional_stiffness", &GripSpec::torsional_stiffness)
      .def_readwrite("lateral_stiffness", &GripSpec::lateral_stiffness)
      .def_readwrite("driven", &GripSpec::driven)
      .def("validate", [](const GripSpec& g) { validate(g); });

  py::class_<GripLag>(m, "GripLag")
      .def_readonly("edge", &GripLag::edge)
      .def_readonly("t", &GripLag::t)
      .def_readonly("force", &GripLag::force)
      .def_readonly("torque", &GripLag::torque)
      .def_readonly("slipped", &GripLag::slipped)
      .def_readonly("slipped_angle", &GripLag::slipped_angle);

  py::class_<SimState>(m, "SimState")
      .def_readonly("time", &SimState::time)
      .def_readonly("steps", &SimState::steps)
      .def_readonly("drive", &SimState::drive);

  py::class_<Simulator>(m, "Simulator")
      .def(py::init<const RodSpec&, const SimParams&>(), py::arg("spec"), py::arg("params"))
      .def_property_readonly("n", [](const Simulator& s) { return s.model().n; })
      .def_property_readonly("ne", [](const Simulator& s) { return s.model().ne; })
      .def_property_readonly("ndof", [](const Simulator& s) { return s.model().ndof; })
      .def_property_readonly("mass", [](const Simulator& s) { return s.model().mass; })
      .def_property("params", &Simulator::params, &Simulator::set_params)
      .def("positions", [](const Simulator& s) { return from_points(s.positions()); })
      .def("twist", &Simulator::twist)
      .def("q", [](const Simulator& s) { return s.state().q; })
      .def("v", [](const Simulator& s) { return s.state().v; })
      .def_property_readonly("time", [](const Simulator& s) { return s.state().time; })
      .def_property_readonly("drive", [](const Simulator& s) { return s.state().drive; })
      .def("set_lumen2d",
           [](Simulator& s, const RowMatX& sdf, double spacing, double depth) {
             s.set_lumen2d(std::vector<double>(sdf.data(), sdf.data() + sdf.size()), static_cast<int>(sdf.rows()),
                           static_cast<int>(sdf.cols()), spacing, depth);
           })
      .def("set_tube_lumen", [](Simulator& s, const RowMatX& segs) { s.set_tube_lumen(to_segments(segs)); })
      .def(
          "set_catheter",
          [](Simulator& s, const RowMatX& segs, double mu_s, double mu_k) { s.set_catheter(to_segments(segs), mu_s, mu_k); },
          py::arg("segments"), py::arg("mu_s") = -1.0, py::arg("mu_k") = -1.0)
      .def("clear_lumen", &Simulator::clear_lumen)
      .def("add_plane", &Simulator::add_plane)
      .def("add_cylinder", &Simulator::add_cylinder)
      .def("clear_obstacles", &Simulator::clear_obstacles)
      .def("clamp", &Simulator::clamp, py::arg("nodes"), py::arg("twist_edges"))
      .def("release", &Simulator::release)
      .def("constrain_to_plane", &Simulator::constrain_to_plane, py::arg("axis"))
      .def("set_prescribed_positions",
           [](Simulator& s, const std::vector<int>& nodes, const RowMat3& x) { s.set_prescribed_positions(nodes, to_points(x)); })
      .def("set_prescribed_twist", &Simulator::set_prescribed_twist)
      .def("set_prescribed_velocity",
           [](Simulator& s, const std::vector<int>& nodes, const RowMat3& v) { s.set_prescribed_velocity(nodes, to_points(v)); })
      .def("set_prescribed_twist_rate", &Simulator::set_prescribed_twist_rate)
      .def("set_node_forces", [](Simulator& s, const RowMat3& f) { s.set_node_forces(to_points(f)); })
      .def("set_end_moment", &Simulator::set_end_moment)
      .def("set_drive", [](Simulator& s, const RowMat3& path, double s_base, int base_nodes) {
        s.set_drive(to_points(path), s_base, base_nodes);
      })
      .def("add_grip", &Simulator::add_grip, py::arg("grip"))
      .def("clear_grips", &Simulator::clear_grips)
      .def("set_roller_drive", &Simulator::set_roller_drive)
      .def("grips", &Simulator::grips)
      .def("grip_spec", &Simulator::grip_spec)
      .def("step", &Simulator::step, py::arg("nsteps") = 1, py::call_guard<py::gil_scoped_release>())
      .def("static_solve", &Simulator::static_solve, py::arg("load_steps") = 1, py::call_guard<py::gil_scoped_release>())
      .def("command", &Simulator::command, py::arg("advance"), py::arg("rotate"), py::arg("substeps"),
           py::arg("duration"), py::call_guard<py::gil_scoped_release>())
      .def("snapshot", [](const Simulator& s) { return s.state(); })
      .def("restore", &Simulator::restore)
      .def("elastic_energy", &Simulator::elastic_energy)
      .def("elastic_gradient", &Simulator::elastic_gradient)
      .def("elastic_hessian", &Simulator::elastic_hessian)
      .def("reactions", &Simulator::reactions)
      .def("contact_normal_forces", [](const Simulator& s) { return from_points(s.contact_normal_forces()); })
      .def("friction_forces", [](const Simulator& s) { return from_points(s.friction_forces()); })
      .def("clearance", &Simulator::clearance);
}
