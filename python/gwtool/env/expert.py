"""Scripted expert with privileged state: the target's centreline, the tip pose and simulator snapshots.

It proves each target is reachable in the simulator and produces synthetic demonstrations. Strategy,
like a trained operator who can see the whole vessel: follow the target's centreline; advance while
the tip is on the path and heads along it; when it heads off the path or a wrong branch is close
(a terminal signal nearby), choose how far to rotate by trying each number of rotation steps followed
by a short advance from a snapshot (restored afterwards, so asking the expert never changes the
state); retract a little when the tip is stuck, the wire folds without the tip gaining along the path, or the
tip has entered a wrong branch.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from gwtool.env.actions import BACKWARD, FORWARD, ROTATE
from gwtool.polyline import resample_from_start
from gwtool.rodsim import Command
from gwtool.rollout import EpisodeRecord, rollout

_TRIAL = -1  # plan marker: choose the rotation by trial when this point of the plan is reached


@dataclass(frozen=True)
class ExpertConfig:
    """Thresholds of the scripted expert (pixels unless stated)."""

    lookahead_px: float = 10.0
    align_cos: float = 0.5  # advance freely while the heading is within 60 degrees of the path
    off_path_margin_px: float = 2.0  # beyond the local lumen radius plus this: in a wrong branch
    danger_px: float = 20.0  # plan by trial when a terminal signal is this close
    trial_forwards: int = 4  # advances after each candidate rotation count
    max_trial_rotations: int = 10  # candidates 0..10 rotation steps (about a full turn of 33 degrees)
    accept_fraction: float = 0.5  # of the trial advance gained along the path: good enough, stop trying
    stuck_window: int = 8  # forward commands over which progress is measured
    stuck_progress_px: float = 1.0
    # A fold flag is acted on only when the last `fold_window` forward commands gained less than this along
    # the path: the flag (a tangent > 120 deg from the tip's) also fires on a wire that follows a lumen
    # turning ~100 deg within 30 mm, as into rca3d's RV branch, because it counts the 45-deg tip bend.
    fold_window: int = 3
    fold_progress_px: float = 1.5
    back_steps: int = 3  # retreat when stuck; doubled at each stall without new progress along the path,
    max_back_steps: int = 25  # up to this, so a deterministic retreat-and-retry cannot repeat itself forever
    max_trials: int = 150  # per episode; beyond it the expert falls back to the heading rule (bounds its cost)


class _PathGeometry:
    """A target path with arc length and the local lumen radius at each point."""

    def __init__(self, path_px: np.ndarray, dist: np.ndarray) -> None:
        p = np.asarray(path_px, dtype=np.float64).reshape(-1, 2)
        # Resample every 1 px so the nearest point is an accurate projection.
        self.p = resample_from_start(p, 1.0, include_end=True)
        self.s = np.arange(len(self.p), dtype=np.float64)
        h, w = dist.shape
        xi = np.clip(np.round(self.p[:, 0]).astype(int), 0, w - 1)
        yi = np.clip(np.round(self.p[:, 1]).astype(int), 0, h - 1)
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
        self.trials = 0
        self.reset()

    def reset(self) -> None:
        """Forget the previous episode's plan and progress history."""
        self._plan: deque[int] = deque()
        self._forward_progress: deque[float] = deque(maxlen=self.config.stuck_window + 1)
        self._backing = 0
        self._episode_trials = 0
        self._last_action: int | None = None
        self._best_s = -np.inf  # furthest point along the path reached this episode
        self._stalls = 0  # retreats since it last improved

    def _geometry(self) -> _PathGeometry:
        spec = self.env.task_spec
        g = self._paths.get(spec.name)
        if g is None:
            path = spec.path_px if len(spec.path_px) >= 2 else np.vstack([self.env.tip_px, spec.goal_px])
            g = self._paths[spec.name] = _PathGeometry(path, self._dist)
        return g

    def _heading(self) -> np.ndarray:
        """Unit direction of the tip in the image (the last wire edge as seen)."""
        px = self.env._wire_px
        d = px[-1] - px[-2]
        n = np.linalg.norm(d)
        return d / n if n > 1e-12 else np.array([1.0, 0.0])

    def _off_path(self, g: _PathGeometry, tip: np.ndarray) -> float:
        """How far the tip is outside the target vessel (px; <= 0 inside)."""
        i, lateral = g.project(tip)
        return lateral - (g.radius[i] + self.config.off_path_margin_px)

    # -- trial planning -------------------------------------------------------------------------
    def _score(self, g: _PathGeometry, tip: np.ndarray) -> float:
        """Lower is better: path distance to the goal; a terminal signal or a wrong branch is prohibitive."""
        spec = self.env.task_spec
        if np.sum((spec.goal_px - tip) ** 2) <= spec.goal_radius_px**2:
            return -1e6
        if len(spec.terminals_px) and np.min(np.sum((spec.terminals_px - tip) ** 2, axis=1)) <= spec.terminal_radius_px**2:
            return 1e6
        out = self._off_path(g, tip)
        if out > 0:
            return 1e5 + out
        return float(self.env.phantom.distance_to_goal_px(tip, spec.name))

    def _trial(self, g: _PathGeometry, advance_mm: float, good: float, base: float) -> tuple[int, float]:
        """Try k = 0..K rotation steps, each followed by a few commands of `advance_mm`, from a snapshot
        (restored afterwards): the best k and its score. Stops early at a k that gains `good` px."""
        env, cfg = self.env, self.config
        wire = env.wire
        start = wire.snapshot()
        drive = dataclasses.replace(env.drive)
        move = Command(advance_mm=advance_mm, rotate_deg=0.0)
        best_k, best = 0, np.inf
        self.trials += 1
        try:
            for k in range(cfg.max_trial_rotations + 1):
                if k:
                    wire.restore(after_rot)
                    _, rot = drive.command(ROTATE)
                    wire.step(Command(advance_mm=0.0, rotate_deg=rot))
                    if wire.flags.sim_error:
                        break
                after_rot = wire.snapshot()
                score = np.inf
                for _ in range(cfg.trial_forwards):
                    wire.step(move)
                    if wire.flags.sim_error:
                        score = np.inf
                        break
                    score = self._score(g, env.to_px(wire.tip_position))
                    if score >= 1e5 or score <= -1e6:
                        break
                if base < 1e5 and score < 1e5 and base - score >= good:
                    return k, score
                score += 0.5 * k  # prefer fewer rotations when they are as good
                if score < best:
                    best_k, best = k, score
        except (RuntimeError, ArithmeticError, ValueError):
            pass
        finally:
            wire.restore(start)
        return best_k, best

    def _rotation_plan(self, g: _PathGeometry) -> list:
        """Rotate k steps then advance, k chosen by trial. When no advance makes progress (a sharp side
        branch, or every orientation runs into a terminal signal), try rotating then retracting, which
        lets an angled tip hook into a branch behind it; if nothing helps, back off and try again."""
        env, cfg = self.env, self.config
        if self._episode_trials >= cfg.max_trials:
            return [ROTATE if self._heading() @ self._desired(g) < cfg.align_cos else FORWARD]
        self._episode_trials += 1
        base = self._score(g, env.tip_px)
        step_px = env.config.advance_mm / env.mm_per_px
        good = cfg.accept_fraction * cfg.trial_forwards * step_px
        k, score = self._trial(g, env.config.advance_mm, good, base)
        if score < 1e5 and score < base - 0.5 * step_px:
            return [ROTATE] * k + [FORWARD]
        kb, score_b = self._trial(g, -env.config.advance_mm, 0.5 * good, base)
        if score_b < 1e5 and score_b < min(base, score) - 0.5 * step_px:
            return [ROTATE] * kb + [BACKWARD] * cfg.trial_forwards
        if score < 1e5:
            return [ROTATE] * k + [FORWARD]
        return [BACKWARD] * self._retreat(cfg.back_steps) + [_TRIAL]

    # -- policy ---------------------------------------------------------------------------------
    def act(self) -> int:
        """The next action."""
        a = self._decide()
        self._last_action = a
        return a

    def _decide(self) -> int:
        env, cfg = self.env, self.config
        spec = env.task_spec
        g = self._geometry()
        tip = np.asarray(env.tip_px, dtype=np.float64)
        i, _ = g.project(tip)
        if self._last_action == FORWARD:
            self._forward_progress.append(g.s[i])
        if g.s[i] > self._best_s + self.config.stuck_progress_px:
            self._best_s, self._stalls = g.s[i], 0
        if self._plan:
            a = self._plan.popleft()
            if a != _TRIAL:
                return a
            return self._start_plan(self._rotation_plan(g))
        flags = env.wire.flags
        # In a wrong branch: retract until the tip is back in the target vessel, then plan a rotation.
        if self._off_path(g, tip) > 0 and self._backing < cfg.max_back_steps:
            self._backing += 1
            return BACKWARD
        self._backing = 0
        fp = self._forward_progress
        if flags.folded and not (len(fp) > cfg.fold_window and fp[-1] - fp[-1 - cfg.fold_window] >= cfg.fold_progress_px):
            return self._start_plan([BACKWARD] * self._retreat(2 * cfg.back_steps))
        if len(fp) > cfg.stuck_window and fp[-1] - fp[0] < cfg.stuck_progress_px:
            return self._start_plan([BACKWARD] * self._retreat(cfg.back_steps) + [_TRIAL])
        aligned = float(self._heading() @ self._desired(g)) >= cfg.align_cos
        near_terminal = len(spec.terminals_px) and np.min(np.linalg.norm(spec.terminals_px - tip, axis=1)) < cfg.danger_px
        if aligned and not near_terminal:
            return FORWARD
        return self._start_plan(self._rotation_plan(g))

    def _retreat(self, steps: int) -> int:
        """Backward commands for a retreat of nominally `steps`: doubled at each stall since the tip last
        gained along the path, so retries start from new states instead of cycling through the same ones."""
        n = min(steps << min(self._stalls, 8), self.config.max_back_steps)
        self._stalls += 1
        return n

    def _desired(self, g: _PathGeometry) -> np.ndarray:
        """Unit direction from the tip to the path point a little ahead of its projection."""
        tip = np.asarray(self.env.tip_px, dtype=np.float64)
        i, _ = g.project(tip)
        d = g.ahead(i, max(self.config.lookahead_px, 2.0 * g.radius[i])) - tip
        n = np.linalg.norm(d)
        return d / n if n > 1e-9 else self._heading()

    def _start_plan(self, actions: list[int]) -> int:
        self._plan.extend(actions[1:])
        self._forward_progress.clear()
        return actions[0]


def run_expert_episode(env: Any, target: str, seed: int) -> EpisodeRecord:
    """Reset a GuidewireEnv on `target` with `seed` and let the scripted expert act until the episode ends
    (frames kept: the record becomes a demonstration with `to_demo`)."""
    return rollout(env, lambda obs, info: env.expert_action(), seed=seed, options={"target": target}, keep_frames=True)
