// pybind11 bindings of the rodsim core (module gwtool._rodsim): thin, arrays in and out as numpy.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "solver.hpp"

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
std::vector<double> to_vec(const Eigen::VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); }

std::vector<TubeSegment> to_segments(const RowMatX& a) {
  if (a.rows() > 0 && a.cols() != 8) throw std::invalid_argument("segments: expected a (k, 8) array ax ay az bx by bz ra rb");
  std::vector<TubeSegment> s(a.rows());
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    s[i].a = Vec3(a(i, 0), a(i, 1), a(i, 2));
    s[i].b = Vec3(a(i, 3), a(i, 4), a(i, 5));
    s[i].ra = a(i, 6);
    s[i].rb = a(i, 7);
    if (!(s[i].ra > 0 && s[i].rb > 0) || !s[i].a.allFinite() || !s[i].b.allFinite())
      throw std::invalid_argument("radii_mm: tube radii must be positive and points finite");
  }
  return s;
}
}  // namespace

PYBIND11_MODULE(_rodsim, m) {
  m.doc() = "rodsim: implicit discrete-elastic-rod core (SI units)";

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

  py::class_<SimParams>(m, "SimParams")
      .def(py::init<>())
      .def_readwrite("dt", &SimParams::dt)
      .def_property(
          "gravity", [](const SimParams& p) { return p.gravity; }, [](SimParams& p, const Vec3& g) { p.gravity = g; })
      .def_readwrite("tol_x", &SimParams::tol_x)
      .def_readwrite("tol_theta", &SimParams::tol_theta)
      .def_readwrite("max_newton", &SimParams::max_newton)
      .def_readwrite("max_halvings", &SimParams::max_halvings)
      .def_readwrite("line_search_max", &SimParams::line_search_max)
      .def_readwrite("expand_steps", &SimParams::expand_steps)
      .def_readwrite("spin_predictor", &SimParams::spin_predictor)
      .def_readwrite("max_step", &SimParams::max_step)
      .def_readwrite("predictor", &SimParams::predictor)
      .def_readwrite("dhat", &SimParams::dhat)
      .def_readwrite("kappa", &SimParams::kappa)
      .def_readwrite("penalty", &SimParams::penalty)
      .def_readwrite("max_penetration", &SimParams::max_penetration)
      .def_readwrite("friction_eps", &SimParams::friction_eps)
      .def_readwrite("friction_ys", &SimParams::friction_ys)
      .def_readwrite("friction", &SimParams::friction)
      .def_readwrite("sample_spacing", &SimParams::sample_spacing)
      .def_readwrite("min_samples", &SimParams::min_samples);

  py::class_<CommandResult>(m, "StepResult")
      .def_readonly("ok", &CommandResult::ok)
      .def_readonly("iterations", &CommandResult::iterations)
      .def_readonly("halvings", &CommandResult::halvings)
      .def_readonly("max_wall_force", &CommandResult::max_wall_force);

  py::class_<SimState>(m, "SimState")
      .def_readonly("time", &SimState::time)
      .def_readonly("steps", &SimState::steps);

  py::class_<Simulator>(m, "Simulator")
      .def(py::init([](const RowMat3& rest, const RowMat3& pos, const Eigen::VectorXd& radius, const Eigen::VectorXd& EI,
                       const Eigen::VectorXd& GJ, const Eigen::VectorXd& EA, const Eigen::VectorXd& density,
                       const Eigen::VectorXd& mu_s, const Eigen::VectorXd& mu_k, bool closed, double total_twist,
                       bool straight_rest, const SimParams& params) {
             RodSpec s;
             s.rest_positions = to_points(rest);
             s.positions = to_points(pos);
             s.radius = to_vec(radius);
             s.EI = to_vec(EI);
             s.GJ = to_vec(GJ);
             s.EA = to_vec(EA);
             s.density = to_vec(density);
             s.mu_s = to_vec(mu_s);
             s.mu_k = to_vec(mu_k);
             s.closed = closed;
             s.total_twist = total_twist;
             s.straight_rest = straight_rest;
             return new Simulator(s, params);
           }),
           py::arg("rest_positions"), py::arg("positions"), py::arg("radius"), py::arg("EI"), py::arg("GJ"),
           py::arg("EA"), py::arg("density"), py::arg("mu_s"), py::arg("mu_k"), py::arg("closed"),
           py::arg("total_twist"), py::arg("straight_rest"), py::arg("params"))
      .def_property_readonly("n", [](const Simulator& s) { return s.model().n; })
      .def_property_readonly("ne", [](const Simulator& s) { return s.model().ne; })
      .def_property_readonly("ndof", [](const Simulator& s) { return s.model().ndof; })
      .def_property_readonly("mass", [](const Simulator& s) { return s.model().mass; })
      .def_property_readonly("rest_lengths", [](const Simulator& s) { return s.model().rest_len; })
      .def_property("params", [](Simulator& s) { return s.params(); },
                    [](Simulator& s, const SimParams& p) {
                      const double sp = s.params().sample_spacing;
                      const int ms = s.params().min_samples;
                      s.params() = p;
                      s.params().sample_spacing = sp;  // samples are fixed at construction
                      s.params().min_samples = ms;
                    })
      .def("positions", [](const Simulator& s) { return from_points(s.positions()); })
      .def("twist", [](const Simulator& s) { return s.twist(); })
      .def("q", [](const Simulator& s) { return s.state().q; })
      .def("v", [](const Simulator& s) { return s.state().v; })
      .def_property_readonly("time", [](const Simulator& s) { return s.state().time; })
      .def("set_lumen2d",
           [](Simulator& s, const RowMatX& values, double spacing, double depth) {
             if (values.size() == 0) throw std::invalid_argument("mask: empty distance field");
             if (!(spacing > 0) || !(depth > 0)) throw std::invalid_argument("mm_per_px, depth_mm: must be positive");
             std::vector<double> v(values.data(), values.data() + values.size());
             s.environment().set_lumen2d(Sdf2d(std::move(v), values.rows(), values.cols(), spacing), depth);
             s.environment_changed();
           })
      .def("set_tube_lumen",
           [](Simulator& s, const RowMatX& segs) {
             s.environment().set_tube_lumen(TubeSet(to_segments(segs)));
             s.environment_changed();
           })
      .def("set_catheter",
           [](Simulator& s, const RowMatX& segs) {
             s.environment().set_catheter(TubeSet(to_segments(segs)));
             s.environment_changed();
           })
      .def("clear_lumen", [](Simulator& s) {
        s.environment().clear_lumen();
        s.environment_changed();
      })
      .def("add_plane",
           [](Simulator& s, const Vec3& point, const Vec3& normal, double mu_s, double mu_k) {
             if (!(normal.norm() > 0)) throw std::invalid_argument("normal: must be non-zero");
             s.environment().add_plane(Plane{point, normal.normalized(), mu_s, mu_k});
             s.environment_changed();
           })
      .def("add_cylinder",
           [](Simulator& s, const Vec3& point, const Vec3& axis, double radius, double mu_s, double mu_k) {
             if (!(axis.norm() > 0) || !(radius > 0)) throw std::invalid_argument("cylinder: axis non-zero, radius_mm positive");
             s.environment().add_cylinder(Cylinder{point, axis.normalized(), radius, mu_s, mu_k});
             s.environment_changed();
           })
      .def("clear_obstacles", [](Simulator& s) {
        s.environment().clear_obstacles();
        s.environment_changed();
      })
      .def("clamp", &Simulator::clamp, py::arg("nodes"), py::arg("twist_edges"))
      .def("release_all", &Simulator::release_all)
      .def("fix_coordinate", &Simulator::fix_coordinate)
      .def("set_prescribed_positions",
           [](Simulator& s, const std::vector<int>& nodes, const RowMat3& x) { s.set_prescribed_positions(nodes, to_points(x)); })
      .def("set_prescribed_twist", &Simulator::set_prescribed_twist)
      .def("set_prescribed_velocity",
           [](Simulator& s, const std::vector<int>& nodes, const RowMat3& v) { s.set_prescribed_velocity(nodes, to_points(v)); })
      .def("set_prescribed_twist_rate", &Simulator::set_prescribed_twist_rate)
      .def("set_node_forces", [](Simulator& s, const RowMat3& f) { s.set_node_forces(to_points(f)); })
      .def("set_end_moment", &Simulator::set_end_moment)
      .def("set_drive",
           [](Simulator& s, const RowMat3& path, double s_base, int base_nodes) {
             s.set_drive(to_points(path), s_base, base_nodes);
           })
      .def("step", &Simulator::step, py::arg("nsteps") = 1, py::call_guard<py::gil_scoped_release>())
      .def("static_solve", &Simulator::static_solve, py::arg("load_steps") = 1, py::arg("max_iterations") = 0,
           py::call_guard<py::gil_scoped_release>())
      .def("command", &Simulator::command, py::arg("advance"), py::arg("rotate"), py::arg("substeps"),
           py::arg("duration"), py::call_guard<py::gil_scoped_release>())
      .def("snapshot", [](const Simulator& s) { return s.state(); })
      .def("restore", &Simulator::restore)
      .def("total_energy", [](Simulator& s, const Eigen::VectorXd& q) { return s.total_energy(q, nullptr, nullptr); })
      .def("total_gradient", [](Simulator& s, const Eigen::VectorXd& q) {
        Eigen::VectorXd g;
        s.total_energy(q, &g, nullptr);
        return g;
      })
      .def("total_hessian", [](Simulator& s, const Eigen::VectorXd& q) {
        Eigen::MatrixXd H;
        s.total_energy(q, nullptr, &H);
        return H;
      })
      .def("elastic_energy", &Simulator::elastic_energy)
      .def("elastic_gradient", &Simulator::elastic_gradient)
      .def("elastic_hessian", &Simulator::elastic_hessian)
      .def("last_gradient", [](const Simulator& s) { return s.last_gradient(); })
      .def("prescribed_mask", [](const Simulator& s) {
        std::vector<bool> m(s.prescribed_mask().begin(), s.prescribed_mask().end());
        return m;
      })
      .def("contact_forces", [](const Simulator& s) { return from_points(s.contact_forces()); })
      .def("friction_forces", [](const Simulator& s) { return from_points(s.friction_forces()); })
      .def("clearance", &Simulator::infeasible_margin)
      .def("drive_state", [](const Simulator& s) {
        const DriveState& d = s.state().drive;
        return py::make_tuple(d.s_base, d.theta_base, d.inserted, d.rotated);
      });
}
