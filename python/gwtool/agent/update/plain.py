"""The paper's update written plainly: the reference every faster update step is tested against.

One gradient step of Rainbow + DQfD (Table A1): the online net's atom logits of the sampled states;
double-Q targets for the 1-step and n-step next states (the online net selects the action, the target
net evaluates it) projected onto the support; cross-entropies weighted by importance, DQfD's margin on
demonstration rows; global gradient-norm clipping; Adam (its weight decay is the only L2 term); the soft
target update. Noise is drawn by the caller before the step.
"""

from __future__ import annotations

import torch
from torch import nn

from gwtool.agent.config import AgentConfig
from gwtool.agent.loss import LossTerms, dqfd_loss, expected_q, project_hat
from gwtool.agent.network import RainbowNetwork
from gwtool.agent.replay import ReplayBatch


class PlainStep:
    """Float32, every pass as written, torch's Adam: readable, and the baseline of the speed paths.

    An update step owns how the networks run (for acting too); the agent owns what they are, the noise,
    the optimiser (whose state is all a checkpoint keeps) and the replay.
    """

    name = "plain"

    def __init__(
        self,
        online: RainbowNetwork,
        target: RainbowNetwork,
        optimizer: torch.optim.Optimizer,
        config: AgentConfig,
        z: torch.Tensor,
    ) -> None:
        self.online, self.target, self.optimizer, self.config, self.z = online, target, optimizer, config, z

    @torch.inference_mode()
    def logits(self, obs: torch.Tensor, noisy: bool) -> torch.Tensor:
        """Online atom logits of uint8 stacks (B, C, H, W) for acting (noisy) or evaluation (mean weights)."""
        return self.online(obs, noisy)

    def refresh(self) -> None:
        """Re-derive anything cached from the weights after they changed outside the step (load, head reset)."""

    def __call__(self, batch: ReplayBatch) -> tuple[LossTerms, float]:
        """One gradient step; returns the loss terms and the gradient norm before clipping."""
        logits = self.online(batch.obs)
        target_1, target_n = self.targets(batch)
        terms = self.loss(logits, batch, target_1, target_n)
        self.optimizer.zero_grad(set_to_none=True)
        terms.total.backward()
        grad_norm = float(nn.utils.clip_grad_norm_(self.online.parameters(), self.config.grad_clip))
        self.optimizer.step()
        self.soft_update()
        return terms, grad_norm

    @torch.no_grad()
    def targets(self, batch: ReplayBatch) -> tuple[torch.Tensor, torch.Tensor]:
        """Projected double-Q target distributions (B, Z) of the one-step and the n-step next states."""
        next_obs = torch.cat([batch.next_obs_1, batch.next_obs_n])
        best = expected_q(self.online(next_obs), self.z).argmax(1)
        probs = torch.softmax(self.target(next_obs), dim=-1)
        return self.project(batch, probs[torch.arange(len(best), device=best.device), best])

    def project(self, batch: ReplayBatch, next_probs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Project the evaluated next-state distributions (2B, Z), 1-step rows first, onto the support."""
        b = batch.actions.shape[0]
        returns = torch.cat([batch.rewards, batch.returns_n])
        discounts = torch.cat([torch.full((b,), self.config.gamma, device=batch.discount_n.device), batch.discount_n])
        done = torch.cat([batch.done_1, batch.done_n])
        m = project_hat(next_probs, returns, discounts, done, self.z)
        return m[:b], m[b:]

    def loss(
        self, logits: torch.Tensor, batch: ReplayBatch, target_1: torch.Tensor, target_n: torch.Tensor
    ) -> LossTerms:
        c = self.config
        return dqfd_loss(
            logits, batch.actions, target_1, target_n, batch.weights, batch.is_demo, self.z,
            margin=c.margin, one_step_weight=c.one_step_weight, n_step_weight=c.n_step_weight,
            margin_weight=c.margin_weight,
        )

    @torch.no_grad()
    def soft_update(self) -> None:
        """theta_target <- (1 - tau) theta_target + tau theta_online, over parameters only (noise buffers untouched)."""
        for t, o in zip(self.target.parameters(), self.online.parameters()):
            t.lerp_(o, self.config.tau)
