"""The bf16 speed path for CPUs that multiply bf16 natively (AMX, AVX-512-bf16).

On top of the float32 path's layout: convolutions and the two wide hidden layers run under bf16
autocast; the wide layers read bf16 copies of their float32 masters, and only the online mu copy takes a
gradient, because with shared noise dL/dsigma_w = dL/dmu_w * (eps_out outer eps_in) exactly. One
compiled pass per wide matrix then does Adam, the soft update and the refresh of the bf16 copies
(`gwtool.agent.update.fused`); the small parameters take torch's fused Adam and a foreach lerp. The
output layers and everything after the logits stay float32. Adam's moments live in the torch
optimiser's state, so a checkpoint does not depend on the step that wrote it.
"""

from __future__ import annotations

from concurrent.futures import Future

import torch
from torch.nn import functional as F

from gwtool.agent.loss import LossTerms, expected_q
from gwtool.agent.network import RainbowNetwork
from gwtool.agent.noisy import NoisyLinear
from gwtool.agent.replay import ReplayBatch
from gwtool.agent.update.fp32 import Fp32Step
from gwtool.agent.update.fused import FusedStep

Copies = tuple[torch.Tensor, torch.Tensor]  # bf16 (mu, sigma) of one wide layer


class SigmaFreeNoisyLinear(torch.autograd.Function):
    """The factored noisy forward whose backward skips the sigma-weight GEMM.

    With shared noise, dL/dsigma_w = eps_out (outer) eps_in * dL/dmu_w exactly, so only dL/dmu_w is
    computed here; the fused optimiser step forms the sigma gradient from it on the fly.
    """

    @staticmethod
    def forward(ctx, x, w_mu, w_sigma, b_mu, b_sigma, eps_in, eps_out):
        ctx.save_for_backward(x, w_mu, w_sigma, eps_in, eps_out)
        y = F.linear(x, w_mu, b_mu)
        noise = F.linear(x * eps_in.to(x.dtype), w_sigma)
        return y + noise * eps_out.to(noise.dtype) + b_sigma * eps_out

    @staticmethod
    def backward(ctx, grad):
        x, w_mu, w_sigma, eps_in, eps_out = ctx.saved_tensors
        g = grad.to(x.dtype)
        grad_x = g @ w_mu + ((g * eps_out.to(g.dtype)) @ w_sigma) * eps_in.to(g.dtype)
        grad_mu = g.t() @ x
        return grad_x, grad_mu, None, g.sum(0).float(), (grad * eps_out).sum(0), None, None


def noisy_linear_with(layer: NoisyLinear, x: torch.Tensor, copies: Copies, noisy: bool) -> torch.Tensor:
    """The layer's factored forward reading its bf16 weight copies; a gradient flows to the mu copy only."""
    w_mu, w_sigma = copies
    if noisy and w_mu.requires_grad and torch.is_grad_enabled():
        return SigmaFreeNoisyLinear.apply(x, w_mu, w_sigma, layer.bias_mu, layer.bias_sigma, layer.eps_in, layer.eps_out)
    y = F.linear(x, w_mu, layer.bias_mu)
    if not noisy:
        return y
    noise = F.linear(x * layer.eps_in.to(x.dtype), w_sigma)
    return y + noise * layer.eps_out.to(noise.dtype) + layer.bias_sigma * layer.eps_out


class Bf16Step(Fp32Step):
    """bf16 autocast, bf16 copies of the wide layers and one compiled optimiser pass for them."""

    name = "bf16"

    def __init__(self, online, target, optimizer, config, z) -> None:
        super().__init__(online, target, optimizer, config, z)
        self.fused = FusedStep(compile=True)
        self._wide = list(zip(online.hidden_layers(), target.hidden_layers()))
        wide = {id(w) for layer in online.hidden_layers() for w in (layer.weight_mu, layer.weight_sigma)}
        self._small_pairs = [(o, t) for o, t in zip(online.parameters(), target.parameters()) if id(o) not in wide]
        self.copies: dict[NoisyLinear, Copies] = {}
        self.refresh()

    @torch.no_grad()
    def refresh(self) -> None:
        """(Re)build the bf16 copies of the wide layers from the float32 masters."""
        for online, target in self._wide:
            self.copies[online] = (online.weight_mu.to(torch.bfloat16).requires_grad_(), online.weight_sigma.to(torch.bfloat16))
            self.copies[target] = (target.weight_mu.to(torch.bfloat16), target.weight_sigma.to(torch.bfloat16))

    def _input(self, obs: torch.Tensor) -> torch.Tensor:
        # bf16 holds 0..255 exactly; convolutions would cast the float32 pixels to bf16 anyway
        return obs.contiguous(memory_format=torch.channels_last).to(torch.bfloat16) * (1.0 / 255.0)

    def _forward(self, net: RainbowNetwork, x: torch.Tensor, noisy: bool = True) -> torch.Tensor:
        with torch.autocast("cpu", dtype=torch.bfloat16):
            h = net.features(x)
            hv = torch.relu(noisy_linear_with(net.value_hidden, h, self.copies[net.value_hidden], noisy))
            ha = torch.relu(noisy_linear_with(net.adv_hidden, h, self.copies[net.adv_hidden], noisy))
        # the small output layers stay float32 so atom logits and expected Q keep full precision
        with torch.autocast("cpu", enabled=False):
            return net.head(hv.float(), ha.float(), noisy)

    @torch.inference_mode()
    def logits(self, obs: torch.Tensor, noisy: bool) -> torch.Tensor:
        return self._forward(self.online, self._input(obs), noisy)

    @torch.no_grad()
    def _target_probs(self, next_x: torch.Tensor) -> torch.Tensor:
        return torch.softmax(self._forward(self.target, next_x), dim=-1)

    def __call__(self, batch: ReplayBatch) -> tuple[LossTerms, float]:
        b = batch.actions.shape[0]
        # One autocast region for the whole step: the grad forward runs first so autocast's weight cache
        # holds the online convolutions' bf16 casts, and the no-grad double-Q forward reuses them.
        with torch.autocast("cpu", dtype=torch.bfloat16):
            x = self._input(batch.all_obs)
            future: Future | None = self._helper.submit(self._target_probs, x[b:]) if self._helper else None
            logits = self._forward(self.online, x[:b])
            with torch.no_grad():
                best = expected_q(self._forward(self.online, x[b:]), self.z).argmax(1)
                probs = self._target_probs(x[b:]) if future is None else future.result()
                target_1, target_n = self.project(batch, probs[torch.arange(2 * b, device=probs.device), best])
        terms = self.loss(logits, batch, target_1, target_n)
        self.optimizer.zero_grad(set_to_none=True)
        terms.total.backward()
        return terms, self._fused_step()

    @torch.no_grad()
    def soft_update(self) -> None:
        super().soft_update()
        self.refresh()

    @torch.no_grad()
    def _fused_step(self) -> float:
        """Clip, Adam and soft update, the wide matrices' gradients taken from their bf16 mu copies.

        Small parameters go through torch's fused Adam and a foreach lerp; the wide ones through one compiled
        pass with the same arithmetic, keeping their moments in the torch optimiser's state.
        """
        c = self.config
        small = [p.grad for p in self.online.parameters() if p.grad is not None]
        squares = [self.fused.squared_norms(self.copies[o][0].grad, o.eps_out, o.eps_in) for o, _ in self._wide]
        squares += [n.square() for n in torch._foreach_norm(small)]
        total = float(torch.cat([q.reshape(-1) for q in squares]).sum().sqrt())
        scale = c.grad_clip / (total + 1e-6) if total > c.grad_clip else 1.0
        if scale < 1.0:
            torch._foreach_mul_(small, scale)
        self.optimizer.step()  # the wide masters have no .grad, so torch's Adam skips them
        torch._foreach_lerp_([t for _, t in self._small_pairs], [o for o, _ in self._small_pairs], c.tau)
        group = self.optimizer.param_groups[0]
        beta1, beta2 = group["betas"]
        scale_t = torch.tensor(scale)
        for online, target in self._wide:
            grad_mu = self.copies[online][0].grad
            ones_out, ones_in = torch.ones_like(online.eps_out), torch.ones_like(online.eps_in)
            for i, (name, row, col) in enumerate(
                (("weight_mu", ones_out, ones_in), ("weight_sigma", online.eps_out, online.eps_in))
            ):
                p, t = getattr(online, name), getattr(target, name)
                state = self.optimizer.state[p]
                if not state:  # torch.optim.Adam's lazy state layout (fused: float32 step tensor)
                    state["step"] = torch.tensor(0.0, dtype=torch.float32)
                    state["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                    state["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                state["step"] += 1
                step = float(state["step"])
                step_size = torch.tensor(group["lr"] / (1.0 - beta1**step))
                bc2_sqrt = torch.tensor((1.0 - beta2**step) ** 0.5)
                self.fused(
                    p.data, grad_mu, row, col, state["exp_avg"], state["exp_avg_sq"], t.data,
                    self.copies[online][i].data, self.copies[target][i].data,
                    scale_t, step_size, bc2_sqrt, c.tau, group["weight_decay"], beta1, beta2, group["eps"],
                )
            self.copies[online][0].grad = None
        return total
