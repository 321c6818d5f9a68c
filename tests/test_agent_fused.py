"""The compiled one-pass step computes what torch.optim.Adam + the soft target update compute."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gwtool.agent import AgentConfig, RainbowAgent, bf16_supported
from gwtool.agent.fused import FusedStep, adam_soft_update_

torch.set_num_threads(1)


@pytest.mark.parametrize("compiled", [False, True])
def test_fused_step_matches_torch_adam_and_lerp(compiled):
    g = torch.Generator().manual_seed(0)
    p = torch.randn(64, 48, generator=g)
    ref = p.clone().requires_grad_()
    opt = torch.optim.Adam([ref], lr=1e-3, eps=1e-8, weight_decay=1e-2, fused=True)
    target, ref_target = p.clone() + 1.0, p.clone() + 1.0
    m, v = torch.zeros_like(p), torch.zeros_like(p)
    p16, t16 = torch.empty_like(p, dtype=torch.bfloat16), torch.empty_like(p, dtype=torch.bfloat16)
    step = FusedStep(compile=compiled)
    for k in range(1, 6):
        grad = torch.randn(64, 48, generator=g).bfloat16()
        scale = 0.5 if k == 3 else 1.0  # one clipped step
        ref.grad = grad.float() * scale
        opt.step()
        with torch.no_grad():
            ref_target.lerp_(ref, 0.005)
        step(p, grad, m, v, target, p16, t16, torch.tensor(scale), torch.tensor(1e-3 / (1 - 0.9**k)),
             torch.tensor((1 - 0.999**k) ** 0.5), 0.005, 1e-2, 0.9, 0.999, 1e-8)
    torch.testing.assert_close(p, ref.detach(), atol=1e-6, rtol=1e-5)
    torch.testing.assert_close(m, opt.state[ref]["exp_avg"], atol=1e-7, rtol=1e-5)
    torch.testing.assert_close(v, opt.state[ref]["exp_avg_sq"], atol=1e-9, rtol=1e-5)
    torch.testing.assert_close(target, ref_target, atol=1e-6, rtol=1e-5)
    assert torch.equal(p16, p.bfloat16()) and torch.equal(t16, target.bfloat16())


def test_eager_kernel_is_the_compiled_kernel():
    assert FusedStep(compile=False).compiled is False
    args = [torch.ones(4), torch.ones(4, dtype=torch.bfloat16), torch.zeros(4), torch.zeros(4), torch.zeros(4),
            torch.zeros(4, dtype=torch.bfloat16), torch.zeros(4, dtype=torch.bfloat16)]
    adam_soft_update_(*args, torch.tensor(1.0), torch.tensor(0.1), torch.tensor(1.0), 0.5, 0.0, 0.9, 0.999, 1e-8)
    # first Adam step moves by step_size * g / (|g| + eps) = 0.1 * (1 - 0.1) / (sqrt(0.001)) ...
    m, v = 0.1, 0.001
    expect = 1.0 - 0.1 * m / (v**0.5 / 1.0 + 1e-8)
    torch.testing.assert_close(args[0], torch.full((4,), expect))
    torch.testing.assert_close(args[4], torch.full((4,), 0.5 * expect))


def _agent(fused: bool) -> RainbowAgent:
    agent = RainbowAgent(AgentConfig(buffer_size=800, seed=4, fused_step=fused))
    rng = np.random.default_rng(1)
    for ep in range(3):
        agent.replay.start_episode(rng.integers(0, 255, (84, 84), dtype=np.uint8))
        for t in range(40):
            agent.replay.add(int(rng.integers(3)), -0.02, rng.integers(0, 255, (84, 84), dtype=np.uint8), t == 39, False)
    return agent


@pytest.mark.skipif(not bf16_supported(), reason="CPU without bf16 support runs the float32 path")
def test_agent_with_fused_step_follows_the_autocast_and_torch_adam_path():
    fast, plain = _agent(True), _agent(False)
    assert fast.fused is not None and plain.fused is None
    for k in range(4):
        a, b = fast.update(), plain.update()
        assert a["loss"] == pytest.approx(b["loss"], rel=1e-4, abs=1e-5), k
    for mine, ref in ((fast.online, plain.online), (fast.target, plain.target)):
        for (name, p), q in zip(mine.named_parameters(), ref.parameters()):
            torch.testing.assert_close(p, q, atol=2e-6, rtol=1e-4, msg=name)
    state_fast = fast.optimizer.state[fast.online.adv_hidden.weight_mu]
    state_plain = plain.optimizer.state[plain.online.adv_hidden.weight_mu]
    assert float(state_fast["step"]) == float(state_plain["step"]) == 4
    torch.testing.assert_close(state_fast["exp_avg"], state_plain["exp_avg"], atol=1e-8, rtol=1e-3)
    # the bf16 copies the forward reads are those of the current masters
    layer = fast.online.value_hidden
    assert torch.equal(layer.shadow[0], layer.weight_mu.detach().bfloat16())
    assert torch.equal(fast.target.adv_hidden.shadow[1], fast.target.adv_hidden.weight_sigma.detach().bfloat16())
