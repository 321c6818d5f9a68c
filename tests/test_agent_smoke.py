"""Smoke test: 50 updates on mixed agent + demonstration data, and checkpoint round trips."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from gwtool.agent import AgentConfig, RainbowAgent
from gwtool.errors import GwtoolError

torch.set_num_threads(1)


def _fill(agent: RainbowAgent, rng: np.random.Generator, episodes: int = 4, steps: int = 40) -> None:
    r = agent.replay
    for ep in range(episodes):
        r.start_episode(rng.integers(0, 255, (84, 84), dtype=np.uint8))
        for t in range(steps):
            last = t == steps - 1
            r.add(int(rng.integers(3)), -0.001, rng.integers(0, 255, (84, 84), dtype=np.uint8), last and ep % 2 == 0, last and ep % 2 == 1)
    frames = rng.integers(0, 255, (31, 84, 84), dtype=np.uint8)
    r.add_demo_episode(frames, rng.integers(0, 3, 30), np.full(30, -0.001), True, False)


def test_fifty_updates_change_weights_and_stay_finite():
    agent = RainbowAgent(AgentConfig(buffer_size=2000, seed=3))
    _fill(agent, np.random.default_rng(0))
    before = agent.online.adv_hidden.weight_mu.detach().clone()
    logs = [agent.update() for _ in range(50)]
    for key in ("loss", "ce_1", "ce_n", "margin", "mean_q", "priority", "grad_norm"):
        assert all(math.isfinite(l[key]) for l in logs), key
    assert any(l["margin"] > 0 for l in logs)  # demonstration rows were sampled and got the margin term
    assert agent.updates == 50
    assert not torch.equal(before, agent.online.adv_hidden.weight_mu)
    assert all(0.6 <= l["beta"] <= 1.0 for l in logs)


def test_checkpoint_round_trip_resumes_identically(tmp_path):
    cfg = AgentConfig(buffer_size=2000, seed=5)
    agent = RainbowAgent(cfg)
    _fill(agent, np.random.default_rng(1))
    for _ in range(3):
        agent.update()
    path = agent.save(tmp_path / "ckpt.pt", extra={"stage": "proximal"}, include_replay=True)
    clone = RainbowAgent.load(path, obs_shape=(4, 84, 84), n_actions=3, with_replay=True)
    a, b = agent.update(), clone.update()
    assert a == b  # same replay sample, same noise, same optimiser state: bit-identical step
    obs = np.random.default_rng(2).integers(0, 255, (4, 84, 84), dtype=np.uint8)
    np.testing.assert_array_equal(agent.q_values(obs), clone.q_values(obs))


def test_checkpoint_of_another_spec_is_a_clear_error(tmp_path):
    agent = RainbowAgent(AgentConfig(buffer_size=100), obs_shape=(4, 84, 84))
    path = agent.save(tmp_path / "m.pt")
    with pytest.raises(GwtoolError, match="observation shape"):
        RainbowAgent.load(path, obs_shape=(3, 84, 84))
    other = RainbowAgent(AgentConfig(buffer_size=100, atoms=21), with_replay=False)
    with pytest.raises(GwtoolError, match="atoms"):
        other.load_weights(path)
    bad = tmp_path / "junk.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(GwtoolError, match="junk.pt"):
        RainbowAgent.load(bad)
