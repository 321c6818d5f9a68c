"""The navigation task: goal, subgoals and terminal signals of one target, and the paper's rewards.

Paper "State"/"Rewards": subgoals lie on the path to the target (first at bifurcations, then every
20 px); terminal signals lie near the entrances of branches that do not lead to the target. Each
step costs -0.001; a step that reaches a subgoal or the goal costs 0; reaching a terminal signal
gives -0.5 and ends the episode; reaching the goal is success and ends the episode.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gwtool.env.config import EnvConfig

GOAL = "goal"
TERMINAL_SIGNAL = "terminal_signal"
MAX_STEPS = "max_steps"
SIM_ERROR = "sim_error"


@dataclass(frozen=True)
class TaskSpec:
    """Geometry of one target in phantom pixels (x, y): the goal, ordered subgoals, terminals and radii."""

    name: str
    goal_px: np.ndarray
    subgoals_px: np.ndarray
    terminals_px: np.ndarray
    goal_radius_px: float
    subgoal_radius_px: float
    terminal_radius_px: float
    path_px: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    @classmethod
    def from_target(cls, name: str, target, config: EnvConfig | None = None) -> "TaskSpec":
        """From a phantom Target, with radii overridden by the config where it sets them."""
        cfg = config or EnvConfig()

        def pts(a) -> np.ndarray:
            return np.asarray(a, dtype=np.float64).reshape(-1, 2)

        return cls(
            name=name,
            goal_px=np.asarray(target.position_px, dtype=np.float64).reshape(2),
            subgoals_px=pts(target.subgoals_px),
            terminals_px=pts(target.terminals_px),
            goal_radius_px=float(cfg.goal_radius_px or target.goal_radius_px),
            subgoal_radius_px=float(cfg.subgoal_radius_px or target.subgoal_radius_px),
            terminal_radius_px=float(cfg.terminal_radius_px or target.terminal_radius_px),
            path_px=pts(target.path_px),
        )


@dataclass(frozen=True)
class StepOutcome:
    """What one step achieved: reward, newly reached subgoals, and whether it ended at the goal or a terminal."""

    reward: float
    new_subgoals: int
    goal: bool
    terminal: bool

    @property
    def terminated(self) -> bool:
        return self.goal or self.terminal

    @property
    def reason(self) -> str:
        return GOAL if self.goal else TERMINAL_SIGNAL if self.terminal else ""


class TaskTracker:
    """Per-episode progress on a TaskSpec; `update(tip_px)` after each step gives the StepOutcome."""

    def __init__(self, spec: TaskSpec, config: EnvConfig | None = None) -> None:
        self.config = config or EnvConfig()
        self.spec = spec
        self.reached = np.zeros(len(spec.subgoals_px), dtype=bool)

    def reset(self, spec: TaskSpec | None = None) -> None:
        """Start an episode (optionally on another target): no subgoal reached."""
        if spec is not None:
            self.spec = spec
        self.reached = np.zeros(len(self.spec.subgoals_px), dtype=bool)

    @property
    def subgoals_reached(self) -> int:
        return int(self.reached.sum())

    @property
    def remaining_subgoals_px(self) -> np.ndarray:
        """Subgoals not yet reached (the ones drawn in the state)."""
        return self.spec.subgoals_px[~self.reached]

    def mark(self, tip_px) -> int:
        """Mark subgoals within reach of the tip; returns how many were newly reached.

        Subgoals are ordered along the path, so reaching subgoal k also retires every earlier one
        (the tip cannot have got there without passing them; it may have passed just outside a radius).
        """
        sg = self.spec.subgoals_px
        if len(sg) == 0:
            return 0
        d2 = np.sum((sg - tip_px) ** 2, axis=1)
        hit = np.flatnonzero((d2 <= self.spec.subgoal_radius_px**2) & ~self.reached)
        if len(hit) == 0:
            return 0
        before = self.subgoals_reached
        self.reached[: hit.max() + 1] = True
        return self.subgoals_reached - before

    def update(self, tip_px) -> StepOutcome:
        """Score the tip position after a step (paper "Rewards")."""
        tip = np.asarray(tip_px, dtype=np.float64).reshape(2)
        cfg, spec = self.config, self.spec
        new = self.mark(tip)
        gx, gy = spec.goal_px
        goal = (tip[0] - gx) ** 2 + (tip[1] - gy) ** 2 <= spec.goal_radius_px**2
        terminal = False
        if not goal and len(spec.terminals_px):
            d2 = np.sum((spec.terminals_px - tip) ** 2, axis=1)
            terminal = bool(d2.min() <= spec.terminal_radius_px**2)
        if goal:
            reward = cfg.goal_reward
        elif terminal:
            reward = cfg.terminal_reward
        elif new:
            reward = cfg.subgoal_reward
        else:
            reward = cfg.step_reward
        return StepOutcome(reward=float(reward), new_subgoals=new, goal=bool(goal), terminal=terminal)
