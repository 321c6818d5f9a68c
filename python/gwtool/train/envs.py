"""The environment of a run (GuidewireEnv or any Gymnasium env with the same spaces) and tip zones.

Every episode resets the environment with a seed derived from (run seed, phase, episode index), so an
episode's randomness (goal, initial random motion) depends on nothing else: runs are reproducible and
a resumed run needs no stored environment RNG.
"""

from __future__ import annotations

from typing import Any, Callable

import gymnasium as gym
import numpy as np

import gwtool.env  # noqa: F401  (registers gwtool/Guidewire-v0)
from gwtool.errors import GwtoolError
from gwtool.train.config import N_ACTIONS, OBS_SHAPE, TaskConfig

_PHASES = {"fill": 1, "train": 2, "eval": 3}


def episode_seed(run_seed: int, phase: str, index: int) -> int:
    """Seed of one episode's reset: a hash of the run seed, the phase and the episode index."""
    return int(np.random.SeedSequence([int(run_seed) & 0xFFFFFFFF, _PHASES[phase], int(index)]).generate_state(1)[0])


def make_env(cfg: TaskConfig) -> Any:
    """Build the task's environment: GuidewireEnv with phantom, stage, targets, seed and the EnvConfig;
    another registered gwtool id (TaskConfig accepts no other) with env.max_steps as its step limit."""
    if cfg.guidewire:
        kwargs: dict[str, Any] = dict(phantom=cfg.phantom, stage=cfg.stage, targets=cfg.targets, seed=cfg.seed,
                                      config=cfg.env)  # GuidewireEnv ends its episodes at env.max_steps itself
        if cfg.backend is not None:
            kwargs.update(backend=cfg.backend, camera=cfg.camera, robot=cfg.robot)
    else:
        kwargs = {"max_episode_steps": cfg.max_steps}
    try:
        env = gym.make(cfg.env_id, **kwargs)
    except gym.error.Error as exc:
        raise GwtoolError(f"cannot make environment {cfg.env_id!r}: {exc}") from None
    check_spaces(env, cfg.env_id)
    return env


def check_spaces(env: Any, name: str) -> None:
    """The agent expects (4, 84, 84) uint8 observations and Discrete(3) actions."""
    obs, act = env.observation_space, env.action_space
    if tuple(obs.shape) != OBS_SHAPE or obs.dtype != np.uint8 or getattr(act, "n", None) != N_ACTIONS:
        raise GwtoolError(f"environment {name!r} has observations {obs} and actions {act}; need uint8 {OBS_SHAPE}, Discrete(3)")


def tip_zone(phantom: Any | None) -> Callable[[dict[str, Any]], str | None]:
    """info -> the tip's zone, for the mixed fill of Table 1 (M3, D1, D2) and trajectories: info["zone"]
    when the environment reports it, else the phantom's zone of info["tip_px"], else None."""

    def zone(info: dict[str, Any]) -> str | None:
        if "zone" in info:
            return str(info["zone"])
        if phantom is None or "tip_px" not in info:
            return None
        return phantom.zone_of(info["tip_px"])

    return zone
