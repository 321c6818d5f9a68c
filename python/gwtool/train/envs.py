"""The environment of a run (GuidewireEnv or any Gymnasium env with the same spaces) and tip zones.

Every episode resets the environment with a seed derived from (run seed, phase, episode index), so an
episode's randomness (goal, initial random motion) depends on nothing else: runs are reproducible and
a resumed run needs no stored environment RNG.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from gwtool.errors import GwtoolError
from gwtool.train.config import RunConfig

OBS_SHAPE = (4, 84, 84)
N_ACTIONS = 3
_PHASES = {"fill": 1, "train": 2, "eval": 3}


def episode_seed(run_seed: int, phase: str, index: int) -> int:
    """Seed of one episode's reset: a hash of the run seed, the phase and the episode index."""
    return int(np.random.SeedSequence([int(run_seed) & 0xFFFFFFFF, _PHASES[phase], int(index)]).generate_state(1)[0])


def make_env(cfg: RunConfig) -> Any:
    """Build the run's environment: GuidewireEnv gets phantom, stage, targets and EnvConfig overrides;
    another env_id ("module:Class" or a registered Gymnasium id) gets `cfg.env` as keyword arguments."""
    import gymnasium as gym

    if cfg.guidewire:
        import gwtool.env  # noqa: F401  (registers gwtool/Guidewire-v0)

        kwargs: dict[str, Any] = dict(phantom=cfg.phantom, stage=cfg.stage, targets=cfg.targets,
                                      max_steps=cfg.max_steps, seed=cfg.seed, config=dict(cfg.env) or None)
    else:
        kwargs = dict(cfg.env)
    if ":" in cfg.env_id:
        import importlib

        module, _, name = cfg.env_id.partition(":")
        try:
            env_class = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError) as exc:
            raise GwtoolError(f"cannot find environment class {cfg.env_id!r}: {exc}") from None
        env = env_class(**kwargs)
        if not cfg.guidewire:
            env = gym.wrappers.TimeLimit(env, cfg.max_steps)
    else:
        limit = {} if cfg.guidewire else {"max_episode_steps": cfg.max_steps}  # GuidewireEnv ends at max_steps itself
        try:
            env = gym.make(cfg.env_id, **kwargs, **limit)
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
