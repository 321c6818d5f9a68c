"""Update steps: interchangeable implementations of one Rainbow + DQfD gradient step.

`plain` is the paper's update written plainly (the reference); `fp32` and `bf16` compute the same
update faster and are tested against it. `AgentConfig.update_step` picks one; "auto" takes the fastest
this CPU runs natively: bf16 on CPUs with native bf16 matrix units (unless `precision` is "fp32"),
float32 otherwise. A step that is asked for but not native here falls back to fp32 with a warning.
"""

from __future__ import annotations

import logging

import torch

from gwtool.agent.config import AgentConfig
from gwtool.agent.network import RainbowNetwork
from gwtool.agent.update.bf16 import Bf16Step
from gwtool.agent.update.fp32 import Fp32Step
from gwtool.agent.update.plain import PlainStep

log = logging.getLogger(__name__)

STEPS: dict[str, type[PlainStep]] = {"plain": PlainStep, "fp32": Fp32Step, "bf16": Bf16Step}


def bf16_supported() -> bool:
    """Whether this CPU runs bf16 matrix products natively (AVX-512-bf16 / AMX)."""
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False


def choose_step(config: AgentConfig, device_type: str = "cpu") -> str:
    """The step name `config.update_step` resolves to on this CPU (bf16 is a CPU path: fp32 on a GPU)."""
    name = config.update_step
    if device_type != "cpu":
        return "plain" if name == "plain" else "fp32"
    if name == "auto":
        return "bf16" if config.precision == "bf16" and bf16_supported() else "fp32"
    if name == "bf16" and not bf16_supported():
        log.warning("update_step 'bf16' needs native bf16 (AMX or AVX-512-bf16), which this CPU lacks; using 'fp32'")
        return "fp32"
    return name


def make_step(
    config: AgentConfig,
    online: RainbowNetwork,
    target: RainbowNetwork,
    optimizer: torch.optim.Optimizer,
    z: torch.Tensor,
) -> PlainStep:
    """The update step chosen for this config and CPU, bound to the agent's networks and optimiser."""
    return STEPS[choose_step(config, z.device.type)](online, target, optimizer, config, z)


__all__ = ["STEPS", "Bf16Step", "Fp32Step", "PlainStep", "bf16_supported", "choose_step", "make_step"]
