"""RunConfig: everything that defines one training run, with the paper's defaults, validated from YAML.

One nested, typed config: the task (`TaskConfig`: environment id, phantom, stage, targets, seed and
`env`, the gwtool.env.EnvConfig settings), the fill, the training schedule and `agent` (the
gwtool.agent.AgentConfig, Table A1). Defaults follow Kweon et al. (1000 episodes per stage, a
500-step limit, an initial replay fill of 10,000 transitions by weighted random action 0.4/0.2/0.4,
Table 1). Precedence when building a run: preset < YAML < CLI options. `agent.seed` and
`agent.beta_steps` default to the run's seed and its planned environment steps.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from gwtool.agent.config import RETIRED as RETIRED_AGENT_SETTINGS
from gwtool.agent.config import AgentConfig
from gwtool.agent.footprint import check_fits
from gwtool.env.config import EnvConfig
from gwtool.errors import GwtoolError, validation_message
from gwtool.machine import cpu_cores
from gwtool.registration import NAMESPACE, registered_ids
from gwtool.robot.client import parse_robot_url
from gwtool.robot.config import RobotConfig
from gwtool.seeds import SEED_MAX
from gwtool.runs.folder import RunFolder, config_text, setup_relative_to
from gwtool.yamlio import read_mapping

Stage = Literal["proximal", "medial", "distal"]
FillMethod = Literal["wra", "policy", "mixed"]

# Weighted random action probabilities (forward, backward, rotate), Table 1.
WRA_DEFAULT = (0.4, 0.2, 0.4)
WRA_DISTAL = (0.6, 0.2, 0.2)
GUIDEWIRE_ENV_ID = "gwtool/Guidewire-v0"
OBS_SHAPE = (4, 84, 84)  # what the agent sees (uint8 stacked focus windows) and does (Discrete(3))
N_ACTIONS = 3
_ENV_ID = re.compile(rf"{NAMESPACE}/[A-Za-z][A-Za-z0-9_]*-v[0-9]+")
PLANNED_STEPS_PER_EPISODE = 150  # beta anneals over episodes x this (paper P2: ~165 early, ~63 late)


class FillConfig(BaseModel):
    """Initial replay fill before learning starts (Table 1): how many transitions and how they are made."""

    model_config = ConfigDict(extra="forbid")

    method: FillMethod = "wra"
    steps: int = Field(10_000, ge=0)
    wra: tuple[float, float, float] = WRA_DEFAULT
    # mixed fill: the initial (transferred) policy acts while the tip is in one of these zones, WRA elsewhere
    policy_zones: list[str] = Field(default_factory=list)

    @field_validator("wra")
    @classmethod
    def _probabilities(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if not all(math.isfinite(p) for p in v) or min(v) < 0 or abs(sum(v) - 1.0) > 1e-6:
            raise ValueError(f"must be three non-negative probabilities summing to 1, got {list(v)}")
        return v

    @model_validator(mode="after")
    def _zones(self) -> "FillConfig":
        if self.method == "mixed" and not self.policy_zones:
            raise ValueError("fill method 'mixed' needs policy_zones (zones where the initial policy acts)")
        return self


class TaskConfig(BaseModel):
    """Where an agent acts: the environment, its phantom, stage and targets, its settings and the seed of
    its episodes (shared by training and evaluation)."""

    model_config = ConfigDict(extra="forbid")

    phantom: str = "lad2d"
    stage: Stage = "proximal"
    targets: list[str] | None = None  # None: the phantom's targets of `stage`
    seed: int = Field(0, ge=0, le=SEED_MAX)
    env_id: str = GUIDEWIRE_ENV_ID
    # GuidewireEnv's settings; another environment (env_id) gets only env.max_steps, as its step limit
    env: EnvConfig = Field(default_factory=EnvConfig)
    # where GuidewireEnv's wire lives: None, the simulator; "robot://HOST:PORT" (or robot+tcp://), a robot seen
    # through `camera` (gwtool.camera.source.open_source; None: the robot's own stream) with the `robot` settings
    backend: str | None = None
    camera: str | int | None = None
    robot: RobotConfig | None = None

    @model_validator(mode="before")
    @classmethod
    def _max_steps_into_env(cls, data: Any) -> Any:
        """`max_steps` at the top level (config.yaml of older runs, a shorthand in user files) is env.max_steps."""
        if isinstance(data, dict) and "max_steps" in data:
            data = dict(data)
            env = data.get("env") or {}
            env = dataclasses.asdict(env) if isinstance(env, EnvConfig) else dict(env)
            data["env"] = {**env, "max_steps": data.pop("max_steps")}
        return data

    @field_validator("env_id")
    @classmethod
    def _gwtool_env(cls, value: str) -> str:
        """Only ids in gwtool's namespace: a `module:callable` id would make Gymnasium import and call code
        named by the file (`os:system` runs a shell command)."""
        if not _ENV_ID.fullmatch(value):
            raise ValueError(f"{value!r} is not a gwtool environment id ({NAMESPACE}/Name-vN, e.g. {GUIDEWIRE_ENV_ID}); "
                             "a config names a registered environment, never code to import")
        known = registered_ids()
        if value not in known:
            raise ValueError(f"{value!r} is not a registered environment (gwtool environments: {', '.join(known)})")
        return value

    @field_validator("backend")
    @classmethod
    def _robot_address(cls, value: str | None) -> str | None:
        if value not in (None, "sim"):
            try:
                parse_robot_url(value)
            except GwtoolError as exc:
                raise ValueError(str(exc)) from None
        return None if value == "sim" else value

    @field_validator("env", mode="before")
    @classmethod
    def _env_layout(cls, value: Any) -> Any:
        return EnvConfig.upgrade(value) if isinstance(value, dict) else value

    @property
    def guidewire(self) -> bool:
        """True when the environment is GuidewireEnv (phantom, stage and targets apply)."""
        return self.env_id == GUIDEWIRE_ENV_ID

    @property
    def max_steps(self) -> int:
        """The step limit of an episode (env.max_steps; the environment enforces it)."""
        return self.env.max_steps


class RunConfig(TaskConfig):
    """One training run: the task, preset composition, fill, episodes, transfer, demonstrations, agent."""

    model: str = "custom"  # experiment name (Table 1 "Model": P1..D2); runs of one model are seeds
    preset: str | None = None
    episodes: int = Field(1000, ge=1)  # paper: 1000 episodes per training run
    fill: FillConfig = Field(default_factory=FillConfig)
    init: str | None = None  # model.pt to initialise from (transfer learning, TR)
    reset_head: bool = False  # re-initialise the final layer after loading `init` (weight initialisation, WI)
    reset_noise: bool = False  # NoisyNet's sigma back to its initial value after loading `init` (not in the paper)
    demos: str | None = None  # folder of demonstration episodes (DQfD, HD)
    checkpoint_every: int = Field(50, ge=1)  # episodes between resumable checkpoints
    trajectory_every: int = Field(10, ge=1)  # write the tip trajectory of every k-th episode
    log_every: int = Field(100, ge=1)  # updates averaged into one TensorBoard point of the loss terms
    threads: int = Field(1, ge=1)  # torch intra-op threads, at most the cores (two collapse on a busy 2-core CPU)
    agent: AgentConfig = Field(default_factory=AgentConfig)
    gwtool_version: str | None = None  # written by the run (config.yaml), informational

    @model_validator(mode="before")
    @classmethod
    def _planned_agent(cls, data: Any) -> Any:
        """Agent settings the file does not give: the run's seed and beta over the run's planned steps (settings
        earlier versions wrote and the update steps now decide, e.g. fused_step, are dropped)."""
        if not isinstance(data, dict) or isinstance(data.get("agent"), AgentConfig):
            return data
        agent = {k: v for k, v in dict(data.get("agent") or {}).items() if k not in RETIRED_AGENT_SETTINGS}
        unknown = sorted(set(agent) - {f.name for f in dataclasses.fields(AgentConfig)})
        if unknown:
            raise ValueError(f"invalid field agent.{unknown[0]}: unknown agent setting "
                             f"(known: {', '.join(f.name for f in dataclasses.fields(AgentConfig))})")
        fill = data.get("fill") or {}
        fill_steps = fill.steps if isinstance(fill, FillConfig) else fill.get("steps", FillConfig().steps)
        episodes = data.get("episodes", cls.model_fields["episodes"].default)
        agent.setdefault("seed", data.get("seed", 0))
        if isinstance(fill_steps, int) and isinstance(episodes, int):
            agent.setdefault("beta_steps", fill_steps + PLANNED_STEPS_PER_EPISODE * episodes)
        return {**data, "agent": agent}

    @field_validator("threads")
    @classmethod
    def _threads_of_this_machine(cls, value: int) -> int:
        if value > cpu_cores():
            raise ValueError(f"{value} threads, but this machine gives this process {cpu_cores()} CPU cores")
        return value

    @field_validator("agent")
    @classmethod
    def _agent_fits_this_machine(cls, value: AgentConfig) -> AgentConfig:
        check_fits(value, OBS_SHAPE, N_ACTIONS, with_replay=True)
        return value

    @model_validator(mode="after")
    def _consistency(self) -> "RunConfig":
        if self.reset_head and not self.init:
            raise ValueError("reset_head needs init (a model to transfer from)")
        if self.reset_noise and not self.init:
            raise ValueError("reset_noise needs init (a model to transfer from)")
        if self.fill.method in ("policy", "mixed") and not self.init:
            raise ValueError(f"fill method '{self.fill.method}' acts with a transferred policy and needs init")
        return self

    def to_dict(self) -> dict[str, Any]:
        """Plain, YAML-ready dict in config.yaml's order (the run's identity first, env and agent settings last)."""
        data = self.model_dump(mode="json")
        return {k: data[k] for k in sorted(data, key=lambda k: _YAML_ORDER.index(k) if k in _YAML_ORDER else 99)}


_YAML_ORDER = ("model", "preset", "phantom", "stage", "targets", "episodes", "seed", "fill", "init", "reset_head",
               "reset_noise", "demos", "checkpoint_every", "trajectory_every", "log_every", "threads", "env_id", "env",
               "backend", "camera", "robot", "agent", "gwtool_version")


def validate_config(data: dict[str, Any], source: object | None = None, kind: type[TaskConfig] = RunConfig):
    """Validate a dict into a RunConfig (or another `kind` of config); errors name `source` and the bad field."""
    try:
        return kind.model_validate(data)
    except ValidationError as exc:
        raise GwtoolError(validation_message(exc), source) from None
    except GwtoolError as exc:  # AgentConfig's own consistency checks
        raise GwtoolError(f"invalid field agent: {exc}", source) from None


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a run config YAML mapping; an unreadable or malformed file raises GwtoolError naming it. A relative
    set-up file (env.setup) is read from the config file's folder, not the working directory."""
    return setup_relative_to(read_mapping(path, "config"), Path(path).parent)


def load_run_config(folder: RunFolder) -> RunConfig:
    """A run folder's config.yaml, validated, with the run's stored set-up named from the folder."""
    return validate_config(folder.resolve_setup(folder.read_config()), folder.config)


def load_config(path: str | Path) -> RunConfig:
    """Load and validate a run config YAML."""
    return validate_config(read_yaml(path), path)


def dump_config(cfg: RunConfig) -> str:
    """The YAML text of a config (what RUN/config.yaml holds)."""
    return config_text(cfg.to_dict())


def merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """Recursive dict merge (override wins); used for preset < YAML < CLI precedence."""
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out
