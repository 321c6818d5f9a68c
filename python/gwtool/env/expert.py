"""Scripted expert with privileged state (target centreline, tip pose, simulator snapshots).

It proves each target is reachable in the simulator and produces synthetic demonstrations. Strategy,
like a trained operator: follow the target's centreline; advance while the tip is on the path and
heads along it; rotate when the tip points off the path or into a wrong branch (checked near terminal
signals by a short trial advance from a snapshot); retract a little when the tip is stuck, the wire
folds, or the tip has entered a wrong branch.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np

from gwtool.env.actions import BACKWARD, FORWARD, ROTATE


@dataclass(frozen=True)
class ExpertConfig:
    """Thresholds of the scripted expert (pixels unless stated)."""

    lookahead_px: float = 10.0
    align_cos: float = 0.5  # advance while the heading is within 60 degrees of the path direction
    off_path_margin_px: float = 2.0  # beyond the local lumen radius plus this: in a wrong branch
    danger_px: float = 18.0  # trial-advance when a terminal signal is this close
    trial_forwards: int = 3
    stuck_window: int = 6  # forward commands over which progress is measured
    stuck_progress_px: float = 0.5
    back_steps: int = 3
    max_rotations: int = 11  # about a full turn of 33-degree steps before advancing anyway


class _PathGeometry:
    """A target path with arc length and the local lumen radius at each point."""

    def __init__(self, path_px: np.ndarray, dist: np.ndarray) -> None:
        p = np.asarray(path_px, dtype=np.float64).reshape(-1, 2)
        self.p = p
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
        self.s = np.concatenate([[0.0], np.cumsum(seg)])
        h, w = dist.shape
        xi = np.clip(np.round(p[:, 0]).astype(int), 0, w - 1)
        yi = np.clip(np.round(p[:, 1]).astype(int), 0, h - 1)
        self.radius = np.maximum(dist[yi, xi], 1.0)

    def project(self, q: np.ndarray) -> tuple[int, float]:
        """Index of the nearest path point and the distance to it."""
        d2 = np.sum((self.p - q) ** 2, axis=1)
        i = int(np.argmin(d2))
        return i, float(np.sqrt(d2[i]))

    def ahead(self, i: int, distance: float) -> np.ndarray:
        j = int(np.searchsorted(self.s, self.s[i] + distance))
        return self.p[min(j, len(self.p) - 1)]


class ScriptedExpert:
    """Chooses forward/backward/rotate for a GuidewireEnv from its privileged state."""

    def __init__(self, env, config: ExpertConfig | None = None) -> None:
        self.env = env
        self.config = config or ExpertConfig()
        mask = np.asarray(env.phantom.mask, dtype=np.uint8)
        self._dist = cv2.distanceTransform(mask, cv2.DIST_L2, 5)
        self._paths: dict[str, _PathGeometry] = {}
        self.reset()

    def reset(self) -> None:
        """Forget the previous episode's plan and progress history."""
        self._plan: deque[int] = deque()
        self._progress: deque[float] = deque(maxlen=self.config.stuck_window + 1)
        self._rotations = 0

    def _geometry(self) -> _PathGeometry:
        spec = self.env.spec
        g = self._paths.get(spec.name)
        if g is None:
            path = spec.path_px if len(spec.path_px) else np.vstack([self.env.tip_px, spec.goal_px])
            g = self._paths[spec.name] = _PathGeometry(path, self._dist)
        return g

    def _heading(self) -> np.ndarray:
        d = np.asarray(self.env.wire.tip_direction, dtype=np.float64)[:2]
        n = np.linalg.norm(d)
        return d / n if n > 1e-12 else np.array([1.0, 0.0])

    def _trial_hits_terminal(self, spec) -> bool:
        """Advance a few steps from a snapshot and restore: does the tip reach a terminal signal or leave the path?"""
        from gwtool.rodsim import Command

        env, cfg = self.env, self.config
        wire = env.wire
        snap = wire.snapshot()
        bad = False
        g = self._geometry()
        try:
            for _ in range(cfg.trial_forwards):
                wire.step(Command(advance_mm=env.config.advance_mm, rotate_deg=0.0))
                if wire.flags.sim_error:
                    bad = True
                    break
                tip = np.asarray(wire.tip_position, dtype=np.float64)[:2] / env.mm_per_px
                if len(spec.terminals_px) and np.min(np.sum((spec.terminals_px - tip) ** 2, axis=1)) <= spec.terminal_radius_px**2:
                    bad = True
                    break
                i, lat = g.project(tip)
                if lat > g.radius[i] + cfg.off_path_margin_px:
                    bad = True
                    break
        except (RuntimeError, ArithmeticError, ValueError):
            bad = True
        finally:
            wire.restore(snap)
        return bad

    def act(self) -> int:
        """The next action."""
        env, cfg = self.env, self.config
        spec = env.spec
        g = self._geometry()
        tip = np.asarray(env.tip_px, dtype=np.float64)
        i, lateral = g.project(tip)
        self._progress.append(g.s[i])
        if self._plan:
            return self._plan.popleft()
        flags = env.wire.flags
        # In a wrong branch (far from the target path): back out, then try the other tip orientation.
        if lateral > g.radius[i] + cfg.off_path_margin_px:
            return self._start_plan([BACKWARD] * cfg.back_steps + [ROTATE])
        if flags.folded:
            return self._start_plan([BACKWARD] * (2 * cfg.back_steps) + [ROTATE])
        if len(self._progress) > cfg.stuck_window and flags.stuck:
            gain = self._progress[-1] - self._progress[0]
            if gain < cfg.stuck_progress_px:
                return self._start_plan([BACKWARD] * cfg.back_steps + [ROTATE])
        desired = g.ahead(i, max(cfg.lookahead_px, 2.0 * g.radius[i])) - tip
        n = np.linalg.norm(desired)
        desired = desired / n if n > 1e-9 else self._heading()
        aligned = float(self._heading() @ desired) >= cfg.align_cos
        if aligned or self._rotations >= cfg.max_rotations:
            near_terminal = len(spec.terminals_px) and np.min(np.linalg.norm(spec.terminals_px - tip, axis=1)) < cfg.danger_px
            if near_terminal and self._rotations < cfg.max_rotations and self._trial_hits_terminal(spec):
                self._rotations += 1
                return ROTATE
            self._rotations = 0
            return FORWARD
        self._rotations += 1
        return ROTATE

    def _start_plan(self, actions: list[int]) -> int:
        self._plan.extend(actions[1:])
        self._progress.clear()
        self._rotations = 0
        return actions[0]
