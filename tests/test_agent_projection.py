"""C51 projection on the [-2, 0] support: exact atom hits, clamping, mass and mean conservation."""

from __future__ import annotations

import itertools

import pytest
import torch

from gwtool.agent.loss import project_floor_ceil, project_hat, support

torch.set_num_threads(1)
Z = support(51, -2.0, 0.0)


def _random_probs(n: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.softmax(3 * torch.randn(n, 51, generator=g, dtype=torch.float64), dim=1)


@pytest.mark.parametrize("reward,done", list(itertools.product([0.0, -1.0, -2.0, 0.5, -9.0], [False, True])))
def test_every_projected_row_has_unit_mass_and_both_methods_agree(reward, done):
    p = _random_probs(16, seed=int(10 * reward) + done)
    z = Z.double()
    for gamma_k in (0.99, 0.99**10, 1.0):
        args = (p, torch.full((16,), reward, dtype=torch.float64), torch.full((16,), gamma_k, dtype=torch.float64),
                torch.full((16,), done), z)
        hat, ref = project_hat(*args), project_floor_ceil(*args)
        torch.testing.assert_close(hat.sum(1), torch.ones(16, dtype=torch.float64), atol=1e-12, rtol=0)
        torch.testing.assert_close(ref.sum(1), torch.ones(16, dtype=torch.float64), atol=1e-12, rtol=0)
        torch.testing.assert_close(hat, ref, atol=1e-12, rtol=0)
        assert (hat >= 0).all()


def test_terminal_rows_put_all_mass_on_the_clamped_reward_atom():
    p = _random_probs(3, seed=1)
    rewards = torch.tensor([0.0, -1.0, -9.0], dtype=torch.float64)
    m = project_hat(p, rewards, torch.full((3,), 0.99, dtype=torch.float64), torch.ones(3, dtype=torch.bool), Z.double())
    expect = torch.zeros(3, 51, dtype=torch.float64)
    expect[0, 50] = 1.0  # reward 0 is exactly v_max (the atom a naive floor/ceil drops)
    expect[1, 25] = 1.0  # -1 is exactly atom 25
    expect[2, 0] = 1.0  # -9 clamps to v_min
    torch.testing.assert_close(m, expect, atol=1e-12, rtol=0)


def test_projection_preserves_the_mean_of_the_clamped_bellman_target():
    p = _random_probs(8, seed=2)
    z = torch.linspace(-2.0, 0.0, 51, dtype=torch.float64)
    r = torch.linspace(-0.3, 0.2, 8, dtype=torch.float64)
    disc = torch.full((8,), 0.99**3, dtype=torch.float64)
    m = project_hat(p, r, disc, torch.zeros(8, dtype=torch.bool), z)
    expect = (p * (r[:, None] + disc[:, None] * z).clamp(-2.0, 0.0)).sum(1)
    torch.testing.assert_close((m * z).sum(1), expect, atol=1e-12, rtol=0)


def test_float32_projection_mass():
    p = _random_probs(64, seed=3).float()
    r = torch.tensor([0.0, -1.0, -2.0, 0.5, -9.0, -0.001, -0.5, -0.04] * 8)
    done = torch.arange(64) % 2 == 0
    m = project_hat(p, r, torch.full((64,), 0.99**10), done, Z)
    torch.testing.assert_close(m.sum(1), torch.ones(64), atol=1e-5, rtol=0)
