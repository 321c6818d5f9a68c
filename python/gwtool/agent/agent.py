"""RainbowAgent: acting, prioritised DQfD updates, demonstration pre-training, checkpoints."""

from __future__ import annotations

import copy
import io
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from gwtool import __version__
from gwtool.agent.checkpoint_checks import check_keys, check_meta, check_replay, check_weights
from gwtool.agent.config import AgentConfig
from gwtool.agent.footprint import check_fits
from gwtool.agent.fused import FusedStep
from gwtool.agent.loss import dqfd_loss, expected_q, project_hat, support
from gwtool.agent.network import ARCHITECTURE, RainbowNetwork
from gwtool.agent.replay import PrioritizedReplay, ReplayBatch
from gwtool.errors import GwtoolError
from gwtool.fileio import atomic_write_bytes

CHECKPOINT_FORMAT = "gwtool-agent"
CHECKPOINT_VERSION = 1


def bf16_supported() -> bool:
    """Whether this CPU runs bf16 matrix products natively (AVX-512-bf16 / AMX)."""
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False


class RainbowAgent:
    """Rainbow (dueling, C51, noisy, PER, n-step, double-Q) with DQfD demonstrations, on the CPU.

    Noise: `update` draws fresh, independent noise for the online and the target network before every
    gradient step; `act` reuses the online network's current noise; `act_greedy` uses mean weights only.
    """

    def __init__(
        self,
        config: AgentConfig | None = None,
        obs_shape: tuple[int, int, int] = (4, 84, 84),
        n_actions: int = 3,
        with_replay: bool = True,
    ) -> None:
        self.config = config = config or AgentConfig()
        self.obs_shape = tuple(int(s) for s in obs_shape)
        self.n_actions = int(n_actions)
        if len(self.obs_shape) != 3 or self.obs_shape[1] != self.obs_shape[2]:
            raise GwtoolError(f"observation shape must be (stack, H, H), got {self.obs_shape}")
        self.bf16 = config.precision == "bf16" and bf16_supported()
        with torch.random.fork_rng():
            torch.manual_seed(config.seed)
            self.online = RainbowNetwork(
                self.obs_shape[0], self.obs_shape[1], self.n_actions, config.atoms, config.hidden, config.noisy_std
            )
        self.online.bf16 = self.bf16
        if config.channels_last:
            self.online.channels_last = True
            self.online.to(memory_format=torch.channels_last)
        self.target = copy.deepcopy(self.online)
        for p in self.target.parameters():
            p.requires_grad_(False)
        self.generator = torch.Generator().manual_seed(config.seed + 1)
        self.online.reset_noise(self.generator)
        self.target.reset_noise(self.generator)
        self.optimizer = self._make_optimizer()
        # bf16 fast path: the four wide matrices are read through bf16 copies and stepped by one fused pass
        self.fused = FusedStep(compile=True) if (self.bf16 and config.fused_step) else None
        self._wide = [(o, t) for o, t in zip(self._wide_layers(self.online), self._wide_layers(self.target))]
        wide_ids = {id(w) for layer in self._wide_layers(self.online) for w in (layer.weight_mu, layer.weight_sigma)}
        pairs = list(zip(self.online.parameters(), self.target.parameters()))
        self._small_pairs = [(o, t) for o, t in pairs if id(o) not in wide_ids]
        self.refresh_shadows()
        self._helper = ThreadPoolExecutor(1, thread_name_prefix="gwtool-target") if config.parallel_target else None
        self.z = support(config.atoms, config.v_min, config.v_max)
        self.updates = 0
        self.replay = (
            PrioritizedReplay.from_config(config, self.obs_shape[1:], self.obs_shape[0]) if with_replay else None
        )

    @staticmethod
    def _wide_layers(net: RainbowNetwork) -> list:
        return [net.value_hidden, net.adv_hidden]

    @torch.no_grad()
    def refresh_shadows(self) -> None:
        """(Re)build the bf16 copies of the wide layers from the float32 masters (after init, load, edits)."""
        for online, target in self._wide:
            for layer, grad in ((online, True), (target, False)):
                layer.shadow = None
                if self.fused is not None:  # only the online mu copy takes gradients (sigma's follow from it)
                    layer.shadow = (
                        layer.weight_mu.detach().to(torch.bfloat16).requires_grad_(grad),
                        layer.weight_sigma.detach().to(torch.bfloat16),
                    )

    def _make_optimizer(self) -> torch.optim.Optimizer:
        c = self.config
        return torch.optim.Adam(
            self.online.parameters(), lr=c.lr, eps=c.adam_eps, weight_decay=c.weight_decay, fused=True
        )

    # ------------------------------------------------------------------ acting
    def _obs_tensor(self, obs: np.ndarray | torch.Tensor) -> torch.Tensor:
        x = torch.as_tensor(obs)
        if x.dim() == 3:
            x = x.unsqueeze(0)
        if tuple(x.shape[1:]) != self.obs_shape:
            raise GwtoolError(f"observation shape {tuple(x.shape[1:])} does not match the agent's {self.obs_shape}")
        return x

    @torch.inference_mode()
    def q_values(self, obs: np.ndarray | torch.Tensor, noisy: bool = False) -> np.ndarray:
        """Expected Q (A,) for one observation or (B, A) for a batch."""
        x = self._obs_tensor(obs)
        q = expected_q(self.online(x, noisy=noisy), self.z).numpy()
        return q[0] if np.ndim(obs) == 3 else q

    def act(self, obs: np.ndarray | torch.Tensor) -> int:
        """Exploring action: argmax of Q under the online network's current noise sample."""
        return int(np.argmax(self.q_values(obs, noisy=True)))

    def act_greedy(self, obs: np.ndarray | torch.Tensor) -> int:
        """Evaluation action: argmax of Q with the mean weights (deterministic, no noise)."""
        return int(np.argmax(self.q_values(obs, noisy=False)))

    def resample_noise(self) -> None:
        """Draw a new noise sample for acting (the training loop may call this, e.g. per episode)."""
        self.online.reset_noise(self.generator)

    # ---------------------------------------------------------------- learning
    @torch.no_grad()
    def _target_probs(self, next_obs: torch.Tensor) -> torch.Tensor:
        """Target-network atom probabilities (2B, A, Z) of the next states (runs on the helper thread too)."""
        return torch.softmax(self.target(next_obs).float(), dim=-1)

    @torch.no_grad()
    def targets(
        self, batch: ReplayBatch, next_obs: torch.Tensor | None = None, target_probs: Future | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Projected double-Q target distributions for the one-step and n-step next states (B, Z) each.

        `next_obs` (2B, ...) may be given already preprocessed; it is shared by the online and target nets.
        `target_probs` may be a future of `_target_probs(next_obs)` computed concurrently.
        """
        b = batch.actions.shape[0]
        if next_obs is None:
            next_obs = self.online.preprocess(batch.all_obs[b:])
        best = expected_q(self.online(next_obs), self.z).argmax(1)
        probs = self._target_probs(next_obs) if target_probs is None else target_probs.result()
        probs = probs[torch.arange(2 * b), best]
        returns = torch.cat([batch.rewards, batch.returns_n])
        discounts = torch.cat([torch.full((b,), self.config.gamma), batch.discount_n])
        done = torch.cat([batch.done_1, batch.done_n])
        m = project_hat(probs, returns, discounts, done, self.z)
        return m[:b], m[b:]

    def update(self, demo_only: bool = False, batch: ReplayBatch | None = None) -> dict[str, float]:
        """One gradient step on a prioritised batch; returns the logged quantities."""
        c = self.config
        if batch is None:
            if self.replay is None:
                raise GwtoolError("agent has no replay buffer")
            batch = self.replay.sample(c.batch_size, demo_only=demo_only)
        self.online.reset_noise(self.generator)
        self.target.reset_noise(self.generator)
        # One autocast region for the whole step: the grad forward runs first so autocast's weight cache
        # holds the online weights' bf16 casts with their autograd history, and the no-grad double-Q
        # forward on the next states reuses them instead of casting the 3136x512 matrices again.
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.bf16):
            x = self.online.preprocess(batch.all_obs)
            b = batch.actions.shape[0]
            # the target network's forward needs nothing from this step's online passes: overlap it
            future = self._helper.submit(self._target_probs, x[b:]) if self._helper is not None else None
            logits = self.online(x[:b])
            target_1, target_n = self.targets(batch, x[b:], future)
        terms = dqfd_loss(
            logits,
            batch.actions,
            target_1,
            target_n,
            batch.weights,
            batch.is_demo,
            self.z,
            margin=c.margin,
            one_step_weight=c.one_step_weight,
            n_step_weight=c.n_step_weight,
            margin_weight=c.margin_weight,
        )
        self.optimizer.zero_grad(set_to_none=True)
        terms.total.backward()
        if self.fused is None:
            grad_norm = self._clip_gradients()
            self.optimizer.step()
            self.soft_update()
        else:
            grad_norm = self._fused_step()
        self.updates += 1
        priorities = terms.priorities.numpy()
        if self.replay is not None and batch.indices is not None:
            self.replay.update_priorities(batch.indices, priorities)
        out = {
            "loss": float(terms.total.detach()),
            "ce_1": float(terms.ce_1),
            "ce_n": float(terms.ce_n),
            "margin": float(terms.margin),
            "mean_q": float(terms.q_taken.mean()),
            "priority": float(priorities.mean()),
            "grad_norm": grad_norm,
            "demo_fraction": float(batch.is_demo.float().mean()),
            "beta": self.replay.beta if self.replay is not None else float("nan"),
        }
        return out

    @torch.no_grad()
    def _clip_gradients(self) -> float:
        """Global gradient-norm clipping as torch's clip_grad_norm_, skipping the no-op scaling pass below the limit."""
        grads = [p.grad for p in self.online.parameters() if p.grad is not None]
        total = float(torch.linalg.vector_norm(torch.stack(torch._foreach_norm(grads))))
        if total > self.config.grad_clip:
            torch._foreach_mul_(grads, self.config.grad_clip / (total + 1e-6))
        return total

    @torch.no_grad()
    def soft_update(self) -> None:
        """theta_target <- (1 - tau) theta_target + tau theta_online, over parameters only (noise buffers untouched)."""
        torch._foreach_lerp_(list(self.target.parameters()), list(self.online.parameters()), self.config.tau)
        self.refresh_shadows()

    @torch.no_grad()
    def _fused_step(self) -> float:
        """Clip, Adam and soft update with the wide matrices' gradients taken from their bf16 copies.

        Small parameters go through torch's fused Adam and a foreach lerp; the wide ones through one compiled
        pass with the same arithmetic, keeping their moments in the torch optimiser's state.
        """
        c = self.config
        small = [p.grad for p in self.online.parameters() if p.grad is not None]
        squares = [self.fused.squared_norms(o.shadow[0].grad, o.eps_out, o.eps_in) for o, _ in self._wide]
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
            grad_mu = online.shadow[0].grad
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
                    online.shadow[i].data, target.shadow[i].data,
                    scale_t, step_size, bc2_sqrt, c.tau, group["weight_decay"], beta1, beta2, group["eps"],
                )
            online.shadow[0].grad = None
        return total

    def noise_scales(self) -> dict[str, float]:
        """Mean |sigma_w| of each noisy layer of the online network."""
        return {f"noise/{name}": layer.noise_scale() for name, layer in self.online.noisy_layers().items()}

    def pretrain(self, steps: int | None = None, callback: Callable[[int, dict[str, float]], None] | None = None) -> dict[str, float]:
        """DQfD pre-training: `steps` updates on demonstration transitions only; noise and optimiser carry on after it."""
        steps = self.config.pretrain_steps if steps is None else int(steps)
        if self.replay is None or self.replay.demo_transitions == 0:
            raise GwtoolError("pre-training needs demonstrations in the replay buffer")
        logs: dict[str, float] = {}
        for i in range(steps):
            logs = self.update(demo_only=True)
            if callback is not None:
                callback(i, logs)
        return logs

    def reset_head(self) -> None:
        """Re-initialise the final layer of both dueling streams (the paper's D2), in online and target."""
        with torch.random.fork_rng():
            torch.manual_seed(self.config.seed + 7919 + self.updates)
            for layer in self.online.head_layers():
                layer.reset_parameters()
        for src, dst in zip(self.online.head_layers(), self.target.head_layers()):
            dst.load_state_dict(src.state_dict())
        for layer in self.online.head_layers():
            for p in layer.parameters():
                self.optimizer.state.pop(p, None)
        self.online.reset_noise(self.generator)
        self.refresh_shadows()

    # ------------------------------------------------------------- checkpoints
    def metadata(self) -> dict[str, Any]:
        """What a checkpoint must match to be loaded: architecture, observation spec, actions, atoms."""
        c = self.config
        return {
            "format": CHECKPOINT_FORMAT,
            "format_version": CHECKPOINT_VERSION,
            "gwtool_version": __version__,
            "architecture": ARCHITECTURE,
            "hidden": c.hidden,
            "observation": {"shape": list(self.obs_shape), "dtype": "uint8"},
            "n_actions": self.n_actions,
            "atoms": c.atoms,
            "v_min": c.v_min,
            "v_max": c.v_max,
        }

    def state_dict(self, include_replay: bool = False) -> dict[str, Any]:
        """Everything to resume training: networks (with noise), optimiser, counters, RNG states, optionally replay."""
        state: dict[str, Any] = {
            "meta": self.metadata(),
            "config": self.config.to_dict(),
            "online": self.online.state_dict(),
            "target": self.target.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "updates": self.updates,
            "generator": self.generator.get_state(),
        }
        if include_replay and self.replay is not None:
            state["replay"] = self.replay.state_dict()
        return state

    def save(self, path: str | Path, extra: dict[str, Any] | None = None, include_replay: bool = False) -> Path:
        """Write an atomic checkpoint; `extra` metadata (stage, phantom id and hash, ...) is stored under meta."""
        state = self.state_dict(include_replay)
        if extra:
            state["meta"] = {**state["meta"], **extra}
        buf = io.BytesIO()
        torch.save(state, buf)
        atomic_write_bytes(path, buf.getvalue())
        return Path(path)

    def check_compatible(self, meta: dict[str, Any], path: object) -> None:
        """Raise GwtoolError when a checkpoint's architecture or observation spec differs from this agent's."""
        mine = self.metadata()
        for key in ("architecture", "hidden", "observation", "n_actions", "atoms", "v_min", "v_max"):
            if meta.get(key) != mine[key]:
                raise GwtoolError(
                    f"checkpoint {key} {meta.get(key)!r} does not match this agent's {mine[key]!r}", path
                )

    def load_state_dict(self, state: dict[str, Any], path: object = None, weights_only: bool = False) -> None:
        """Restore a state (after `check_compatible`); `weights_only` restores the networks and nothing else.
        Every part is checked (keys, shapes, finite weights) before any is loaded."""
        check_keys(state, {"meta": dict, "online": dict, "target": dict}, path)
        self.check_compatible(state["meta"], path)
        check_weights(state["online"], self.online, "online", path)
        check_weights(state["target"], self.target, "target", path)
        if not weights_only:
            check_keys(state, {"optimizer": dict, "updates": int, "generator": torch.Tensor}, path)
            if "replay" in state and self.replay is not None:
                check_replay(state["replay"], self.replay, path)
        self.online.load_state_dict(state["online"])
        self.target.load_state_dict(state["target"])
        self.refresh_shadows()
        if weights_only:
            return
        try:
            self.optimizer.load_state_dict(state["optimizer"])
            self.generator.set_state(state["generator"])
            if "replay" in state and self.replay is not None:
                self.replay.load_state_dict(state["replay"])
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            raise GwtoolError(f"checkpoint state does not fit this agent ({type(exc).__name__}: "
                              f"{str(exc).splitlines()[0] if str(exc) else ''})", path) from None
        self.updates = int(state["updates"])

    def load_weights(self, path: str | Path) -> dict[str, Any]:
        """Initialise this agent's networks from a checkpoint (transfer learning); returns its metadata."""
        state = read_checkpoint(path)
        self.load_state_dict(state, path, weights_only=True)
        return state["meta"]

    @classmethod
    def load(
        cls,
        path: str | Path,
        obs_shape: tuple[int, int, int] | None = None,
        n_actions: int | None = None,
        with_replay: bool = False,
        config_overrides: dict[str, Any] | None = None,
    ) -> "RainbowAgent":
        """Rebuild an agent from a checkpoint; a differing obs_shape or n_actions, if given, is a GwtoolError."""
        state = read_checkpoint(path)
        meta = state["meta"]
        saved_shape = tuple(meta["observation"]["shape"])
        if obs_shape is not None and tuple(obs_shape) != saved_shape:
            raise GwtoolError(f"checkpoint observation shape {saved_shape} does not match {tuple(obs_shape)}", path)
        if n_actions is not None and int(n_actions) != meta["n_actions"]:
            raise GwtoolError(f"checkpoint has {meta['n_actions']} actions, expected {n_actions}", path)
        config = AgentConfig.from_dict({**state["config"], **(config_overrides or {})}, path)
        try:
            check_fits(config, saved_shape, meta["n_actions"], with_replay)
        except ValueError as exc:
            raise GwtoolError(f"checkpoint config: {exc}", path) from None
        agent = cls(config, saved_shape, meta["n_actions"], with_replay=with_replay)
        agent.load_state_dict(state, path)
        return agent


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """Load a checkpoint file; anything that is not a gwtool agent checkpoint raises GwtoolError."""
    path = Path(path)
    if not path.is_file():
        raise GwtoolError("no such checkpoint file", path)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for truncated or foreign files
        raise GwtoolError(f"not a readable checkpoint ({exc.__class__.__name__})", path) from None
    meta = state.get("meta") if isinstance(state, dict) else None
    if not isinstance(meta, dict) or meta.get("format") != CHECKPOINT_FORMAT:
        raise GwtoolError("not a gwtool agent checkpoint", path)
    for key in ("format_version", "architecture", "observation", "n_actions", "atoms"):
        if key not in meta:
            raise GwtoolError(f"checkpoint metadata lacks {key!r}", path)
    check_meta(meta, path)
    if meta["format_version"] > CHECKPOINT_VERSION:
        raise GwtoolError(f"checkpoint format version {meta.get('format_version')} is newer than this gwtool reads", path)
    if meta["architecture"] != ARCHITECTURE:
        raise GwtoolError(f"checkpoint architecture {meta['architecture']!r} is not {ARCHITECTURE!r}", path)
    check_keys(state, {"config": dict, "online": dict, "target": dict}, path)
    return state
