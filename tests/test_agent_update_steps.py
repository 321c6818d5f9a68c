"""Every update step computes the plain reference update; the choice per CPU; checkpoints are step-independent.

The bf16 step runs here even on CPUs without native bf16 (oneDNN emulates it, ~1 s per update), so
its arithmetic is checked on every machine, not only where "auto" would pick it.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest
import torch

import gwtool.agent.update as update
from gwtool.agent import AgentConfig, RainbowAgent
from gwtool.agent.update import STEPS, choose_step

torch.set_num_threads(1)


@pytest.fixture
def native_bf16(monkeypatch):
    monkeypatch.setattr(update, "bf16_supported", lambda: True)


def _agent(step: str, **kw) -> RainbowAgent:
    agent = RainbowAgent(AgentConfig(buffer_size=800, seed=4, update_step=step, **kw))
    rng = np.random.default_rng(1)
    for ep in range(3):
        agent.replay.start_episode(rng.integers(0, 255, (84, 84), dtype=np.uint8))
        for t in range(40):
            agent.replay.add(int(rng.integers(3)), -0.02, rng.integers(0, 255, (84, 84), dtype=np.uint8), t == 39, False)
    frames = rng.integers(0, 255, (31, 84, 84), dtype=np.uint8)
    agent.replay.add_demo_episode(frames, rng.integers(0, 3, 30), np.full(30, -0.02), True, False)
    return agent


def test_auto_takes_bf16_only_where_native_and_allowed(monkeypatch, caplog):
    for native in (False, True):
        monkeypatch.setattr(update, "bf16_supported", lambda native=native: native)
        assert choose_step(AgentConfig(buffer_size=100)) == ("bf16" if native else "fp32")
        assert choose_step(AgentConfig(buffer_size=100, precision="fp32")) == "fp32"
        assert choose_step(AgentConfig(buffer_size=100, update_step="plain")) == "plain"
    monkeypatch.setattr(update, "bf16_supported", lambda: False)
    with caplog.at_level(logging.WARNING, logger="gwtool.agent.update"):
        assert choose_step(AgentConfig(buffer_size=100, update_step="bf16")) == "fp32"
    assert "native bf16" in caplog.text
    agent = RainbowAgent(AgentConfig(buffer_size=100), with_replay=False)
    assert type(agent.step) is STEPS[choose_step(agent.config)]
    # the step shares the agent's optimiser, which holds exactly the online parameters
    assert agent.step.optimizer is agent.optimizer
    assert all(p is q for p, q in zip(agent.optimizer.param_groups[0]["params"], agent.online.parameters()))


def test_fp32_step_is_the_plain_update_to_float_rounding():
    fast, plain = _agent("fp32"), _agent("plain")
    assert type(fast.step).__name__ == "Fp32Step" and type(plain.step).__name__ == "PlainStep"
    for k in range(3):
        a, b = fast.update(), plain.update()
        for key in ("loss", "ce_1", "ce_n", "margin", "mean_q", "priority", "grad_norm"):
            assert a[key] == pytest.approx(b[key], rel=1e-5, abs=1e-7), (k, key)
        if k == 0:
            assert a["margin"] > 0  # demonstration rows were in the batch
            lr = fast.config.lr
            for (name, p), q in zip(fast.online.named_parameters(), plain.online.parameters()):
                m_fast, m_plain = fast.optimizer.state[p]["exp_avg"], plain.optimizer.state[q]["exp_avg"]
                assert float((m_fast - m_plain).abs().max()) <= 1e-5 * float(m_plain.abs().max()) + 1e-12, name
                assert float((p - q).detach().abs().max()) <= 0.05 * lr, name  # Adam's first step is ~lr sign(g)
            for p, q in zip(fast.target.parameters(), plain.target.parameters()):
                torch.testing.assert_close(p, q, atol=1e-7, rtol=1e-6)
    obs = np.random.default_rng(7).integers(0, 255, (5, 4, 84, 84), dtype=np.uint8)
    for noisy in (False, True):
        np.testing.assert_allclose(fast.q_values(obs, noisy), plain.q_values(obs, noisy), atol=1e-5)


def test_bf16_step_is_the_plain_update_to_bf16_rounding(native_bf16):
    fast, plain = _agent("bf16"), _agent("plain")
    assert type(fast.step).__name__ == "Bf16Step"
    a, b = fast.update(), plain.update()
    assert a["loss"] == pytest.approx(b["loss"], rel=1e-3)
    assert a["grad_norm"] == pytest.approx(b["grad_norm"], rel=1e-2)
    assert a["margin"] == pytest.approx(b["margin"], rel=1e-4)  # expected Q of float32 output layers
    lr = fast.config.lr
    for (name, p), q in zip(fast.online.named_parameters(), plain.online.parameters()):
        m_fast, m_plain = fast.optimizer.state[p]["exp_avg"], plain.optimizer.state[q]["exp_avg"]
        # bf16 activations and gradients (8-bit mantissas): a few per cent of the gradient, in every layer
        assert float((m_fast - m_plain).norm()) < 0.15 * float(m_plain.norm()), name
        # Adam's first step is lr g / (|g| + eps): only weights whose gradient is ~0 may step differently
        assert float((p - q).abs().max()) <= 2.05 * lr, name
        assert float(((p - q).abs() > 1e-6).float().mean()) < 0.15, name
    for p, q in zip(fast.target.parameters(), plain.target.parameters()):
        assert float((p - q).abs().max()) <= 2.05 * lr * fast.config.tau + 1e-7
    # the bf16 copies the forwards read are those of the current float32 masters
    copies = fast.step.copies
    layer = fast.online.value_hidden
    assert torch.equal(copies[layer][0], layer.weight_mu.detach().bfloat16())
    assert torch.equal(copies[fast.target.adv_hidden][1], fast.target.adv_hidden.weight_sigma.bfloat16())
    assert float(fast.optimizer.state[fast.online.adv_hidden.weight_mu]["step"]) == 1
    # acting: expected Q within a small fraction of the 0.04 atom spacing of float32
    obs = np.random.default_rng(5).integers(0, 255, (8, 4, 84, 84), dtype=np.uint8)
    for noisy in (False, True):
        assert np.abs(fast.q_values(obs, noisy) - plain.q_values(obs, noisy)).max() < 0.004


@pytest.mark.parametrize("first,second", [("fp32", "plain"), ("plain", "fp32")])
def test_checkpoints_do_not_depend_on_the_step_that_wrote_them(tmp_path, first, second):
    """Same keys, shapes and optimiser state layout; a run resumed under another step continues the same update."""
    agent = _agent(first)
    for _ in range(2):
        agent.update()
    path = agent.save(tmp_path / "ckpt.pt", include_replay=True)
    same = RainbowAgent.load(path, with_replay=True)
    other = RainbowAgent.load(path, with_replay=True, config_overrides={"update_step": second})
    assert type(other.step) is STEPS[second]
    a, b = same.state_dict(), other.state_dict()
    for net in ("online", "target"):
        assert {k: v.shape for k, v in a[net].items()} == {k: v.shape for k, v in b[net].items()}
    sa, sb = a["optimizer"]["state"], b["optimizer"]["state"]
    assert sa.keys() == sb.keys() and all(sa[k].keys() == sb[k].keys() for k in sa)
    x, y = same.update(), other.update()
    assert x["loss"] == pytest.approx(y["loss"], rel=1e-5)
    assert x["grad_norm"] == pytest.approx(y["grad_norm"], rel=1e-4)


def test_bf16_checkpoint_resumes_under_fp32(tmp_path, native_bf16):
    """A model trained with the bf16 step (an AMX machine) continues on an AVX2-only one."""
    agent = _agent("bf16")
    agent.update()
    path = agent.save(tmp_path / "bf16.pt", include_replay=True)
    resumed = RainbowAgent.load(path, with_replay=True, config_overrides={"update_step": "fp32"})
    assert type(resumed.step).__name__ == "Fp32Step"
    for p, q in zip(agent.optimizer.state.values(), resumed.optimizer.state.values()):
        torch.testing.assert_close(p["exp_avg_sq"], q["exp_avg_sq"], atol=0, rtol=0)
    logs = resumed.update()
    assert np.isfinite(logs["loss"]) and resumed.updates == 2
    assert float(resumed.optimizer.state[resumed.online.adv_hidden.weight_sigma]["step"]) == 2


def test_reference_targets_build_no_autograd_graph():
    """(The fast steps' targets are checked through their gradients, which equal the reference's.)"""
    agent = _agent("plain")
    batch = agent.replay.sample(8)
    with torch.enable_grad():
        m1, mn = agent.step.targets(batch)
    assert not m1.requires_grad and not mn.requires_grad and m1.grad_fn is None
    torch.testing.assert_close(m1.sum(1), torch.ones(8), atol=1e-5, rtol=0)
    torch.testing.assert_close(mn.sum(1), torch.ones(8), atol=1e-5, rtol=0)


def test_target_forward_on_a_helper_thread_gives_the_same_update():
    logs = []
    for parallel in (False, True):
        agent = _agent("fp32", parallel_target=parallel)
        logs.append([agent.update() for _ in range(3)])
    assert logs[0] == logs[1]
