"""Gymnasium environment for guidewire navigation: `gymnasium.make("gwtool/Guidewire-v0", phantom="lad2d", ...)`."""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from gwtool.env.actions import ACTION_NAMES, Action, RollerDrive
from gwtool.env.config import EnvConfig
from gwtool.env.env import GuidewireEnv
from gwtool.env.task import StepOutcome, TaskSpec, TaskTracker

ENV_ID = "gwtool/Guidewire-v0"

if ENV_ID not in registry:
    # No TimeLimit wrapper: the env ends episodes at max_steps itself, with terminal_reason "max_steps".
    register(id=ENV_ID, entry_point="gwtool.env.env:GuidewireEnv")

__all__ = [
    "ACTION_NAMES", "Action", "ENV_ID", "EnvConfig", "GuidewireEnv", "RollerDrive", "StepOutcome", "TaskSpec", "TaskTracker",
]
