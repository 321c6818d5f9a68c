"""The guidewire driven by the robot, inside a 2D or 3D lumen united with the guiding catheter.

Default (WireConfig.length_mm None): the whole wire, from its tail behind the robot's rollers through
the free length, the hemostasis valve and the catheter's 3D path to its tip at the ostium
(gwtool.rodsim.whole_wire). The rollers grip it by friction and can slip; the rotation stage and
the roller rubber are the grips' compliance (terms/grips.hpp); the wire stores slack and twist in the
catheter's bends (its clearance and wall friction). The start state is the one after the episode's
pull-back: the wire is laid `settle_pull_mm` further in and pulled back, so it lies in tension.

With length_mm set: only the distal length_mm of wire, laid along the catheter back from the ostium
and driven rigidly at its base (the earlier model, kept for comparison and fast tests).

Each command is ramped over `substeps` implicit steps spanning `command_duration_s` simulated seconds.
"""

from __future__ import annotations

import copy
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .lumen import Catheter, Lumen2D, TubeTree
from .simulator import RodDescription, SimParams, Simulator, StepResult


@dataclass(frozen=True)
class Command:
    """One robot command: advance (+) / retract (-) at the roller [mm], rotate (signed) [deg]."""

    advance_mm: float = 0.0
    rotate_deg: float = 0.0


@dataclass
class Flags:
    """stuck: over the last `stuck_window` forward commands the tip moved less than `stuck_ratio`
    of the advance applied at the roller. folded: some distal tangent (within fold_window_mm of
    the tip) turns more than fold_angle_deg away from the tip tangent (the wire doubled back or
    prolapsed). sim_error: the last command failed even at the smallest step and was rolled back."""

    stuck: bool = False
    folded: bool = False
    sim_error: bool = False


@dataclass
class WireConfig:
    """Discretisation and drive settings (paper: 0.4 mm / 33 deg per command at the roller)."""

    length_mm: float | None = None  # None: the whole wire; a length (or a RodDescription device): the distal model
    tip_spacing_mm: float = 1.0  # distal model only (the whole wire takes the device's grading)
    shaft_spacing_mm: float = 5.0  # distal model only
    # Whole wire (gwtool.rodsim.whole_wire.Layout): the insertion range its discretisation serves (the
    # env's 500 commands of 0.4 mm: EnvConfig refuses max_steps x advance_mm beyond it; the reset's few
    # initial forwards are not counted, the wire keeps Layout.tail_margin_mm under the rollers beyond
    # it), and the start state's pull-back.
    travel_mm: float = 200.0
    settle_pull_mm: float = 5.0
    bend_sagitta_mm: float = 0.15
    max_edge_mm: float = 50.0
    substeps: int = 1  # implicit steps per command
    command_duration_s: float = 0.1
    settle_commands: int = 3  # zero commands run at construction to reach equilibrium
    base_nodes: int = 2  # nodes held by the drive (plus the first edge's twist)
    stuck_window: int = 5
    stuck_ratio: float = 0.1
    fold_angle_deg: float = 120.0
    fold_window_mm: float = 30.0

    def __post_init__(self) -> None:
        # Bounds for values read from user files (a run's config.yaml): each sizes an allocation or a
        # loop at construction (travel, edge lengths, settle commands) or a fixed-size history.
        finite = {"tip_spacing_mm": (0.05, 50.0), "shaft_spacing_mm": (0.05, 100.0), "travel_mm": (1.0, 2000.0),
                  "settle_pull_mm": (0.0, 50.0), "bend_sagitta_mm": (1e-4, 5.0), "max_edge_mm": (0.5, 500.0),
                  "command_duration_s": (1e-4, 10.0), "stuck_ratio": (0.0, 1.0), "fold_angle_deg": (1.0, 180.0),
                  "fold_window_mm": (0.1, 1000.0)}
        ints = {"substeps": (1, 64), "settle_commands": (0, 100), "base_nodes": (1, 16), "stuck_window": (1, 64)}
        problems = []
        if self.length_mm is not None and not (math.isfinite(self.length_mm) and 5.0 <= self.length_mm <= 5000.0):
            problems.append(f"length_mm must be None (the whole wire) or in [5, 5000] mm, got {self.length_mm!r}")
        for name, (lo, hi) in finite.items():
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
                problems.append(f"{name} must be in [{lo:g}, {hi:g}], got {v!r}")
        for name, (lo, hi) in ints.items():
            v = getattr(self, name)
            if not (isinstance(v, int) and lo <= v <= hi):
                problems.append(f"{name} must be a whole number in [{lo}, {hi}], got {v!r}")
        if problems:
            raise ValueError("invalid WireConfig: " + "; ".join(problems))


@dataclass
class _History:
    forward: deque = field(default_factory=lambda: deque(maxlen=64))  # (advance_mm, tip before) per forward command


class Wire:
    """Guidewire in a lumen + catheter, stepped by robot commands (see module docstring)."""

    def __init__(
        self,
        device: Any,
        lumen: Lumen2D | TubeTree | None,
        catheter: Catheter,
        tip_offset_mm: float = 0.0,
        seed: int = 0,
        config: WireConfig | None = None,
        params: SimParams | None = None,
        drive: Any = None,
        **overrides: Any,
    ) -> None:
        cfg = _replace(config or WireConfig(), overrides)
        self.config = cfg
        self.seed = seed  # the simulation is deterministic; kept for provenance
        if not isinstance(catheter, Catheter):
            raise ValueError(f"catheter: expected a Catheter, got {type(catheter).__name__}")
        if not np.isfinite(tip_offset_mm):
            raise ValueError("tip_offset_mm: must be finite")
        # A RodDescription is the simulated part itself: the distal model.
        self.whole = cfg.length_mm is None and not isinstance(device, RodDescription)
        self._check_fits(device, lumen, catheter)
        self.lumen = lumen
        params = params or self.default_params()
        if self.whole:
            self._build_whole(device, lumen, catheter, tip_offset_mm, cfg, params, drive)
        else:
            self._build_distal(device, lumen, catheter, tip_offset_mm, cfg, params)
        self._hist = _History()
        self.flags = Flags()
        self.max_wall_force = 0.0
        self.newton_iterations = 0
        self.last_result: StepResult | None = None
        if self.whole and cfg.settle_pull_mm > 0:
            self._run(-float(cfg.settle_pull_mm), 0.0)
            # The pull takes the wire from the centreline towards the bends' inner walls by an amount
            # its stiffness sets (and the laid wire relaxes): lay it again, shifted by the miss (secant
            # steps), until the tip starts where asked.
            tried: list[tuple[float, float]] = []
            for _ in range(3):
                miss = self._tip_beyond_ostium() - tip_offset_mm
                tried.append((self._lay_extra, miss))
                if abs(miss) < 0.25:
                    break
                (x0, m0), (x1, m1) = tried[-2:] if len(tried) > 1 else ((self._lay_extra - 1.0, miss - 1.0), tried[-1])
                slope = (m1 - m0) / (x1 - x0) if abs(x1 - x0) > 1e-9 and m1 != m0 else 1.0
                self._build_whole(device, lumen, catheter, tip_offset_mm, cfg, params, drive,
                                  x1 - m1 / float(np.clip(slope, 0.5, 2.0)))
                self._run(-float(cfg.settle_pull_mm), 0.0)
            if self.flags.sim_error:
                # Episodes would start from the laid, un-pulled wire (slack in the wrong place).
                raise ValueError("settle_pull_mm: the pull-back that sets the whole wire's start state failed "
                                 "(the simulator rolled it back)")
        self._edge_len = np.diff(self._arc)
        self._inserted0 = self.sim.inserted_mm  # the start state counts as insertion 0
        for _ in range(cfg.settle_commands):
            self._run(0.0, 0.0)
        self.flags = Flags(sim_error=self.flags.sim_error)

    def _check_fits(self, device: Any, lumen: Any, catheter: Catheter) -> None:
        if isinstance(device, RodDescription):
            radius = float(np.max(device.radius_mm))
        elif hasattr(device, "outer_radius_mm") and hasattr(device, "discretise"):
            radius = float(device.outer_radius_mm)
        else:
            raise ValueError(f"device: expected a Device or RodDescription, got {type(device).__name__}")
        if 0.5 * catheter.inner_diameter_mm <= radius:
            raise ValueError(
                f"inner_diameter_mm: catheter inner radius {0.5 * catheter.inner_diameter_mm:g} mm does not admit the wire radius {radius:g} mm"
            )
        if isinstance(lumen, Lumen2D):
            if lumen.max_half_width_mm <= radius:
                raise ValueError(
                    f"radius_mm: the wire (radius {radius:g} mm) is thicker than the lumen (largest half-width {lumen.max_half_width_mm:.3g} mm)"
                )
            if 0.5 * lumen.depth_mm <= radius:
                raise ValueError(f"depth_mm: channel depth {lumen.depth_mm:g} mm is thinner than the wire ({2 * radius:g} mm)")
        elif isinstance(lumen, TubeTree):
            if lumen.max_radius_mm <= radius:
                raise ValueError(f"radius_mm: the wire (radius {radius:g} mm) is thicker than every vessel (max radius {lumen.max_radius_mm:g} mm)")
        elif lumen is not None:
            raise ValueError(f"lumen: expected Lumen2D or TubeTree, got {type(lumen).__name__}")

    def _check_inside(self) -> None:
        if self.sim.clearance_mm <= 0.0:
            raise ValueError(
                f"tip_offset_mm: the wire starts outside the lumen (gap {self.sim.clearance_mm:.3g} mm); "
                "the catheter tip must lie inside the lumen"
            )

    def _build_distal(self, device: Any, lumen: Any, catheter: Catheter, tip_offset_mm: float, cfg: WireConfig,
                      params: SimParams) -> None:
        """Only the distal length_mm, laid along the catheter back from the ostium, base prescribed."""
        desc = self._description(device, cfg)
        L = float(np.sum(np.linalg.norm(np.diff(desc.rest_positions_mm, axis=0), axis=1)))
        cath = catheter.extended(L - tip_offset_mm + 50.0)
        self.catheter = cath
        self._arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(desc.rest_positions_mm, axis=0), axis=1))]
        s_tip = cath.length_mm + tip_offset_mm
        desc = copy.copy(desc)
        desc.positions_mm = cath.points_at(s_tip - (L - self._arc))
        self.description = desc
        self.sim = Simulator(desc, params)
        self.sim.set_lumen(lumen, cath)
        self._check_inside()
        self.sim.set_drive(cath.path_mm, s_tip - L, int(cfg.base_nodes))
        self.drive_line = None

    def _tip_beyond_ostium(self) -> float:
        """How far the tip lies beyond the catheter tip, along the catheter's last direction [mm]."""
        p = self.catheter.path_mm
        d = (p[-1] - p[-2]) / np.linalg.norm(p[-1] - p[-2])
        return float((self.tip_position - p[-1]) @ d)

    def _build_whole(self, device: Any, lumen: Any, catheter: Catheter, tip_offset_mm: float, cfg: WireConfig,
                     params: SimParams, drive: Any, lay_extra: float | None = None) -> None:
        """The whole wire along the drive line, held by the rollers and the valve (module docstring)."""
        from gwtool.rodsim import catheter_path as cp
        from gwtool.rodsim import whole_wire as ww

        from gwtool.rodsim.setup import Setup, drive_problem

        if drive is None:
            drive = Setup.default().drive
        problem = drive_problem(drive, device.outer_radius_mm, params)
        if problem is not None:
            raise ValueError(": ".join(problem))
        self.drive = drive
        layout = ww.Layout(travel_mm=float(cfg.travel_mm), retract_mm=20.0 + float(cfg.settle_pull_mm),
                           sagitta_mm=float(cfg.bend_sagitta_mm), max_edge_mm=float(cfg.max_edge_mm))
        if not (layout.travel_mm > 0 and layout.sagitta_mm > 0 and layout.max_edge_mm > 0 and cfg.settle_pull_mm >= 0):
            raise ValueError("travel_mm, bend_sagitta_mm, max_edge_mm: must be positive (settle_pull_mm >= 0)")
        tail = layout.travel_mm + layout.tail_margin_mm
        line = ww.drive_line(catheter.path_mm, drive.free_length_mm, tail, drive.support_diameter_mm,
                             catheter.inner_diameter_mm)
        self.drive_line = line
        self.catheter = catheter
        # Laid on the centreline beyond the start by the pull and a guess of what the pull takes up
        # (half of c Theta: the wire's stiffness keeps it off the inner walls near the bends' ends).
        if lay_extra is None:
            clearance = 0.5 * catheter.inner_diameter_mm - device.outer_radius_mm
            lay_extra = 0.5 * clearance * cp.total_turning(catheter.path_mm)
        self._lay_extra = float(lay_extra)
        s_lay = line.s_tip + tip_offset_mm + cfg.settle_pull_mm + self._lay_extra
        length = s_lay
        edges, samples = ww.edge_lengths(line, s_lay, length, device, layout, float(params.sample_spacing_mm))
        arrays = device.arrays_for_edges(edges)
        # The rest shape turned so its first edge runs along the drive line (the material frames are
        # carried from the rest shape onto the laid wire, which fails for an exactly reversed edge).
        turn = cp.rotation_onto(np.array([1.0, 0.0, 0.0]), line.tangent(0.0))
        arrays["rest_positions_mm"] = arrays["rest_positions_mm"] @ turn.T
        self._arc = np.r_[0.0, np.cumsum(edges)]
        arrays["positions_mm"] = line.point(s_lay - (length - self._arc))
        desc = RodDescription(**arrays, sample_spacing_mm=samples)
        self.description = desc
        self.sim = Simulator(desc, params)
        self.sim.set_lumen(lumen, None)
        self.sim.set_catheter_tubes(line.tube_segments_si(layout.retract_mm + 30.0), catheter.mu_s, catheter.mu_k)
        self._check_inside()
        for s_station, grip, driven in ((line.s_rollers, drive.rollers, True), (line.s_valve, drive.valve, False)):
            if grip is None:
                continue
            self.sim.add_grip(line.point(s_station)[0], line.tangent(s_station), grip.normal_force_n, grip.mu_s,
                              grip.mu_k, grip.axial_stiffness_n_per_m, grip.torsional_stiffness_nm_per_rad,
                              driven=driven)
        self.sim.set_roller_drive()

    @staticmethod
    def default_params() -> SimParams:
        """Simulator settings for robot commands: Newton stops at 0.1 um / 1e-5 rad updates, a tenth
        of the friction slip tolerance (tighter costs iterations and changes nothing visible)."""
        return SimParams(tol_x_mm=1e-4, tol_theta=1e-5)

    @staticmethod
    def _description(device: Any, cfg: WireConfig) -> RodDescription:
        if isinstance(device, RodDescription):
            return device
        if hasattr(device, "discretise"):
            return device.discretise(length_mm=cfg.length_mm, tip_spacing_mm=cfg.tip_spacing_mm, shaft_spacing_mm=cfg.shaft_spacing_mm)
        raise ValueError(f"device: expected a Device or RodDescription, got {type(device).__name__}")

    # ----- commands ------------------------------------------------------------
    def _run(self, advance_mm: float, rotate_deg: float) -> StepResult:
        cfg = self.config
        res = self.sim.command(advance_mm, rotate_deg, int(cfg.substeps), float(cfg.command_duration_s))
        self.last_result = res
        self.max_wall_force = res.max_wall_force
        self.newton_iterations = res.iterations
        self.flags.sim_error = not res.ok
        return res

    def step(self, command: Command) -> StepResult:
        """Apply one robot command (ramped over the substeps) and update the flags. A command beyond
        the drive's step limits (SimParams.max_command_advance_mm, max_command_rotation_deg) runs as
        equal sub-commands, one needing more than max_subcommands raises ValueError naming the field."""
        adv, rot = float(command.advance_mm), float(command.rotate_deg)
        tip_before = self.tip_position
        res = self._run(adv, rot)
        self._update_flags(adv, tip_before)
        return res

    def advance(self, mm: float) -> StepResult:
        return self.step(Command(advance_mm=mm))

    def rotate(self, deg: float) -> StepResult:
        return self.step(Command(rotate_deg=deg))

    def _update_flags(self, adv: float, tip_before: np.ndarray) -> None:
        cfg = self.config
        h = self._hist.forward
        if adv > 0 and self.last_result is not None and self.last_result.ok:
            h.append((adv, tip_before))
            if len(h) >= cfg.stuck_window:
                recent = list(h)[-cfg.stuck_window :]
                pushed = sum(a for a, _ in recent)
                moved = float(np.linalg.norm(self.tip_position - recent[0][1]))
                self.flags.stuck = moved < cfg.stuck_ratio * pushed
        elif adv < 0:
            h.clear()
            self.flags.stuck = False
        self.flags.folded = self._folded()

    def _folded(self) -> bool:
        x = self.positions
        t = np.diff(x, axis=0)
        t /= np.linalg.norm(t, axis=1, keepdims=True)
        from_tip = np.cumsum(self._edge_len[::-1])[::-1]  # arc length from each edge's start to the tip
        window = from_tip <= self.config.fold_window_mm
        cosang = t[window] @ t[-1]
        return bool(np.any(cosang < np.cos(np.deg2rad(self.config.fold_angle_deg))))

    # ----- state -----------------------------------------------------------------
    @property
    def n_nodes(self) -> int:
        return self.sim.n_nodes

    @property
    def positions(self) -> np.ndarray:
        return self.sim.positions

    @property
    def twist(self) -> np.ndarray:
        return self.sim.twist

    @property
    def tip_position(self) -> np.ndarray:
        return self.sim.positions[-1]

    @property
    def tip_direction(self) -> np.ndarray:
        x = self.sim.positions
        d = x[-1] - x[-2]
        return d / np.linalg.norm(d)

    @property
    def contact_normal_forces(self) -> np.ndarray:
        return self.sim.contact_normal_forces

    @property
    def friction_forces(self) -> np.ndarray:
        return self.sim.friction_forces

    @property
    def inserted_mm(self) -> float:
        """Total advance applied at the rollers since the start state [mm]."""
        return self.sim.inserted_mm - self._inserted0

    @property
    def roller(self) -> dict[str, float] | None:
        """The rollers after the last command (whole wire): axial force and torque on the wire, total slip."""
        return self.sim.grips[0] if self.whole else None

    @property
    def roller_deg(self) -> float:
        return self.sim.roller_deg

    @property
    def sim_time_s(self) -> float:
        return self.sim.time

    @property
    def clearance_mm(self) -> float:
        return self.sim.clearance_mm

    def snapshot(self) -> Any:
        return (self.sim.snapshot(), copy.deepcopy(self._hist), copy.copy(self.flags), self.max_wall_force, self.newton_iterations)

    def restore(self, snap: Any) -> None:
        core, hist, flags, force, its = snap
        self.sim.restore(core)
        self._hist = copy.deepcopy(hist)
        self.flags = copy.copy(flags)
        self.max_wall_force = force
        self.newton_iterations = its


def _replace(cfg: WireConfig, overrides: dict) -> WireConfig:
    from dataclasses import replace

    return replace(cfg, **overrides)
