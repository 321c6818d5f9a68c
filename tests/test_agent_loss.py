"""Loss terms: margin only on demonstration rows on expected Q, L2 only as Adam weight decay, gradient clipping."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gwtool.agent import AgentConfig, RainbowAgent
from gwtool.agent.loss import dqfd_loss, margin_loss, support

torch.set_num_threads(1)
Z = support(51, -2.0, 0.0)


def test_margin_uses_expected_q_not_the_most_likely_atom():
    # action 0: most mass on the top atom but a long tail -> low expected Q; action 1: all mass at -0.4
    p = torch.zeros(1, 2, 51)
    p[0, 0, 50], p[0, 0, 0] = 0.6, 0.4  # E = -0.8
    p[0, 1, 40] = 1.0  # E = -0.4
    q = (p * Z).sum(-1)
    torch.testing.assert_close(q, torch.tensor([[-0.8, -0.4]]))
    # expert took action 0: max_a [Q + l] = max(-0.8, -0.4 + 0.8) = 0.4 -> loss 1.2
    assert float(margin_loss(q, torch.tensor([0]), 0.8)[0]) == pytest.approx(1.2, abs=1e-6)
    # expert took action 1: max(-0.8 + 0.8, -0.4) - (-0.4) = 0.4 (its lead 0.4 is short of the 0.8 margin);
    # judged by the most likely atom instead, action 0 (mode 0.0) would look best and the loss would differ
    assert float(margin_loss(q, torch.tensor([1]), 0.8)[0]) == pytest.approx(0.4, abs=1e-6)


def _inputs(b: int = 6, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    logits = torch.randn(b, 3, 51, generator=g, requires_grad=True)
    t1 = torch.softmax(torch.randn(b, 51, generator=g), -1)
    tn = torch.softmax(torch.randn(b, 51, generator=g), -1)
    actions = torch.randint(0, 3, (b,), generator=g)
    weights = torch.rand(b, generator=g) + 0.5
    return logits, actions, t1, tn, weights


def test_total_is_weighted_cross_entropy_plus_margin_on_demo_rows_only_and_nothing_else():
    logits, actions, t1, tn, w = _inputs()
    demo = torch.tensor([False, True, False, False, True, False])
    terms = dqfd_loss(logits, actions, t1, tn, w, demo, Z, margin=0.8)
    logp = torch.log_softmax(logits, -1)[torch.arange(6), actions]
    ce1, cen = -(t1 * logp).sum(-1), -(tn * logp).sum(-1)
    q = (torch.softmax(logits, -1) * Z).sum(-1)
    margins = margin_loss(q, actions, 0.8)
    expect = (w * (ce1 + cen)).mean() + (margins * demo).sum() / 6
    torch.testing.assert_close(terms.total, expect)  # no hidden L2 or other term in the loss
    torch.testing.assert_close(terms.margin, (margins * demo).sum() / 6)
    torch.testing.assert_close(terms.ce_1, (w * ce1).mean())
    # the margin gradient reaches demonstration rows only
    only_margin = dqfd_loss(logits, actions, t1, tn, torch.zeros(6), demo, Z, margin=0.8).total
    (grad,) = torch.autograd.grad(only_margin, logits)
    assert grad[~demo].abs().max() == 0 and grad[demo].abs().max() > 0
    none = dqfd_loss(logits, actions, t1, tn, w, torch.zeros(6, dtype=torch.bool), Z, margin=0.8)
    assert float(none.margin) == 0.0


def test_priorities_are_per_row_kl_and_zero_for_a_perfect_prediction():
    logits, actions, t1, tn, w = _inputs(b=2, seed=1)
    with torch.no_grad():
        logits[0, actions[0]] = torch.log(t1[0])
    terms = dqfd_loss(logits, actions, t1, t1.clone(), w, torch.zeros(2, dtype=torch.bool), Z)
    assert float(terms.priorities[0]) == pytest.approx(0.0, abs=1e-5)
    assert float(terms.priorities[1]) > 0.01


def _filled(seed=0, **kw) -> RainbowAgent:
    # the reference step: every parameter has its .grad when torch's Adam steps (the fast steps equal it:
    # test_agent_update_steps)
    agent = RainbowAgent(AgentConfig(buffer_size=500, update_step="plain", seed=seed, **kw))
    rng = np.random.default_rng(seed)
    agent.replay.start_episode(rng.integers(0, 255, (84, 84), dtype=np.uint8))
    for t in range(60):
        agent.replay.add(int(rng.integers(3)), -0.5, rng.integers(0, 255, (84, 84), dtype=np.uint8), t == 59, False)
    return agent


def test_weight_decay_is_the_only_l2_and_enters_adam_once():
    agent = _filled()
    group = agent.optimizer.param_groups[0]
    assert isinstance(agent.optimizer, torch.optim.Adam)
    assert group["weight_decay"] == 1e-5 and group["lr"] == 1e-4 and group["eps"] == 1e-8
    captured = {}
    step = agent.optimizer.step

    def spy():
        captured["grads"] = [p.grad.clone() for p in agent.online.parameters()]
        captured["params"] = [p.detach().clone() for p in agent.online.parameters()]
        return step()

    agent.optimizer.step = spy
    agent.update()
    b1 = group["betas"][0]
    for p, g, p0 in zip(agent.online.parameters(), captured["grads"], captured["params"]):
        # Adam's first moment after one step is (1 - b1) (g + wd p): weight decay counted exactly once
        torch.testing.assert_close(agent.optimizer.state[p]["exp_avg"], (1 - b1) * (g + 1e-5 * p0), atol=1e-9, rtol=1e-5)


def test_gradients_are_clipped_to_global_norm_ten():
    agent = _filled(seed=1, margin_weight=1000.0)  # a huge loss scale forces clipping
    agent.replay.add_demo_episode(np.zeros((41, 84, 84), np.uint8), np.zeros(40, int), np.full(40, -0.5), True, False)
    captured = {}
    step = agent.optimizer.step

    def spy():
        grads = [p.grad for p in agent.online.parameters()]
        captured["norm"] = float(torch.linalg.vector_norm(torch.stack([g.norm() for g in grads])))
        return step()

    agent.optimizer.step = spy
    logs = agent.update(demo_only=True)
    assert logs["grad_norm"] > 10.0
    assert captured["norm"] == pytest.approx(10.0, rel=1e-4)
