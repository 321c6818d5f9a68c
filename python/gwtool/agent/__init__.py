"""Rainbow + DQfD learner: network, prioritised replay, loss and the RainbowAgent API."""

from gwtool.agent.agent import RainbowAgent, read_checkpoint, resolve_device
from gwtool.agent.config import AgentConfig
from gwtool.agent.network import ARCHITECTURE, RainbowNetwork
from gwtool.agent.replay import PrioritizedReplay, ReplayBatch
from gwtool.agent.update import bf16_supported

__all__ = [
    "ARCHITECTURE",
    "AgentConfig",
    "PrioritizedReplay",
    "RainbowAgent",
    "RainbowNetwork",
    "ReplayBatch",
    "bf16_supported",
    "read_checkpoint",
    "resolve_device",
]
