"""Rainbow network of the paper: Nature-DQN convolutions and a dueling C51 head of noisy layers."""

from __future__ import annotations

import torch
from torch import nn

from gwtool.agent.noisy import NoisyLinear

ARCHITECTURE = "rainbow-dueling-c51-noisy-v1"


def conv_output_size(size: int) -> int:
    """Spatial size after conv 8x8/4 pad 1, 4x4/2, 3x3/1 (84 -> 20 -> 9 -> 7)."""
    size = (size + 2 - 8) // 4 + 1
    size = (size - 4) // 2 + 1
    return size - 3 + 1


class RainbowNetwork(nn.Module):
    """Maps uint8 frame stacks (B, C, H, W) to atom logits (B, n_actions, atoms).

    Dueling: logits = V(s) + A(s, a) - mean_a A(s, a), both streams NoisyLinear(hidden) -> NoisyLinear.
    """

    def __init__(
        self,
        in_channels: int = 4,
        frame_size: int = 84,
        n_actions: int = 3,
        atoms: int = 51,
        hidden: int = 512,
        noisy_std: float = 0.5,
    ) -> None:
        super().__init__()
        self.n_actions = n_actions
        self.atoms = atoms
        self.features = nn.Sequential(
            nn.Conv2d(in_channels, 32, kernel_size=8, stride=4, padding=1),
            nn.ReLU(),
            nn.Conv2d(32, 64, kernel_size=4, stride=2),
            nn.ReLU(),
            nn.Conv2d(64, 64, kernel_size=3, stride=1),
            nn.ReLU(),
            nn.Flatten(),
        )
        flat = 64 * conv_output_size(frame_size) ** 2
        self.value_hidden = NoisyLinear(flat, hidden, noisy_std)
        self.value_out = NoisyLinear(hidden, atoms, noisy_std)
        self.adv_hidden = NoisyLinear(flat, hidden, noisy_std)
        self.adv_out = NoisyLinear(hidden, n_actions * atoms, noisy_std)

    def noisy_layers(self) -> dict[str, NoisyLinear]:
        """The noisy layers by name (for noise resampling and per-layer noise-scale logging)."""
        return {n: m for n, m in self.named_modules() if isinstance(m, NoisyLinear)}

    def hidden_layers(self) -> list[NoisyLinear]:
        """The wide first layer of each stream (value, advantage): most of the weights and of the FLOPs."""
        return [self.value_hidden, self.adv_hidden]

    def head_layers(self) -> list[NoisyLinear]:
        """The final layer of each stream (re-initialised by `reset_head`, the paper's D2)."""
        return [self.value_out, self.adv_out]

    def reset_noise(self, generator: torch.Generator | None = None) -> None:
        for layer in self.noisy_layers().values():
            layer.reset_noise(generator)

    @staticmethod
    def preprocess(obs: torch.Tensor) -> torch.Tensor:
        """uint8 stacks -> float32 pixel values / 255 (in the memory layout they come in)."""
        return obs.to(torch.float32) * (1.0 / 255.0)

    def head(self, hidden_value: torch.Tensor, hidden_adv: torch.Tensor, noisy: bool = True) -> torch.Tensor:
        """Atom logits (B, A, Z) from the two streams' hidden activations (after their ReLU)."""
        v = self.value_out(hidden_value, noisy).view(-1, 1, self.atoms)
        a = self.adv_out(hidden_adv, noisy).view(-1, self.n_actions, self.atoms)
        return v + a - a.mean(dim=1, keepdim=True)

    def forward(self, obs: torch.Tensor, noisy: bool = True) -> torch.Tensor:
        """Atom logits from uint8 stacks or from already `preprocess`ed input."""
        x = self.preprocess(obs) if obs.dtype == torch.uint8 else obs
        h = self.features(x)
        return self.head(torch.relu(self.value_hidden(h, noisy)), torch.relu(self.adv_hidden(h, noisy)), noisy)
