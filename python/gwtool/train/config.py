"""RunConfig: everything that defines one training run, with the paper's defaults, validated from YAML.

Defaults follow Kweon et al. (1000 episodes per stage, 500-step limit, an initial replay fill of
10,000 transitions by weighted random action 0.4/0.2/0.4, Table 1). Learner hyper-parameters live in
`agent` (overrides of gwtool.agent.AgentConfig, Table A1) and environment settings in `env`
(overrides of gwtool.env.EnvConfig). Precedence when building a run: preset < YAML < CLI options.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from gwtool.errors import GwtoolError
from gwtool.runs.folder import config_text
from gwtool.userfile import read_yaml_mapping, validation_message

Stage = Literal["proximal", "medial", "distal"]
FillMethod = Literal["wra", "policy", "mixed"]

# Weighted random action probabilities (forward, backward, rotate), Table 1.
WRA_DEFAULT = (0.4, 0.2, 0.4)
WRA_DISTAL = (0.6, 0.2, 0.2)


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
        if min(v) < 0 or abs(sum(v) - 1.0) > 1e-6:
            raise ValueError(f"must be three non-negative probabilities summing to 1, got {list(v)}")
        return v

    @model_validator(mode="after")
    def _zones(self) -> "FillConfig":
        if self.method == "mixed" and not self.policy_zones:
            raise ValueError("fill method 'mixed' needs policy_zones (zones where the initial policy acts)")
        return self


class RunConfig(BaseModel):
    """One training run: phantom, stage, preset composition, fill, episodes, seed and overrides."""

    model_config = ConfigDict(extra="forbid")

    model: str = "custom"  # experiment name (Table 1 "Model": P1..D2); runs of one model are seeds
    preset: str | None = None
    phantom: str = "lad2d"
    stage: Stage = "proximal"
    targets: list[str] | None = None  # None: the phantom's targets of `stage`
    episodes: int = Field(1000, ge=1)  # paper: 1000 episodes per training run
    max_steps: int = Field(500, ge=1)  # paper: success = goal within 500 steps
    seed: int = 0
    fill: FillConfig = Field(default_factory=FillConfig)
    init: str | None = None  # model.pt to initialise from (transfer learning, TR)
    reset_head: bool = False  # re-initialise the final layer after loading `init` (weight initialisation, WI)
    demos: str | None = None  # folder of demonstration episodes (DQfD, HD)
    checkpoint_every: int = Field(50, ge=1)  # episodes between resumable checkpoints
    trajectory_every: int = Field(10, ge=1)  # write the tip trajectory of every k-th episode
    log_every: int = Field(100, ge=1)  # updates averaged into one TensorBoard point of the loss terms
    threads: int = Field(1, ge=1)  # torch intra-op threads (two collapse on a busy 2-core CPU)
    env_id: str = "gwtool/Guidewire-v0"
    env: dict[str, Any] = Field(default_factory=dict)  # gwtool.env.EnvConfig overrides (or kwargs of env_id)
    agent: dict[str, Any] = Field(default_factory=dict)  # gwtool.agent.AgentConfig overrides
    gwtool_version: str | None = None  # written by the run (config.yaml), informational

    @model_validator(mode="after")
    def _consistency(self) -> "RunConfig":
        if self.reset_head and not self.init:
            raise ValueError("reset_head needs init (a model to transfer from)")
        if self.fill.method in ("policy", "mixed") and not self.init:
            raise ValueError(f"fill method '{self.fill.method}' acts with a transferred policy and needs init")
        return self

    @property
    def guidewire(self) -> bool:
        """True when the environment is GuidewireEnv (phantom, stage and targets apply)."""
        return self.env_id == "gwtool/Guidewire-v0"

    def to_dict(self) -> dict[str, Any]:
        """Plain, YAML-ready dict."""
        return self.model_dump(mode="json")


def validate_config(data: dict[str, Any], source: object | None = None) -> RunConfig:
    """Validate a dict into a RunConfig; errors name `source` and every offending field."""
    try:
        return RunConfig.model_validate(data)
    except ValidationError as exc:
        raise GwtoolError(f"invalid run config: {validation_message(exc)}", source) from None


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a run config YAML mapping; an unreadable or malformed file raises GwtoolError naming it."""
    return read_yaml_mapping(path, "config")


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
