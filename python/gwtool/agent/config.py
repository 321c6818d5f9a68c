"""AgentConfig: every learner hyper-parameter, defaulting to the paper's Table A1 and the authors' setup."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

from gwtool.errors import GwtoolError

PRECISIONS = ("fp32", "bf16")
UPDATE_STEPS = ("auto", "plain", "fp32", "bf16")
# settings of earlier versions that the update steps now decide; ignored when read from old checkpoints
RETIRED = ("channels_last", "fused_step")


@dataclass
class AgentConfig:
    """Rainbow + DQfD settings (Table A1; n = 10 and the 1:1 loss weights from the authors' release)."""

    # network (Rainbow, dueling C51 with noisy layers)
    hidden: int = 512
    noisy_std: float = 0.5
    atoms: int = 51
    v_min: float = -2.0
    v_max: float = 0.0
    # returns
    gamma: float = 0.99
    n_step: int = 10
    one_step_weight: float = 1.0
    n_step_weight: float = 1.0
    # replay (prioritised)
    buffer_size: int = 100_000
    batch_size: int = 32
    alpha: float = 0.4
    beta0: float = 0.6
    beta_steps: int = 150_000  # planned environment steps over which beta anneals to 1
    priority_eps_agent: float = 1e-3
    priority_eps_demo: float = 1.0
    # optimisation
    lr: float = 1e-4
    weight_decay: float = 1e-5  # the only L2 term (DQfD's lambda_3 is Adam's weight decay)
    adam_eps: float = 1e-8
    grad_clip: float = 10.0
    tau: float = 0.005
    update_every: int = 4
    # DQfD
    margin: float = 0.8
    margin_weight: float = 1.0
    pretrain_steps: int = 1000
    # execution (how the update runs, not what it computes: gwtool.agent.update)
    update_step: str = "auto"  # "auto" (fastest native step of this CPU), "plain" (the reference), "fp32", "bf16"
    precision: str = "bf16"  # "fp32" keeps "auto" off bf16 even on CPUs with native bf16 (AMX, AVX-512-bf16)
    parallel_target: bool = False  # fast steps: the target net's forward on a helper thread, overlapping the online passes
    seed: int = 0

    def __post_init__(self) -> None:
        problems = []
        if self.update_step not in UPDATE_STEPS:
            problems.append(f"update_step must be one of {UPDATE_STEPS}, got {self.update_step!r}")
        if self.precision not in PRECISIONS:
            problems.append(f"precision must be one of {PRECISIONS}, got {self.precision!r}")
        if not self.v_min < self.v_max:
            problems.append("v_min must be below v_max")
        if self.atoms < 2:
            problems.append("atoms must be at least 2")
        if self.n_step < 1:
            problems.append("n_step must be at least 1")
        if not 0.0 < self.gamma <= 1.0:
            problems.append("gamma must be in (0, 1]")
        if not 0.0 < self.tau <= 1.0:
            problems.append("tau must be in (0, 1]")
        if self.batch_size < 1 or self.buffer_size < 2:
            problems.append("batch_size and buffer_size must be positive")
        if problems:
            raise GwtoolError("invalid agent config: " + "; ".join(problems))

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (for config.yaml and checkpoint metadata)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], path: object | None = None) -> "AgentConfig":
        """Build from a dict, rejecting unknown keys with a clear error (retired ones are dropped)."""
        known = {f.name for f in fields(cls)}
        data = {k: v for k, v in data.items() if k not in RETIRED}
        unknown = sorted(set(data) - known)
        if unknown:
            raise GwtoolError(f"unknown agent config keys: {', '.join(unknown)}", path)
        try:
            return cls(**data)
        except TypeError as exc:
            raise GwtoolError(f"invalid agent config: {exc}", path) from None
