"""The memory estimate that bounds agent sizes read from files, against agents actually built."""

from __future__ import annotations

import pytest

from gwtool.agent import AgentConfig, PrioritizedReplay, RainbowAgent
from gwtool.agent.footprint import REPLAY_SLOT_OVERHEAD, check_fits, network_weights
from gwtool.machine import memory_bytes


@pytest.mark.parametrize("hidden, atoms", [(32, 51), (512, 51), (64, 11)])
def test_network_weights_are_the_networks_parameters(hidden, atoms):
    cfg = AgentConfig(hidden=hidden, atoms=atoms, buffer_size=100)
    agent = RainbowAgent(cfg, with_replay=False)
    assert network_weights(cfg, (4, 84, 84), 3) == sum(p.numel() for p in agent.online.parameters())


def test_replay_bytes_per_slot_cover_the_replays_arrays():
    replay = PrioritizedReplay.from_config(AgentConfig(buffer_size=1000))
    arrays = [replay.frames, replay.action, replay.reward, replay.terminated, replay.truncated, replay.demo,
              replay.active, replay.prev, replay.next, replay.episode]
    held = sum(a.nbytes for a in arrays) + replay.tree.leaves().nbytes + replay.demo_tree.leaves().nbytes
    assert held <= 1000 * (84 * 84 + REPLAY_SLOT_OVERHEAD) <= 1.1 * held


def test_sizes_beyond_the_machine_are_refused_before_allocation():
    check_fits(AgentConfig(), (4, 84, 84), 3, with_replay=True)  # the paper's agent fits
    slots = memory_bytes() // (84 * 84)  # frames alone would fill the memory
    with pytest.raises(ValueError, match=f"buffer_size {slots} needs about .* for the replay; this machine has"):
        check_fits(AgentConfig(buffer_size=slots), (4, 84, 84), 3, with_replay=True)
    check_fits(AgentConfig(buffer_size=slots), (4, 84, 84), 3, with_replay=False)  # model.pt: no replay
