"""General rod simulator: the thin unit-converting layer over the C++ core `gwtool._rodsim`.

The core is SI inside and declares every setting, default and check once (cpp/rodsim/params.hpp,
rod.hpp); this layer speaks millimetres for lengths and positions (and degrees for the drive's
rotations), SI for everything else (N, N m, N m^2, kg/m^3, s, rad), and converts. Bad values
raise the core's ValueError naming the field. No Python loop runs over nodes or time steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from gwtool import _rodsim

MM = 1e-3  # metres per millimetre
PER_MM = 1e3  # millimetres per metre (outputs: x * PER_MM, as exact as the inputs' x * MM)
DEG = math.pi / 180.0  # radians per degree (np.deg2rad)

StepResult = _rodsim.StepResult  # ok, iterations, halvings, max_wall_force [N] (cpp/rodsim/params.hpp)


def _points(name: str, value: Any) -> np.ndarray:
    """(k, 3) float array of points, or ValueError naming the field."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name}: expected a (k, 3) array, got shape {arr.shape}")
    return arr


def _per_edge(name: str, value: Any, n_edges: int) -> np.ndarray:
    """One value per edge: a scalar is broadcast; the core checks the count and the values."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        return np.full(n_edges, float(arr))
    if arr.ndim != 1:
        raise ValueError(f"{name}: expected one value per edge ({n_edges}), got shape {arr.shape}")
    return arr


@dataclass
class RodDescription:
    """Discretised rod: rest shape (node 0 proximal) and per-edge materials (checked by the core).

    EI, GJ [N m^2], EA [N], density [kg/m^3]; mu_s >= mu_k friction coefficients per edge; scalars
    broadcast over the edges. `closed` joins the last node to the first; `total_twist` [rad] is
    then added at the closing vertex (Michell's ring); `straight_rest` makes the rest curvature
    zero (naturally straight) whatever shape the rest positions trace.
    """

    rest_positions_mm: np.ndarray
    radius_mm: Any
    EI: Any
    GJ: Any
    EA: Any
    density: Any = 6450.0
    mu_s: Any = 0.0
    mu_k: Any = 0.0
    positions_mm: np.ndarray | None = None
    closed: bool = False
    total_twist: float = 0.0
    straight_rest: bool = False
    sample_spacing_mm: Any = None  # per edge: contact samples at most this far apart (None: SimParams')

    def __post_init__(self) -> None:
        self.rest_positions_mm = _points("rest_positions_mm", self.rest_positions_mm)
        ne = self.n_edges
        for name in ("radius_mm", "EI", "GJ", "EA", "density", "mu_s", "mu_k"):
            setattr(self, name, _per_edge(name, getattr(self, name), ne))
        if self.positions_mm is not None:
            self.positions_mm = _points("positions_mm", self.positions_mm)
        if self.sample_spacing_mm is not None:
            self.sample_spacing_mm = _per_edge("sample_spacing_mm", self.sample_spacing_mm, ne)
        self.to_core().validate()

    @property
    def n_nodes(self) -> int:
        return int(self.rest_positions_mm.shape[0])

    @property
    def n_edges(self) -> int:
        return self.n_nodes if self.closed else max(self.n_nodes - 1, 0)

    def to_core(self) -> Any:
        """The core's RodSpec (SI)."""
        spec = _rodsim.RodSpec()
        spec.rest_positions = self.rest_positions_mm * MM
        if self.positions_mm is not None:
            spec.positions = self.positions_mm * MM
        spec.radius = self.radius_mm * MM
        spec.EI, spec.GJ, spec.EA, spec.density = self.EI, self.GJ, self.EA, self.density
        spec.mu_s, spec.mu_k = self.mu_s, self.mu_k
        spec.closed = bool(self.closed)
        spec.total_twist = float(self.total_twist)
        spec.straight_rest = bool(self.straight_rest)
        if self.sample_spacing_mm is not None:
            spec.sample_spacing = self.sample_spacing_mm * MM
        return spec

    @classmethod
    def from_material(
        cls,
        rest_positions_mm: np.ndarray,
        radius_mm: Any,
        youngs_modulus: Any,
        poisson: float = 0.33,
        density: Any = 6450.0,
        mu_s: Any = 0.0,
        mu_k: Any = 0.0,
        **kwargs: Any,
    ) -> "RodDescription":
        """Solid round wire: EI = E pi r^4 / 4, GJ = G pi r^4 / 2 with G = E / (2 (1 + nu)), EA = E pi r^2."""
        r = np.asarray(radius_mm, dtype=np.float64) * MM
        E = np.asarray(youngs_modulus, dtype=np.float64)
        G = E / (2.0 * (1.0 + poisson))
        return cls(
            rest_positions_mm=rest_positions_mm,
            radius_mm=radius_mm,
            EI=E * np.pi * r**4 / 4.0,
            GJ=G * np.pi * r**4 / 2.0,
            EA=E * np.pi * r**2,
            density=density,
            mu_s=mu_s,
            mu_k=mu_k,
            **kwargs,
        )


class SimParams:
    """Integrator, contact, friction and drive settings: the core's SimParams, whose fields,
    defaults, units and checks are declared once in cpp/rodsim/params.hpp. Here lengths carry
    `_mm` (tol_x_mm, max_step_mm, dhat_mm, friction_eps_mm, friction_ys_mm, sample_spacing_mm,
    max_command_advance_mm) and the drive's rotation limit `_deg` (max_command_rotation_deg);
    every other field has the core's name and unit. SimParams(tol_x_mm=1e-4, max_newton=40)."""

    FIELDS: tuple[str, ...] = ()  # names here, in the core's order (set below)
    _TO_CORE: dict[str, tuple[str, float]] = {}  # name here -> (core field, core units per unit here)

    def __init__(self, **values: Any) -> None:
        object.__setattr__(self, "core", _rodsim.SimParams())
        for name, value in values.items():
            setattr(self, name, value)

    def __getattr__(self, name: str) -> Any:
        if name not in SimParams._TO_CORE:
            raise AttributeError(f"SimParams has no field {name!r}")
        key, scale = SimParams._TO_CORE[name]
        value = getattr(self.core, key)
        if key == "gravity":
            return tuple(float(g) for g in value)
        return value / scale if scale != 1.0 else value

    def __setattr__(self, name: str, value: Any) -> None:
        if name not in SimParams._TO_CORE:
            raise TypeError(f"SimParams: unknown field {name!r} (fields: {', '.join(SimParams.FIELDS)})")
        key, scale = SimParams._TO_CORE[name]
        if key == "gravity":
            g = np.asarray(value, dtype=np.float64)
            if g.shape != (3,):
                raise ValueError(f"gravity: expected three components [m/s^2], got shape {g.shape}")
            value = g
        elif scale != 1.0:
            value = float(value) * scale
        setattr(self.core, key, value)

    def as_dict(self) -> dict[str, Any]:
        return {name: getattr(self, name) for name in SimParams.FIELDS}

    def replace(self, **values: Any) -> "SimParams":
        """A copy with some fields changed."""
        return SimParams(**(self.as_dict() | values))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, SimParams) and self.as_dict() == other.as_dict()

    def __repr__(self) -> str:
        return "SimParams(" + ", ".join(f"{k}={v!r}" for k, v in self.as_dict().items()) + ")"

    def __reduce__(self) -> tuple:
        return (_params_from_dict, (self.as_dict(),))


def _field_table() -> dict[str, tuple[str, float]]:
    converted = {  # core field -> (name here, core units per unit here)
        "tol_x": ("tol_x_mm", MM),
        "max_step": ("max_step_mm", MM),
        "dhat": ("dhat_mm", MM),
        "sample_spacing": ("sample_spacing_mm", MM),
        "friction_eps": ("friction_eps_mm", MM),
        "friction_ys": ("friction_ys_mm", MM),
        "max_command_advance": ("max_command_advance_mm", MM),
        "max_command_rotation": ("max_command_rotation_deg", DEG),
    }
    core_fields = [k for k, v in vars(_rodsim.SimParams).items() if isinstance(v, property)]
    return {converted.get(k, (k, 1.0))[0]: (k, converted.get(k, (k, 1.0))[1]) for k in core_fields}


SimParams._TO_CORE = _field_table()
SimParams.FIELDS = tuple(SimParams._TO_CORE)


def _params_from_dict(values: dict[str, Any]) -> SimParams:
    return SimParams(**values)


@dataclass
class Snapshot:
    """Opaque copy of the whole simulator state (positions, velocities, frames, friction lag, drive)."""

    core: Any
    extra: dict = field(default_factory=dict)


class Simulator:
    """Implicit (backward Euler) discrete elastic rod with contact and friction (cpp/rodsim/simulator.hpp)."""

    def __init__(self, desc: RodDescription, params: SimParams | None = None) -> None:
        self.description = desc
        self.params = params or SimParams()
        self._core = _rodsim.Simulator(desc.to_core(), self.params.core)
        self.sim_error = False
        self.last_result: StepResult | None = None

    # ----- set-up -----------------------------------------------------------
    @property
    def core(self) -> Any:
        """The C++ simulator (SI units)."""
        return self._core

    @property
    def n_nodes(self) -> int:
        return int(self._core.n)

    @property
    def n_edges(self) -> int:
        return int(self._core.ne)

    @property
    def ndof(self) -> int:
        return int(self._core.ndof)

    def update_params(self, params: SimParams) -> None:
        """Change the settings (contact sampling stays as constructed)."""
        self._core.params = params.core
        self.params = params

    def clamp(self, nodes: Sequence[int], twist_edges: Sequence[int] = ()) -> None:
        """Prescribe node positions and edge twists at their current values (move them with set_prescribed_*)."""
        self._core.clamp([int(i) for i in nodes], [int(j) for j in twist_edges])

    def constrain_to_plane(self, axis: int = 2) -> None:
        """Hold coordinate `axis` of every node at its current value (a planar problem: a dead end
        moment on a free 3D rod buckles out of plane once the tip turns past ~130 degrees)."""
        self._core.constrain_to_plane(int(axis))

    def release(self) -> None:
        """Drop every constraint, the drive's included."""
        self._core.release()

    def set_prescribed_positions(self, nodes: Sequence[int], positions_mm: np.ndarray) -> None:
        """Targets reached at the end of the next step (linear ramp over that step)."""
        self._core.set_prescribed_positions([int(i) for i in nodes], _points("positions_mm", positions_mm) * MM)

    def set_prescribed_velocity(self, nodes: Sequence[int], velocities_mm_s: np.ndarray) -> None:
        self._core.set_prescribed_velocity([int(i) for i in nodes], _points("velocities_mm_s", velocities_mm_s) * MM)

    def set_prescribed_twist(self, edges: Sequence[int], theta: Sequence[float]) -> None:
        self._core.set_prescribed_twist([int(j) for j in edges], [float(t) for t in theta])

    def set_prescribed_twist_rate(self, edges: Sequence[int], rate: Sequence[float]) -> None:
        self._core.set_prescribed_twist_rate([int(j) for j in edges], [float(w) for w in rate])

    def set_node_forces(self, forces_n: np.ndarray) -> None:
        """Dead loads [N] per node, shape (n, 3)."""
        self._core.set_node_forces(_points("forces", forces_n))

    def set_end_moment(self, moment_nm: float, axis: Sequence[float] = (0.0, 0.0, 1.0)) -> None:
        """Dead moment [N m] about `axis` on the last edge (planar: U = -M phi, phi the edge's angle about axis)."""
        self._core.set_end_moment(float(moment_nm), np.asarray(axis, dtype=np.float64))

    def add_plane(self, point_mm: Sequence[float], normal: Sequence[float], mu_s: float | None = None, mu_k: float | None = None) -> None:
        """Rigid plane; the rod stays on the side `normal` points to. mu None: the rod's own coefficients."""
        self._core.add_plane(np.asarray(point_mm, float) * MM, np.asarray(normal, float), _mu(mu_s), _mu(mu_k))

    def add_cylinder(self, point_mm: Sequence[float], axis: Sequence[float], radius_mm: float, mu_s: float | None = None, mu_k: float | None = None) -> None:
        """Rigid solid cylinder (infinite) the rod wraps around."""
        self._core.add_cylinder(np.asarray(point_mm, float) * MM, np.asarray(axis, float), float(radius_mm) * MM, _mu(mu_s), _mu(mu_k))

    def clear_obstacles(self) -> None:
        self._core.clear_obstacles()

    def set_lumen(self, lumen: Any, catheter: Any = None) -> None:
        """Confine the rod to a Lumen2D or TubeTree (or None), united with the catheter interior."""
        from .lumen import Lumen2D, TubeTree

        self._core.clear_lumen()
        if isinstance(lumen, Lumen2D):
            self._core.set_lumen2d(lumen.core_sdf_mm * MM, lumen.core_spacing_mm * MM, lumen.depth_mm * MM)
        elif isinstance(lumen, TubeTree):
            self._core.set_tube_lumen(lumen.segments_si())
        elif lumen is not None:
            raise ValueError(f"lumen: expected Lumen2D or TubeTree, got {type(lumen).__name__}")
        if catheter is not None:
            self.set_catheter_tubes(catheter.segments_si(), catheter.mu_s, catheter.mu_k)

    def set_catheter_tubes(self, segments_si: np.ndarray, mu_s: float | None = None, mu_k: float | None = None) -> None:
        """The catheter surface as (m, 8) tube segments [m] (ax ay az bx by bz ra rb), united with the
        lumen; mu None: the rod's own coefficients against its wall."""
        self._core.set_catheter(np.ascontiguousarray(segments_si, dtype=np.float64), _mu(mu_s), _mu(mu_k))

    def add_grip(self, point_mm: Sequence[float], axis: Sequence[float], normal_force_n: float, mu_s: float, mu_k: float,
                 axial_stiffness_n_per_m: float, torsional_stiffness_nm_per_rad: float,
                 lateral_stiffness_n_per_m: float = 1e4, driven: bool = False) -> int:
        """A friction grip at a station of a straight drive line (terms/grips.hpp): the roller pair
        (driven: moves with the robot's commands) or a hemostasis valve. Returns its index."""
        g = _rodsim.GripSpec()
        g.point = np.asarray(point_mm, float) * MM
        g.axis = np.asarray(axis, float)
        g.normal_force, g.mu_s, g.mu_k = float(normal_force_n), float(mu_s), float(mu_k)
        g.axial_stiffness = float(axial_stiffness_n_per_m)
        g.torsional_stiffness = float(torsional_stiffness_nm_per_rad)
        g.lateral_stiffness = float(lateral_stiffness_n_per_m)
        g.driven = bool(driven)
        return int(self._core.add_grip(g))

    def set_roller_drive(self) -> None:
        """Robot commands move the driven grip's surface (the wire is otherwise free)."""
        self._core.set_roller_drive()

    @property
    def grips(self) -> list[dict[str, float]]:
        """Per grip after the last committed step: axial force [N] and torque [N m] it exerts on the
        wire, and the wire's total slip through it [mm] and [rad]."""
        return [{"force_n": g.force, "torque_nm": g.torque, "slipped_mm": g.slipped * PER_MM,
                 "slipped_rad": g.slipped_angle, "holding": g.edge >= 0} for g in self._core.grips()]

    def set_drive(self, path_mm: np.ndarray, s_base_mm: float, base_nodes: int) -> None:
        """Robot drive: nodes 0..base_nodes-1 and edge 0's twist follow the path, node 0 at arc length s_base_mm."""
        self._core.set_drive(_points("catheter path", path_mm) * MM, float(s_base_mm) * MM, int(base_nodes))

    # ----- stepping -----------------------------------------------------------
    def _done(self, res: StepResult) -> StepResult:
        self.last_result = res
        self.sim_error = not res.ok
        return res

    def step(self, n: int = 1) -> StepResult:
        """Advance n time steps of params.dt (stops early and rolls back on a failed step)."""
        return self._done(self._core.step(int(n)))

    def static_solve(self, load_steps: int = 1) -> StepResult:
        """Minimise the potential energy (no inertia) from the current state to the prescribed targets,
        ramping loads and prescribed motion over load_steps (a failed solve halves the ramp)."""
        return self._done(self._core.static_solve(int(load_steps)))

    def command(self, advance_mm: float, rotate_deg: float, substeps: int, duration_s: float) -> StepResult:
        """One robot command at the drive, ramped over `substeps` steps spanning duration_s (drive.hpp:
        a command beyond the drive's step limits runs as equal sub-commands; all or nothing)."""
        return self._done(self._core.command(float(advance_mm) * MM, float(np.deg2rad(rotate_deg)), int(substeps), float(duration_s)))

    def relax(self, tol_mm_s: float = 1e-3, max_steps: int = 100000, chunk: int = 50) -> int:
        """Step dynamically until every node is slower than tol_mm_s; returns the steps taken."""
        taken = 0
        while taken < max_steps:
            k = min(chunk, max_steps - taken)
            res = self.step(k)
            taken += k
            if not res.ok:
                break
            if np.abs(self.velocities_mm_s).max() < tol_mm_s:
                break
        return taken

    # ----- state ----------------------------------------------------------------
    @property
    def positions(self) -> np.ndarray:
        """(n, 3) node positions [mm], node 0 proximal."""
        return self._core.positions() * PER_MM

    @property
    def twist(self) -> np.ndarray:
        """(n_edges,) material angle of each edge against its reference frame [rad]."""
        return np.asarray(self._core.twist())

    @property
    def velocities_mm_s(self) -> np.ndarray:
        """(n, 3) node velocities [mm/s] over the last step."""
        return _node_part(self._core.v(), self.n_nodes) * PER_MM

    @property
    def time(self) -> float:
        return float(self._core.time)

    @property
    def q(self) -> np.ndarray:
        """Dof vector (SI): x0, theta0, x1, theta1, ... ."""
        return self._core.q()

    @property
    def mass(self) -> np.ndarray:
        return self._core.mass

    @property
    def inserted_mm(self) -> float:
        """Total advance the drive applied [mm]."""
        return float(self._core.drive.inserted) * PER_MM

    @property
    def roller_deg(self) -> float:
        """Total rotation the drive applied [deg]."""
        return float(np.rad2deg(self._core.drive.roller_angle))

    def elastic_energy(self, q: np.ndarray | None = None) -> float:
        return float(self._core.elastic_energy(self.q if q is None else np.asarray(q, float)))

    def elastic_gradient(self, q: np.ndarray | None = None) -> np.ndarray:
        """Gradient of the elastic energy over the dofs (N and N m) at q (default: the current state)."""
        return self._core.elastic_gradient(self.q if q is None else np.asarray(q, float))

    def elastic_hessian(self, q: np.ndarray | None = None) -> np.ndarray:
        return self._core.elastic_hessian(self.q if q is None else np.asarray(q, float))

    def reaction_forces(self) -> np.ndarray:
        """(n, 3) force [N] the prescribed constraints exert on the rod after the last step (0 elsewhere)."""
        return _node_part(self._core.reactions(), self.n_nodes)

    def reaction_torques(self) -> np.ndarray:
        """(n_edges,) torque [N m] about the tangent the prescribed twists exert (0 elsewhere)."""
        return self._core.reactions()[3::4][: self.n_edges].copy()

    @property
    def contact_normal_forces(self) -> np.ndarray:
        """(n, 3) wall normal force [N] on each node after the last step."""
        return self._core.contact_normal_forces()

    @property
    def friction_forces(self) -> np.ndarray:
        """(n, 3) friction force [N] on each node during the last step."""
        return self._core.friction_forces()

    @property
    def clearance_mm(self) -> float:
        """Smallest gap between the wire surface and any wall over all contact samples [mm] (< 0: outside)."""
        return float(self._core.clearance()) * PER_MM

    def snapshot(self) -> Snapshot:
        return Snapshot(self._core.snapshot(), {"sim_error": self.sim_error})

    def restore(self, snap: Snapshot) -> None:
        self._core.restore(snap.core)
        self.sim_error = bool(snap.extra.get("sim_error", False))


def _mu(v: float | None) -> float:
    """A surface's friction coefficient; None (the core's -1): the rod's own."""
    if v is None:
        return -1.0
    if not (np.isfinite(v) and v >= 0):
        raise ValueError(f"mu: friction coefficient must be non-negative, got {v}")
    return float(v)


def _node_part(vec: np.ndarray, n: int) -> np.ndarray:
    """(n, 3) position components of a dof vector."""
    full = np.zeros(4 * n)
    full[: vec.shape[0]] = vec
    return full.reshape(n, 4)[:, :3].copy()
