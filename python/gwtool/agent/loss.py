"""Distributional (C51) double-Q loss with 1-step and n-step terms and the DQfD large-margin loss."""

from __future__ import annotations

from dataclasses import dataclass

import torch


def support(atoms: int, v_min: float, v_max: float) -> torch.Tensor:
    """The fixed return atoms z_i (51 on [-2, 0] in the paper, spacing 0.04)."""
    return torch.linspace(v_min, v_max, atoms)


def _bellman_atoms(z: torch.Tensor, returns: torch.Tensor, discounts: torch.Tensor, done: torch.Tensor) -> torch.Tensor:
    """T z_j = R + gamma^k z_j (R alone after termination), clamped to [v_min, v_max]; (B, Z)."""
    scale = (discounts * (~done).to(discounts.dtype)).unsqueeze(1)
    return (returns.unsqueeze(1) + scale * z.unsqueeze(0)).clamp(float(z[0]), float(z[-1]))


def _atom_positions(z: torch.Tensor, returns: torch.Tensor, discounts: torch.Tensor, done: torch.Tensor) -> torch.Tensor:
    """(T z_j - v_min) / dz in [0, Z-1]; the clamp matters: (v_max - v_min) / dz can round to 50.0000001,
    whose ceiling indexes past the last atom."""
    v_min, v_max = float(z[0]), float(z[-1])
    dz = (v_max - v_min) / (z.numel() - 1)
    return ((_bellman_atoms(z, returns, discounts, done) - v_min) / dz).clamp(0, z.numel() - 1)


def project_hat(
    next_probs: torch.Tensor, returns: torch.Tensor, discounts: torch.Tensor, done: torch.Tensor, z: torch.Tensor
) -> torch.Tensor:
    """Categorical projection with the hat kernel m_i = sum_j p_j clip(1 - |Tz_j - z_i| / dz, 0, 1).

    Each Tz_j in [v_min, v_max] spreads exactly unit weight over its two neighbouring atoms (or all of it
    onto one atom on an exact hit), so every row keeps total mass 1.
    """
    # work in atom-index units b = (Tz - v_min) / dz so rounding in the stored atoms cannot leak mass
    b = _atom_positions(z, returns, discounts, done)
    idx = torch.arange(z.numel(), dtype=b.dtype, device=b.device)
    kernel = (1.0 - (b.unsqueeze(1) - idx.view(1, -1, 1)).abs()).clamp_(0.0, 1.0)  # (B, Z_i, Z_j)
    return torch.bmm(kernel, next_probs.unsqueeze(2)).squeeze(2)


def project_floor_ceil(
    next_probs: torch.Tensor, returns: torch.Tensor, discounts: torch.Tensor, done: torch.Tensor, z: torch.Tensor
) -> torch.Tensor:
    """Reference projection by floor/ceil index arithmetic with the exact-hit fix (l == u -> move one index)."""
    n_atoms = z.numel()
    b = _atom_positions(z, returns, discounts, done)
    lower, upper = b.floor().long(), b.ceil().long()
    hit = lower == upper
    lower = torch.where(hit & (upper > 0), lower - 1, lower)
    upper = torch.where(hit & (lower == upper) & (lower < n_atoms - 1), upper + 1, upper)
    m = torch.zeros_like(next_probs)
    m.scatter_add_(1, lower, next_probs * (upper.to(b.dtype) - b))
    m.scatter_add_(1, upper, next_probs * (b - lower.to(b.dtype)))
    return m


def expected_q(logits: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """Q(s, a) = sum_i p_i(s, a) z_i from atom logits (B, A, Z) -> (B, A)."""
    return (torch.softmax(logits.float(), dim=-1) * z).sum(-1)


def margin_loss(q: torch.Tensor, expert_actions: torch.Tensor, margin: float) -> torch.Tensor:
    """DQfD large-margin loss per row: max_a [Q(s, a) + l(a_E, a)] - Q(s, a_E), l = margin for a != a_E."""
    penalty = torch.full_like(q, margin)
    penalty.scatter_(1, expert_actions.unsqueeze(1), 0.0)
    return (q + penalty).max(dim=1).values - q.gather(1, expert_actions.unsqueeze(1)).squeeze(1)


@dataclass
class LossTerms:
    """The total loss and its parts (per-row values detached for priorities and logging)."""

    total: torch.Tensor
    ce_1: torch.Tensor  # mean weighted one-step cross-entropy
    ce_n: torch.Tensor  # mean weighted n-step cross-entropy
    margin: torch.Tensor  # margin term as it enters the total (sum over demo rows / batch size)
    priorities: torch.Tensor  # (B,) KL_1 + KL_n per row, the PER error
    q_taken: torch.Tensor  # (B,) expected Q of the taken action


def dqfd_loss(
    logits: torch.Tensor,
    actions: torch.Tensor,
    target_1: torch.Tensor,
    target_n: torch.Tensor,
    weights: torch.Tensor,
    is_demo: torch.Tensor,
    z: torch.Tensor,
    margin: float = 0.8,
    one_step_weight: float = 1.0,
    n_step_weight: float = 1.0,
    margin_weight: float = 1.0,
) -> LossTerms:
    """Rainbow + DQfD loss from online logits (B, A, Z) and projected target distributions (B, Z).

    Cross-entropies are importance-weighted; the margin term is applied to demonstration rows only,
    on the expected Q of the same online forward pass; L2 is left to Adam's weight decay.
    """
    logits = logits.float()
    log_p = torch.log_softmax(logits, dim=-1)
    log_p_a = log_p.gather(1, actions.view(-1, 1, 1).expand(-1, 1, log_p.shape[-1])).squeeze(1)
    ce_1 = -(target_1 * log_p_a).sum(-1)
    ce_n = -(target_n * log_p_a).sum(-1)
    q = (log_p.exp() * z).sum(-1)
    demo = is_demo.to(q.dtype)
    margin_rows = margin_loss(q, actions, margin) * demo
    weighted_ce = weights * (one_step_weight * ce_1 + n_step_weight * ce_n)
    margin_term = margin_rows.sum() / logits.shape[0]
    total = weighted_ce.mean() + margin_weight * margin_term
    with torch.no_grad():
        entropy = -(torch.xlogy(target_1, target_1).sum(-1) + torch.xlogy(target_n, target_n).sum(-1))
        priorities = (ce_1 + ce_n - entropy).clamp_min(0.0)
    return LossTerms(
        total=total,
        ce_1=(weights * ce_1).mean().detach(),
        ce_n=(weights * ce_n).mean().detach(),
        margin=margin_term.detach(),
        priorities=priorities,
        q_taken=q.detach().gather(1, actions.unsqueeze(1)).squeeze(1),
    )
