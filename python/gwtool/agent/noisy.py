"""Factored-Gaussian noisy linear layer (Fortunato et al. 2017).

The weight noise is sigma_w * (eps_out outer eps_in). The forward computes
x @ mu_w.T + eps_out * ((x * eps_in) @ sigma_w.T), the same function with the same gradients as
materialising that (out, in) matrix, but reading each weight matrix once (the cheap form for acting).
"""

from __future__ import annotations

import math

import torch
from torch import nn


def _scaled_noise(size: int, generator: torch.Generator | None, device: torch.device) -> torch.Tensor:
    """f(x) = sign(x) sqrt(|x|) of standard normal samples (the paper's factored noise)."""
    x = torch.randn(size, generator=generator, device=device)
    return x.sign() * x.abs().sqrt()


class NoisyLinear(nn.Module):
    """Linear layer y = (mu_w + sigma_w * eps_w) x + mu_b + sigma_b * eps_b with factored noise.

    The noise vectors are buffers (saved, never trained, never blended by the soft target update).
    `forward(x, noisy=False)` uses the mean weights only (evaluation).
    """

    def __init__(self, in_features: int, out_features: int, std_init: float = 0.5) -> None:
        super().__init__()
        self.in_features = in_features
        self.out_features = out_features
        self.std_init = std_init
        self.weight_mu = nn.Parameter(torch.empty(out_features, in_features))
        self.weight_sigma = nn.Parameter(torch.empty(out_features, in_features))
        self.bias_mu = nn.Parameter(torch.empty(out_features))
        self.bias_sigma = nn.Parameter(torch.empty(out_features))
        self.register_buffer("eps_in", torch.zeros(in_features))
        self.register_buffer("eps_out", torch.zeros(out_features))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """Initialisation of the NoisyNet paper: mu ~ U(+-1/sqrt(p)), sigma = std_init / sqrt(p)."""
        bound = 1.0 / math.sqrt(self.in_features)
        with torch.no_grad():
            self.weight_mu.uniform_(-bound, bound)
            self.bias_mu.uniform_(-bound, bound)
        self.reset_sigma()

    def reset_sigma(self) -> None:
        """The noise scale alone back to its initial sigma = std_init / sqrt(p); the means are kept."""
        with torch.no_grad():
            self.weight_sigma.fill_(self.std_init / math.sqrt(self.in_features))
            self.bias_sigma.fill_(self.std_init / math.sqrt(self.out_features))

    @torch.no_grad()
    def reset_noise(self, generator: torch.Generator | None = None) -> None:
        """Draw new factored noise eps_in (p,) and eps_out (q,)."""
        self.eps_in.copy_(_scaled_noise(self.in_features, generator, self.eps_in.device))
        self.eps_out.copy_(_scaled_noise(self.out_features, generator, self.eps_out.device))

    def forward(self, x: torch.Tensor, noisy: bool = True) -> torch.Tensor:
        y = nn.functional.linear(x, self.weight_mu, self.bias_mu)
        if not noisy:
            return y
        noise = nn.functional.linear(x * self.eps_in, self.weight_sigma)
        return y + noise * self.eps_out + self.bias_sigma * self.eps_out

    def materialised_weight(self) -> torch.Tensor:
        """The full noisy weight matrix mu_w + sigma_w * (eps_out outer eps_in)."""
        return torch.addcmul(self.weight_mu, self.weight_sigma, torch.outer(self.eps_out, self.eps_in))

    def noisy_bias(self) -> torch.Tensor:
        """mu_b + sigma_b * eps_out."""
        return torch.addcmul(self.bias_mu, self.bias_sigma, self.eps_out)

    def noise_scale(self) -> float:
        """Mean |sigma_w|: how much exploration noise this layer still carries."""
        return float(self.weight_sigma.detach().abs().mean())

    def extra_repr(self) -> str:
        return f"in_features={self.in_features}, out_features={self.out_features}, std_init={self.std_init}"
