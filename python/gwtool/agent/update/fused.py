"""One-pass optimiser step of the bf16 path for the four wide noisy matrices (the 3136x512 mu and sigma of both streams).

Per update the learner must, for each of these 1.6M-element matrices: apply Adam with L2 weight decay
(exactly torch.optim.Adam's arithmetic, clipped gradient), blend the target net by tau, and refresh the
bf16 copies the next forward passes read. Eagerly that is about ten passes over memory; compiled with
torch.compile (inductor) it is one loop reading p, g, m, v, t and writing p, m, v, t and both bf16 copies.
The sigma matrices' gradients are never stored: they are the mu gradient times the noise outer product.
The Adam moments live in the torch optimiser's own state, so checkpoints are plain torch Adam state.
"""

from __future__ import annotations

import logging
from typing import Callable

import torch

log = logging.getLogger(__name__)


def adam_soft_update_(
    param: torch.Tensor,
    grad: torch.Tensor,
    row: torch.Tensor,
    col: torch.Tensor,
    exp_avg: torch.Tensor,
    exp_avg_sq: torch.Tensor,
    target: torch.Tensor,
    param_bf16: torch.Tensor,
    target_bf16: torch.Tensor,
    grad_scale: torch.Tensor,
    step_size: torch.Tensor,
    bias_correction2_sqrt: torch.Tensor,
    tau: float,
    weight_decay: float,
    beta1: float,
    beta2: float,
    eps: float,
) -> None:
    """In place: g = grad * (row outer col) * scale + wd p; Adam moments m, v;
    p -= step_size m / (sqrt(v) / sqrt(bc2) + eps); target += tau (p - target); bf16 copies of p and target.

    row/col are ones for a mu matrix and (eps_out, eps_in) for a sigma matrix, whose gradient is the mu
    gradient times the noise outer product.
    """
    g = grad.float() * (row.unsqueeze(1) * col.unsqueeze(0)) * grad_scale + weight_decay * param
    m = exp_avg * beta1 + g * (1.0 - beta1)
    v = exp_avg_sq * beta2 + g * g * (1.0 - beta2)
    p = param - step_size * m / (v.sqrt() / bias_correction2_sqrt + eps)
    t = target + tau * (p - target)
    exp_avg.copy_(m)
    exp_avg_sq.copy_(v)
    param.copy_(p)
    param_bf16.copy_(p)
    target.copy_(t)
    target_bf16.copy_(t)


def squared_norms(grad_mu: torch.Tensor, eps_out: torch.Tensor, eps_in: torch.Tensor) -> torch.Tensor:
    """(|dL/dmu|^2, |dL/dsigma|^2) of one noisy layer from its bf16 mu gradient, in one float32 pass."""
    g2 = grad_mu.float().square()
    return torch.stack([g2.sum(), (g2 * (eps_out.square().unsqueeze(1) * eps_in.square().unsqueeze(0))).sum()])


class FusedStep:
    """Runs `adam_soft_update_` compiled by torch.compile, falling back to eager when compilation fails."""

    def __init__(self, compile: bool = True) -> None:
        self._fn: Callable | None = torch.compile(adam_soft_update_, dynamic=False, fullgraph=True) if compile else None
        self._norm: Callable | None = torch.compile(squared_norms, dynamic=False, fullgraph=True) if compile else None

    @property
    def compiled(self) -> bool:
        return self._fn is not None

    def squared_norms(self, grad_mu: torch.Tensor, eps_out: torch.Tensor, eps_in: torch.Tensor) -> torch.Tensor:
        if self._norm is not None:
            try:
                return self._norm(grad_mu, eps_out, eps_in)
            except Exception as exc:
                log.warning("torch.compile failed (%s); using the eager gradient norm", exc.__class__.__name__)
                self._norm = None
        return squared_norms(grad_mu, eps_out, eps_in)

    def __call__(self, *args) -> None:
        if self._fn is not None:
            try:
                self._fn(*args)
                return
            except Exception as exc:  # inductor needs a working C++ toolchain; compilation fails before any write
                log.warning("torch.compile failed (%s); using the eager optimiser step", exc.__class__.__name__)
                self._fn = None
        adam_soft_update_(*args)
