"""Gymnasium environment for guidewire navigation: `gymnasium.make("gwtool/Guidewire-v0", phantom="lad2d", ...)`."""

from __future__ import annotations

from gwtool.env.actions import ACTION_NAMES, Action, RollerDrive
from gwtool.env.config import EnvConfig
from gwtool.env.env import GuidewireEnv
from gwtool.env.task import StepOutcome, TaskSpec, TaskTracker
from gwtool.registration import register_envs

ENV_ID = "gwtool/Guidewire-v0"

register_envs()  # Gymnasium is loaded by now (env.py imports it); `import gwtool` alone registers too

__all__ = [
    "ACTION_NAMES", "Action", "ENV_ID", "EnvConfig", "GuidewireEnv", "RollerDrive", "StepOutcome", "TaskSpec", "TaskTracker",
]
