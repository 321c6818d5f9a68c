"""Where GuidewireEnv's wire lives: the rodsim simulator or a real (or virtual) robot seen through a camera.

A backend moves the wire by robot commands and reports what the task needs: the tip and the wire in
phantom image pixels, and the drive's flags. The env's task, reward and rendering code is shared by
every backend, so an agent sees the same state and earns the same rewards in simulation and on a robot.
`backend=None | "sim"` is the simulator; `backend="robot://HOST:PORT"` is gwtool.robot.backend.RobotBackend.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, Sequence

import numpy as np

from gwtool.env.task import SIM_ERROR
from gwtool.errors import GwtoolError
from gwtool.rodsim import Catheter, Lumen2D, TubeTree, Wire, WireConfig


@dataclass(frozen=True)
class WireView:
    """What a backend observed after its last command: tip and wire in phantom px, the drive's readings."""

    tip_px: np.ndarray  # (2,) x, y
    wire_px: np.ndarray  # (n, 2) from the proximal side to the tip (the last row is the tip)
    tip_mm: np.ndarray  # (3,) world mm (NaN where a camera cannot observe it)
    max_wall_force: float  # N; NaN when not measured
    stuck: bool
    folded: bool


class Backend(Protocol):
    """The seam between GuidewireEnv and the thing that moves the wire."""

    failure: str  # why the last start/apply returned False (a terminal_reason, e.g. "sim_error")

    def start(self, commands: Sequence[Any]) -> bool:
        """Back to the start position, then the reset's initial motion (rodsim Commands); False on a failure."""

    def apply(self, command: Any) -> bool:
        """One robot command (gwtool.rodsim.Command); False on a failure (the episode is truncated)."""

    def view(self) -> WireView:
        """The observation after the last command."""

    def close(self) -> None:
        """Release what the backend holds (sockets, camera, log)."""


class SimBackend:
    """The rodsim Wire inside the phantom's lumen and catheter, reset from a snapshot taken at construction."""

    failure = SIM_ERROR

    def __init__(self, phantom, device: Any = None, seed: int | None = None, wire: WireConfig | None = None,
                 setup: Any = None) -> None:
        from gwtool.rodsim.setup import load_setup

        self.phantom = ph = phantom
        self.is_3d = bool(getattr(ph, "is_3d", False))
        self._camera = ph.camera if self.is_3d else None
        self.mm_per_px = float(ph.mm_per_px)
        self.setup = st = load_setup(setup)
        # The set-up names the wire; an explicit device wins (its friction and tip scale still apply).
        dev = st.device(device)
        if self.is_3d:
            tubes = ph.tubes_mm
            lumen = TubeTree(polylines_mm=[t[0] for t in tubes], radii_mm=[t[1] for t in tubes])
            approach = np.asarray(ph.catheter_path_mm, dtype=np.float64)
            up = -np.asarray(self._camera.rotation[2], dtype=np.float64)  # towards the camera
        else:
            depth = float(st.phantom.depth_mm if st.phantom.depth_mm is not None else ph.depth_mm)
            lumen = Lumen2D(np.asarray(ph.mask, dtype=bool), float(ph.mm_per_px), depth)
            approach = np.asarray(ph.catheter_path_px, dtype=np.float64) * float(ph.mm_per_px)
            approach = np.hstack([approach, np.zeros((len(approach), 1))])
            up = np.array([0.0, 0.0, 1.0])  # out of the phantom's plane, towards the camera
        inner = float(st.catheter.inner_diameter_mm or ph.catheter_inner_diameter_mm)
        try:
            if wire is None or wire.length_mm is None:
                # The whole wire: the set-up's catheter path, its tip at the ostium along the phantom's approach.
                direction = approach[-1] - approach[-2]
                path_mm = st.catheter_path_mm(approach[-1], direction, up)
            else:
                path_mm = approach  # the distal model lies along the phantom's straight approach
            cath = Catheter(path_mm=path_mm, inner_diameter_mm=inner, mu_s=st.catheter.mu_s, mu_k=st.catheter.mu_k)
            self.wire = Wire(dev, lumen, cath, tip_offset_mm=0.0, seed=int(seed or 0), config=wire, drive=st.drive)
        except (ValueError, TypeError) as exc:
            raise GwtoolError(f"cannot place the wire in this phantom: {exc}", getattr(ph, "id", None)) from None
        self._start = self.wire.snapshot()

    def to_px(self, points_mm) -> np.ndarray:
        return project_px(points_mm, self._camera, self.mm_per_px)

    def start(self, commands: Sequence[Any]) -> bool:
        self.wire.restore(self._start)
        for command in commands:
            if not self.apply(command):
                return False
        return True

    def apply(self, command: Any) -> bool:
        """One command; False on a physics failure (flag or exception), never raises."""
        try:
            self.wire.step(command)
            return not bool(self.wire.flags.sim_error)
        except (RuntimeError, ArithmeticError, ValueError):
            return False

    def view(self) -> WireView:
        pos = np.asarray(self.wire.positions)
        wire_px = self.to_px(pos)
        flags = self.wire.flags
        return WireView(tip_px=wire_px[-1].copy(), wire_px=wire_px, tip_mm=pos[-1].copy(),
                        max_wall_force=float(self.wire.max_wall_force), stuck=bool(flags.stuck), folded=bool(flags.folded))

    def wire_radius_px(self) -> np.ndarray:
        """Contact radius of each wire edge in phantom px (3D: at the edge's depth through the camera)."""
        r_mm = np.asarray(self.wire.description.radius_mm, dtype=np.float64)
        if self._camera is None:
            return r_mm / self.mm_per_px
        pos = np.asarray(self.wire.positions)
        mid = 0.5 * (pos[1:] + pos[:-1])
        return r_mm / np.asarray(self._camera.mm_per_px_at(mid), dtype=np.float64)

    def close(self) -> None:
        pass


def project_px(points_mm, camera, mm_per_px: float) -> np.ndarray:
    """Phantom image pixels (..., 2) of world points in mm: x/mm_per_px, y/mm_per_px in 2D, the camera in 3D."""
    p = np.asarray(points_mm, dtype=np.float64)
    if camera is not None:
        return np.asarray(camera.project(p.reshape(-1, 3)), dtype=np.float64).reshape(p.shape[:-1] + (2,))
    return p[..., :2] / mm_per_px


def make_backend(backend: Any, phantom, device: Any, seed: int | None, config, camera: Any = None,
                 robot: Any = None, setup: Any = None) -> Any:
    """The backend named by GuidewireEnv's `backend` argument: None/"sim", "robot://HOST:PORT", or an object."""
    if backend is None or backend == "sim":
        if camera is not None or robot is not None:
            raise GwtoolError("camera= and robot= apply only to a robot backend (backend='robot://HOST:PORT')")
        return SimBackend(phantom, device, seed, config.wire, setup=setup if setup is not None else config.setup)
    if isinstance(backend, str):
        if backend.startswith(("robot://", "robot+tcp://")):
            from gwtool.robot.backend import RobotBackend

            return RobotBackend(backend, phantom, camera=camera, config=robot, env_config=config)
        raise GwtoolError(f"unknown backend {backend!r} (use 'sim', 'robot://HOST:PORT' or 'robot+tcp://HOST:PORT')")
    return backend
