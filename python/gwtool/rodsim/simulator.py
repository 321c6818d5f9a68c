"""General rod simulator: a thin typed wrapper over the C++ core `gwtool._rodsim`.

The Python side speaks millimetres for lengths and positions (SI for everything else: N, N m,
N m^2, kg/m^3, s, rad); the core is SI inside. No Python loop runs over nodes or time steps.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from gwtool import _rodsim

MM = 1e-3  # metres per millimetre


def _per_edge(name: str, value: Any, n_edges: int, positive: bool) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(n_edges, float(arr))
    if arr.shape != (n_edges,):
        raise ValueError(f"{name}: expected shape ({n_edges},) (one value per edge), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: must be finite")
    if positive and np.any(arr <= 0):
        raise ValueError(f"{name}: must be positive (got min {arr.min():g})")
    if not positive and np.any(arr < 0):
        raise ValueError(f"{name}: must be non-negative (got min {arr.min():g})")
    return arr


@dataclass
class RodDescription:
    """Discretised rod: rest shape (node 0 proximal) and per-edge materials.

    EI, GJ [N m^2], EA [N], density [kg/m^3]; mu_s >= mu_k friction coefficients per edge.
    `closed` joins the last node to the first; `total_twist` [rad] is then added at the closing
    vertex (Michell's ring); `straight_rest` makes the rest curvature zero (naturally straight)
    whatever shape the rest positions trace.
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

    def __post_init__(self) -> None:
        rest = np.asarray(self.rest_positions_mm, dtype=np.float64)
        if rest.ndim != 2 or rest.shape[1] != 3:
            raise ValueError(f"rest_positions_mm: expected an (n, 3) array, got shape {rest.shape}")
        n = rest.shape[0]
        if n < (3 if self.closed else 2):
            raise ValueError(f"rest_positions_mm: need at least {3 if self.closed else 2} nodes, got {n}")
        if not np.all(np.isfinite(rest)):
            raise ValueError("rest_positions_mm: must be finite")
        self.rest_positions_mm = rest
        ne = self.n_edges
        self.radius_mm = _per_edge("radius_mm", self.radius_mm, ne, True)
        self.EI = _per_edge("EI", self.EI, ne, True)
        self.GJ = _per_edge("GJ", self.GJ, ne, True)
        self.EA = _per_edge("EA", self.EA, ne, True)
        self.density = _per_edge("density", self.density, ne, True)
        self.mu_s = _per_edge("mu_s", self.mu_s, ne, False)
        self.mu_k = _per_edge("mu_k", self.mu_k, ne, False)
        if np.any(self.mu_k > self.mu_s):
            raise ValueError("mu_k: kinetic friction must not exceed static friction mu_s")
        if self.positions_mm is not None:
            pos = np.asarray(self.positions_mm, dtype=np.float64)
            if pos.shape != rest.shape:
                raise ValueError(f"positions_mm: expected shape {rest.shape}, got {pos.shape}")
            if not np.all(np.isfinite(pos)):
                raise ValueError("positions_mm: must be finite")
            self.positions_mm = pos

    @property
    def n_nodes(self) -> int:
        return int(self.rest_positions_mm.shape[0])

    @property
    def n_edges(self) -> int:
        return self.n_nodes if self.closed else self.n_nodes - 1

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


@dataclass
class SimParams:
    """Integrator, contact and friction settings (defaults tuned for the guidewire)."""

    dt: float = 1e-3  # time step of Simulator.step [s]
    gravity: Sequence[float] = (0.0, 0.0, 0.0)  # [m/s^2]
    tol_x_mm: float = 1e-5  # Newton stops when every position update is below this
    tol_theta: float = 1e-6  # ... and every twist update below this [rad]
    max_newton: int = 100  # a slow but steady solve (a snap-through, a tip rolling along a wall) needs up to ~60
    max_halvings: int = 4  # a failed solve is retried with the step halved, up to this often
    max_step_mm: float = 1.0  # cap on any node's position update per Newton iteration
    expand_steps: int = 4  # a full Newton step along which the energy still falls steeply is doubled up to this often (0: never)
    predictor: bool = False  # start drive commands from the wire slid along itself (measured slower)
    spin_predictor: bool = True  # start rotation commands from the wire spun rigidly about itself (free tip: 16 -> 2 iterations)
    dhat_mm: float = 0.1  # contact barrier acts within this gap
    kappa: float = 100.0  # barrier stiffness [N/m]
    penalty: float = 0.0  # > 0: quadratic penalty [N/m] instead of the barrier
    max_penetration_mm: float = 0.2  # penalty only: deeper states are rejected by the line search
    friction: bool = True
    friction_eps_mm: float = 1e-3  # slip below which friction sticks (per step)
    friction_ys_mm: float = 1e-2  # slip over which mu falls from mu_s to mu_k
    sample_spacing_mm: float = 0.6  # contact samples along each edge at most this far apart
    min_samples: int = 2  # contact samples per edge at least

    def to_core(self) -> Any:
        p = _rodsim.SimParams()
        g = np.asarray(self.gravity, dtype=np.float64)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError("gravity: expected three finite components [m/s^2]")
        for name in ("dt", "max_step_mm", "tol_x_mm", "tol_theta", "dhat_mm", "kappa", "friction_eps_mm", "friction_ys_mm", "sample_spacing_mm"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be positive, got {v}")
        p.dt = float(self.dt)
        p.gravity = g
        p.tol_x = self.tol_x_mm * MM
        p.tol_theta = float(self.tol_theta)
        p.max_newton = int(self.max_newton)
        p.max_halvings = int(self.max_halvings)
        p.expand_steps = int(self.expand_steps)
        p.max_step = self.max_step_mm * MM
        p.predictor = bool(self.predictor)
        p.spin_predictor = bool(self.spin_predictor)
        p.dhat = self.dhat_mm * MM
        p.kappa = float(self.kappa)
        p.penalty = float(self.penalty)
        p.max_penetration = self.max_penetration_mm * MM
        p.friction = bool(self.friction)
        p.friction_eps = self.friction_eps_mm * MM
        p.friction_ys = self.friction_ys_mm * MM
        p.sample_spacing = self.sample_spacing_mm * MM
        p.min_samples = int(self.min_samples)
        return p


@dataclass
class StepResult:
    """Outcome of a step, a static solve or a robot command."""

    ok: bool  # False: the solve failed at the smallest step and the state was rolled back
    iterations: int  # Newton iterations, all sub-steps together
    halvings: int  # how often a step was halved
    max_wall_force: float  # N, largest per-node contact + friction force seen

    @classmethod
    def from_core(cls, r: Any) -> "StepResult":
        return cls(bool(r.ok), int(r.iterations), int(r.halvings), float(r.max_wall_force))


@dataclass
class Snapshot:
    """Opaque copy of the whole simulator state (positions, velocities, frames, friction lag, drive)."""

    core: Any
    extra: dict = field(default_factory=dict)


class Simulator:
    """Implicit (backward Euler) discrete elastic rod with contact and friction."""

    def __init__(self, desc: RodDescription, params: SimParams | None = None) -> None:
        self.description = desc
        self.params = params or SimParams()
        pos = desc.positions_mm if desc.positions_mm is not None else desc.rest_positions_mm
        self._core = _rodsim.Simulator(
            desc.rest_positions_mm * MM,
            pos * MM,
            desc.radius_mm * MM,
            desc.EI,
            desc.GJ,
            desc.EA,
            desc.density,
            desc.mu_s,
            desc.mu_k,
            bool(desc.closed),
            float(desc.total_twist),
            bool(desc.straight_rest),
            self.params.to_core(),
        )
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
        """Change integrator/contact settings (contact sampling stays as built)."""
        self.params = params
        self._core.params = params.to_core()

    def clamp(self, nodes: Sequence[int], twist_edges: Sequence[int] = ()) -> None:
        """Prescribe node positions and edge twists at their current values (move them with set_prescribed_*)."""
        self._core.clamp([int(i) for i in nodes], [int(j) for j in twist_edges])

    def constrain_to_plane(self, axis: int = 2) -> None:
        """Hold coordinate `axis` of every node at its current value (a planar problem: a dead end
        moment on a free 3D rod buckles out of plane once the tip turns past ~130 degrees)."""
        self._core.fix_coordinate(int(axis))

    def release(self) -> None:
        self._core.release_all()

    def set_prescribed_positions(self, nodes: Sequence[int], positions_mm: np.ndarray) -> None:
        """Targets reached at the end of the next step (linear ramp over that step)."""
        self._core.set_prescribed_positions([int(i) for i in nodes], np.asarray(positions_mm, float).reshape(-1, 3) * MM)

    def set_prescribed_velocity(self, nodes: Sequence[int], velocities_mm_s: np.ndarray) -> None:
        self._core.set_prescribed_velocity([int(i) for i in nodes], np.asarray(velocities_mm_s, float).reshape(-1, 3) * MM)

    def set_prescribed_twist(self, edges: Sequence[int], theta: Sequence[float]) -> None:
        self._core.set_prescribed_twist([int(j) for j in edges], [float(t) for t in theta])

    def set_prescribed_twist_rate(self, edges: Sequence[int], rate: Sequence[float]) -> None:
        self._core.set_prescribed_twist_rate([int(j) for j in edges], [float(w) for w in rate])

    def set_node_forces(self, forces_n: np.ndarray) -> None:
        """Dead loads [N] per node, shape (n, 3)."""
        f = np.asarray(forces_n, dtype=np.float64)
        if f.shape != (self.n_nodes, 3):
            raise ValueError(f"forces: expected shape ({self.n_nodes}, 3), got {f.shape}")
        self._core.set_node_forces(f)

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
            self._core.set_catheter(catheter.segments_si())

    # ----- stepping -----------------------------------------------------------
    def _done(self, r: Any) -> StepResult:
        res = StepResult.from_core(r)
        self.last_result = res
        self.sim_error = not res.ok
        return res

    def step(self, n: int = 1) -> StepResult:
        """Advance n time steps of params.dt (stops early and rolls back on a failed step)."""
        return self._done(self._core.step(int(n)))

    def static_solve(self, load_steps: int = 1, max_iterations: int = 200) -> StepResult:
        """Minimise the potential energy (no inertia) from the current state to the prescribed targets,
        ramping loads and prescribed motion over load_steps (a failed solve halves the ramp)."""
        return self._done(self._core.static_solve(int(load_steps), int(max_iterations)))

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
        return self._core.positions() * 1e3

    @property
    def twist(self) -> np.ndarray:
        """(n_edges,) material angle of each edge against its reference frame [rad]."""
        return np.asarray(self._core.twist())

    @property
    def velocities_mm_s(self) -> np.ndarray:
        """(n, 3) node velocities [mm/s] over the last step."""
        return _node_part(self._core.v(), self.n_nodes) * 1e3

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

    def elastic_energy(self, q: np.ndarray | None = None) -> float:
        return float(self._core.elastic_energy(self.q if q is None else np.asarray(q, float)))

    def elastic_gradient(self, q: np.ndarray | None = None) -> np.ndarray:
        """Gradient of the elastic energy over the dofs (N and N m) at q (default: the current state)."""
        return self._core.elastic_gradient(self.q if q is None else np.asarray(q, float))

    def elastic_hessian(self, q: np.ndarray | None = None) -> np.ndarray:
        return self._core.elastic_hessian(self.q if q is None else np.asarray(q, float))

    def _dof_gradient(self) -> np.ndarray:
        g = self._core.last_gradient()
        mask = np.asarray(self._core.prescribed_mask())
        return np.where(mask, g, 0.0)

    def reaction_forces(self) -> np.ndarray:
        """(n, 3) force [N] the prescribed constraints exert on the rod after the last step (0 elsewhere)."""
        g = self._dof_gradient()
        return _node_part(g, self.n_nodes)

    def reaction_torques(self) -> np.ndarray:
        """(n_edges,) torque [N m] about the tangent the prescribed twists exert (0 elsewhere)."""
        return self._dof_gradient()[3::4][: self.n_edges].copy()

    @property
    def contact_normal_forces(self) -> np.ndarray:
        """(n, 3) wall normal force [N] on each node after the last step."""
        return self._core.contact_forces()

    @property
    def friction_forces(self) -> np.ndarray:
        """(n, 3) friction force [N] on each node during the last step."""
        return self._core.friction_forces()

    @property
    def clearance_mm(self) -> float:
        """Smallest gap between the wire surface and any wall over all contact samples [mm] (< 0: outside)."""
        return float(self._core.clearance()) * 1e3

    def snapshot(self) -> Snapshot:
        return Snapshot(self._core.snapshot(), {"sim_error": self.sim_error})

    def restore(self, snap: Snapshot) -> None:
        self._core.restore(snap.core)
        self.sim_error = bool(snap.extra.get("sim_error", False))


def _mu(v: float | None) -> float:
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
