"""The bf16 step's compiled one-pass optimiser computes what torch.optim.Adam + the soft target update compute."""

from __future__ import annotations

import pytest
import torch

from gwtool.agent.noisy import NoisyLinear
from gwtool.agent.update.bf16 import noisy_linear_with
from gwtool.agent.update.fused import FusedStep, adam_soft_update_, squared_norms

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
        step(p, grad, torch.ones(64), torch.ones(48), m, v, target, p16, t16, torch.tensor(scale), torch.tensor(1e-3 / (1 - 0.9**k)),
             torch.tensor((1 - 0.999**k) ** 0.5), 0.005, 1e-2, 0.9, 0.999, 1e-8)
    torch.testing.assert_close(p, ref.detach(), atol=1e-6, rtol=1e-5)
    torch.testing.assert_close(m, opt.state[ref]["exp_avg"], atol=1e-7, rtol=1e-5)
    torch.testing.assert_close(v, opt.state[ref]["exp_avg_sq"], atol=1e-9, rtol=1e-5)
    torch.testing.assert_close(target, ref_target, atol=1e-6, rtol=1e-5)
    assert torch.equal(p16, p.bfloat16()) and torch.equal(t16, target.bfloat16())


def test_eager_kernel_is_the_compiled_kernel():
    assert FusedStep(compile=False).compiled is False
    # a sigma matrix: its gradient is the mu gradient (ones) times row (x) col = 2 * 0.5 = 1 here
    args = [torch.ones(2, 2), torch.ones(2, 2, dtype=torch.bfloat16), torch.full((2,), 2.0), torch.full((2,), 0.5),
            torch.zeros(2, 2), torch.zeros(2, 2), torch.zeros(2, 2),
            torch.zeros(2, 2, dtype=torch.bfloat16), torch.zeros(2, 2, dtype=torch.bfloat16)]
    adam_soft_update_(*args, torch.tensor(1.0), torch.tensor(0.1), torch.tensor(1.0), 0.5, 0.0, 0.9, 0.999, 1e-8)
    m, v = 0.1 * 1.0, 0.001 * 1.0  # first step: m = (1 - b1) g, v = (1 - b2) g^2 with g = 1
    expect = 1.0 - 0.1 * m / (v**0.5 / 1.0 + 1e-8)
    torch.testing.assert_close(args[0], torch.full((2, 2), expect))
    torch.testing.assert_close(args[6], torch.full((2, 2), 0.5 * expect))


def test_sigma_gradient_is_the_mu_gradient_times_the_noise_outer_product():
    """The identity the fused path relies on, and the sigma-free backward's other gradients, in float64."""
    layer = NoisyLinear(30, 6, 0.5).double()
    layer.reset_noise(torch.Generator().manual_seed(2))
    x = torch.randn(5, 30, dtype=torch.float64, requires_grad=True)
    upstream = torch.randn(5, 6, dtype=torch.float64)
    (layer(x) * upstream).sum().backward()
    ref = {n: p.grad.clone() for n, p in layer.named_parameters()}
    ref_x = x.grad.clone()
    outer = torch.outer(layer.eps_out, layer.eps_in)
    torch.testing.assert_close(ref["weight_sigma"], ref["weight_mu"] * outer)
    layer.zero_grad()
    x.grad = None
    copies = (layer.weight_mu.detach().clone().requires_grad_(), layer.weight_sigma.detach().clone())
    (noisy_linear_with(layer, x, copies, noisy=True) * upstream).sum().backward()
    assert layer.weight_mu.grad is None and layer.weight_sigma.grad is None
    torch.testing.assert_close(copies[0].grad, ref["weight_mu"])
    torch.testing.assert_close(x.grad, ref_x)
    torch.testing.assert_close(layer.bias_mu.grad, ref["bias_mu"])
    torch.testing.assert_close(layer.bias_sigma.grad, ref["bias_sigma"])
    norms = squared_norms(ref["weight_mu"].float(), layer.eps_out.float(), layer.eps_in.float())
    torch.testing.assert_close(norms, torch.stack([ref["weight_mu"].square().sum(), ref["weight_sigma"].square().sum()]).float())
