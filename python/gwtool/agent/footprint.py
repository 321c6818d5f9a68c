"""The memory an agent of an AgentConfig takes: its replay memory and its networks with optimiser state.

Used to refuse a config (from a run config or a checkpoint) that this machine cannot hold before any
of it is allocated. The replay keeps one (H, W) uint8 frame per slot plus its links, flags and two
sum-tree leaves; a checkpoint write holds a second copy of it. Each network weight is held by the
online and target networks, its gradient and two Adam moments (plus noise buffers and bf16 copies).
"""

from __future__ import annotations

import math

from gwtool.agent.config import AgentConfig
from gwtool.agent.network import conv_output_size
from gwtool.machine import format_bytes, memory_bytes

REPLAY_SLOT_OVERHEAD = 8 + 4 + 4 + 3 * 8 + 4 * 8  # action, reward, 4 flags, prev/next/episode, 2 sum trees
WEIGHT_COPIES = 8  # online + target + gradient + 2 Adam moments, with noise buffers and bf16 copies


def network_weights(config: AgentConfig, obs_shape: tuple[int, int, int], n_actions: int) -> int:
    """Parameters of the dueling noisy network (mu and sigma of every noisy weight and bias)."""
    stack, size = obs_shape[0], obs_shape[1]
    conv = 32 * stack * 8 * 8 + 32 + 64 * 32 * 4 * 4 + 64 + 64 * 64 * 3 * 3 + 64
    flat = 64 * conv_output_size(size) ** 2
    h, a = config.hidden, config.atoms
    noisy = lambda n_in, n_out: 2 * (n_in * n_out + n_out)  # noqa: E731
    return conv + 2 * noisy(flat, h) + noisy(h, a) + noisy(h, n_actions * a)


def agent_bytes(config: AgentConfig, obs_shape: tuple[int, int, int], n_actions: int, with_replay: bool) -> dict:
    """Bytes of the replay (twice: a checkpoint write copies it), the networks and one batch of observations."""
    frame = math.prod(obs_shape[1:])
    out = {
        "networks": 4 * WEIGHT_COPIES * network_weights(config, obs_shape, n_actions),
        # obs, next obs at 1 and n steps, as uint8 and as float activations of the first layer
        "batch": config.batch_size * 3 * math.prod(obs_shape) * (1 + 4 + 4 * 32 / 16),
    }
    if with_replay:
        out["replay"] = 2 * config.buffer_size * (frame + REPLAY_SLOT_OVERHEAD)
    return out


def check_fits(config: AgentConfig, obs_shape: tuple[int, int, int], n_actions: int, with_replay: bool) -> None:
    """ValueError naming the setting when the agent would not fit this machine's memory."""
    need = agent_bytes(config, obs_shape, n_actions, with_replay)
    have = memory_bytes()
    if sum(need.values()) <= have:
        return
    part = max(need, key=need.get)
    setting = {"replay": f"buffer_size {config.buffer_size}", "batch": f"batch_size {config.batch_size}",
               "networks": f"hidden {config.hidden} / atoms {config.atoms}"}[part]
    raise ValueError(f"{setting} needs about {format_bytes(need[part])} of memory for the {part}; this machine has "
                     f"{format_bytes(have)}")
