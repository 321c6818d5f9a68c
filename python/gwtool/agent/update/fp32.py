"""The float32 speed path: the plain step's arithmetic with fewer FLOPs and fewer passes over memory.

- Noisy weights materialised once per update, W = mu + sigma * (eps_out outer eps_in): at batch 32 and
  more one elementwise pass is far cheaper than the factored form's second GEMM per layer. The online
  net's W serves both its gradient forward and its no-grad double-Q forward.
- Channels-last convolutions (oneDNN's fast float32 layout on AVX2 as on AVX-512).
- The next states' online and target forwards share one preprocessed input; the target forward can run
  on a helper thread (`parallel_target`), overlapping the online passes.
- Clipping skips the no-op scaling pass below the limit; the soft update is one foreach lerp.
Nothing here depends on a CPU feature beyond what torch's float32 kernels use anyway.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor

import torch
from torch.nn import functional as F

from gwtool.agent.loss import LossTerms, expected_q
from gwtool.agent.network import RainbowNetwork
from gwtool.agent.replay import ReplayBatch
from gwtool.agent.update.plain import PlainStep

Hidden = list[tuple[torch.Tensor, torch.Tensor]]  # (weight, bias) of the value and advantage hidden layers


def materialised(net: RainbowNetwork) -> Hidden:
    """The noisy (weight, bias) of each stream's wide hidden layer under the net's current noise."""
    return [(layer.materialised_weight(), layer.noisy_bias()) for layer in net.hidden_layers()]


def forward_with(net: RainbowNetwork, x: torch.Tensor, hidden: Hidden) -> torch.Tensor:
    """Atom logits of preprocessed input with the given hidden-layer weights (the small head layers as they are)."""
    h = net.features(x)
    (w_v, b_v), (w_a, b_a) = hidden
    return net.head(torch.relu(F.linear(h, w_v, b_v)), torch.relu(F.linear(h, w_a, b_a)))


class Fp32Step(PlainStep):
    """Same update as PlainStep in float32, faster (see the module docstring)."""

    name = "fp32"

    def __init__(self, online, target, optimizer, config, z) -> None:
        super().__init__(online, target, optimizer, config, z)
        for net in (online, target):
            net.to(memory_format=torch.channels_last)
        self._helper = ThreadPoolExecutor(1, thread_name_prefix="gwtool-target") if config.parallel_target else None

    def _input(self, obs: torch.Tensor) -> torch.Tensor:
        return self.online.preprocess(obs.contiguous(memory_format=torch.channels_last))

    @torch.inference_mode()
    def logits(self, obs: torch.Tensor, noisy: bool) -> torch.Tensor:
        # one observation: the factored noisy forward reads each weight matrix once, which is what counts here
        return self.online(self._input(obs), noisy)

    @torch.no_grad()
    def _target_probs(self, next_x: torch.Tensor) -> torch.Tensor:
        return torch.softmax(forward_with(self.target, next_x, materialised(self.target)), dim=-1)

    def __call__(self, batch: ReplayBatch) -> tuple[LossTerms, float]:
        b = batch.actions.shape[0]
        x = self._input(batch.all_obs)  # obs, next_obs_1, next_obs_n
        future: Future | None = self._helper.submit(self._target_probs, x[b:]) if self._helper else None
        hidden = materialised(self.online)
        logits = forward_with(self.online, x[:b], hidden)
        with torch.no_grad():  # double Q: the online net (same W, no graph) selects, the target net evaluates
            q_next = expected_q(forward_with(self.online, x[b:], [(w.detach(), c.detach()) for w, c in hidden]), self.z)
            probs = self._target_probs(x[b:]) if future is None else future.result()
            target_1, target_n = self.project(batch, probs[torch.arange(2 * b, device=probs.device), q_next.argmax(1)])
        terms = self.loss(logits, batch, target_1, target_n)
        self.optimizer.zero_grad(set_to_none=True)
        terms.total.backward()
        grad_norm = self.clip_gradients()
        self.optimizer.step()
        self.soft_update()
        return terms, grad_norm

    @torch.no_grad()
    def clip_gradients(self) -> float:
        """Global gradient-norm clipping as torch's clip_grad_norm_, without its no-op scaling pass below the limit."""
        grads = [p.grad for p in self.online.parameters() if p.grad is not None]
        total = float(torch.linalg.vector_norm(torch.stack(torch._foreach_norm(grads))))
        if total > self.config.grad_clip:
            torch._foreach_mul_(grads, self.config.grad_clip / (total + 1e-6))
        return total

    @torch.no_grad()
    def soft_update(self) -> None:
        torch._foreach_lerp_(list(self.target.parameters()), list(self.online.parameters()), self.config.tau)
