"""One episode loop for training, evaluation, the scripted expert and the recorder.

`rollout(env, actor, on_step)` runs an episode from its reset to its end; the recorder, where a
person sends one command at a time, adds each command to an `EpisodeRecord` the same way. The
record of an episode gives its episodes.csv row (`row`), its trajectory file (`trajectory`) and
its demonstration file (`to_demo`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from gwtool.demo.format import DemoEpisode
from gwtool.runs.trajectories import Trajectory

Actor = Callable[[np.ndarray, dict[str, Any]], int]
OPERATOR_ABORT = "operator-abort"  # terminal_reason of an episode the operator ended


@dataclass(frozen=True)
class Step:
    """One transition as the environment returned it (terminated wins when both flags are set)."""

    action: int
    obs: np.ndarray
    reward: float
    terminated: bool
    truncated: bool
    info: dict[str, Any]

    @property
    def done(self) -> bool:
        return self.terminated or self.truncated


class EpisodeRecord:
    """What happened in one episode from its reset on: actions, rewards, tip positions, zones, frames.

    `frames` (the newest observation frame after the reset and after each step) are kept only with
    `keep_frames` (demonstrations need them; training has them in its replay). `key_times` are the
    seconds from the episode's start at which each command was issued: the simulated time unless
    the caller gives the wall-clock time (the recorder).
    """

    def __init__(self, obs: np.ndarray, info: dict[str, Any], seed: int | None = None, keep_frames: bool = False,
                 zone_of: Callable[[dict[str, Any]], str | None] | None = None) -> None:
        self.seed = seed
        self.target = str(info.get("goal", ""))
        self.frames: list[np.ndarray] | None = [_frame(obs)] if keep_frames else None
        self.tip_px: list[np.ndarray] | None = [_tip(info)] if "tip_px" in info else None
        self.zone_of = zone_of
        self.zones: list[str] | None = [zone_of(info) or ""] if zone_of is not None else None
        self.actions: list[int] = []
        self.rewards: list[float] = []
        self.key_times: list[float] = []
        self.total_reward = 0.0
        self.max_wall_force = 0.0
        self.env_wall_time_s = 0.0  # sum of the env's own info["wall_time_s"] (physics and rendering)
        self.sim_time_s = 0.0
        self.terminated = False
        self.truncated = False
        self.info = info

    def add(self, action: int, obs: np.ndarray, reward: float, terminated: bool, truncated: bool,
            info: dict[str, Any], key_time: float | None = None) -> Step:
        """Record one env.step (its return values in order); returns the step."""
        terminated = bool(terminated)
        step = Step(int(action), obs, float(reward), terminated, bool(truncated) and not terminated, info)
        self.key_times.append(self.sim_time_s if key_time is None else float(key_time))
        self.sim_time_s += float(info.get("sim_time_s", 0.0))
        self.actions.append(step.action)
        self.rewards.append(step.reward)
        self.total_reward += step.reward
        self.max_wall_force = max(self.max_wall_force, float(info.get("max_wall_force", 0.0)))
        self.env_wall_time_s += float(info.get("wall_time_s", 0.0))
        if self.frames is not None:
            self.frames.append(_frame(obs))
        if self.tip_px is not None:
            self.tip_px.append(_tip(info))
        if self.zones is not None:
            self.zones.append(self.zone_of(info) or "")
        self.terminated, self.truncated, self.info = step.terminated, step.truncated, info
        return step

    @property
    def steps(self) -> int:
        return len(self.actions)

    @property
    def done(self) -> bool:
        return self.terminated or self.truncated

    @property
    def success(self) -> bool:
        return bool(self.info.get("success", False))

    @property
    def terminal_reason(self) -> str:
        """The env's reason ("goal", "max_steps", ...), or "truncated" from an env that names none."""
        return str(self.info.get("terminal_reason", "")) or ("truncated" if self.truncated else "")

    @property
    def operating_time_s(self) -> float:
        """Simulated seconds of the episode (the paper's operating time)."""
        return float(self.info.get("episode_sim_time_s", 0.0))

    def row(self, episode: int, wall_time_s: float) -> dict[str, Any]:
        """The episodes.csv row (gwtool.runs.EPISODE_COLUMNS); `wall_time_s` as the caller measured it."""
        return {
            "episode": episode,
            "target": str(self.info.get("goal", "")),
            "success": self.success,
            "steps": self.steps,
            "operating_time_s": self.operating_time_s,
            "wall_time_s": float(wall_time_s),
            "total_reward": self.total_reward,
            "max_wall_force_n": self.max_wall_force,
            "terminal_reason": self.terminal_reason,
        }

    def trajectory(self) -> Trajectory | None:
        """The tip trajectory (None when the environment reports no tip position)."""
        if self.tip_px is None:
            return None
        zones = self.zones if self.zones is not None and any(self.zones) else None
        return Trajectory(None, np.stack(self.tip_px), np.asarray(self.actions), str(self.info.get("goal", "")), zones)

    def to_demo(self, phantom: Any, source: str, operator: str = "", aborted: bool = False,
                extra: dict[str, Any] | None = None) -> DemoEpisode:
        """The episode as a demonstration (gwtool.demo.format); `aborted`: ended by the operator, not the env."""
        if self.frames is None:
            raise ValueError("a demonstration needs the frames: record the episode with keep_frames=True")
        return DemoEpisode(
            frames=np.stack(self.frames),
            actions=np.asarray(self.actions, dtype=np.int64),
            rewards=np.asarray(self.rewards, dtype=np.float32),
            tip_px=np.stack(self.tip_px),
            key_times=np.asarray(self.key_times, dtype=np.float64),
            target=self.target,
            source=source,
            phantom=str(phantom.id),
            phantom_hash=str(phantom.hash),
            success=self.success and not aborted,
            terminated=self.terminated and not aborted,
            truncated=self.truncated and not aborted,
            aborted=aborted,
            terminal_reason=OPERATOR_ABORT if aborted else str(self.info.get("terminal_reason", "")),
            operator=operator,
            seed=self.seed,
            extra=dict(extra or {}),
        )


def _frame(obs: np.ndarray) -> np.ndarray:
    """The newest frame of a stacked observation (a copy, so the record does not hold the stack)."""
    return np.array(obs[-1], dtype=np.uint8)


def _tip(info: dict[str, Any]) -> np.ndarray:
    return np.asarray(info["tip_px"], dtype=np.float32)


def rollout(env: Any, actor: Actor, on_step: Callable[[Step, EpisodeRecord], bool] | None = None, *,
            seed: int | None = None, options: dict[str, Any] | None = None,
            on_reset: Callable[[np.ndarray, dict[str, Any]], None] | None = None, keep_frames: bool = False,
            zone_of: Callable[[dict[str, Any]], str | None] | None = None) -> EpisodeRecord:
    """Reset `env` (seed, options) and step it with `actor(obs, info)` until the episode ends.

    `on_reset(obs, info)` runs after the reset; `on_step(step, record)` after each recorded step, and
    returning True ends the episode there (a budget cut). The environment owns the step limit.
    """
    obs, info = env.reset(seed=seed, options=options)
    record = EpisodeRecord(obs, info, seed=seed, keep_frames=keep_frames, zone_of=zone_of)
    if on_reset is not None:
        on_reset(obs, info)
    while not record.done:
        action = actor(obs, info)
        step = record.add(action, *env.step(action))
        obs, info = step.obs, step.info
        if on_step is not None and on_step(step, record):
            break
    return record
