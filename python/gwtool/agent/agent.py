"""RainbowAgent: acting, prioritised DQfD updates, demonstration pre-training, checkpoints."""

from __future__ import annotations

import copy
import io
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from gwtool import __version__
from gwtool.agent.checkpoint_checks import check_keys, check_meta, check_replay, check_weights
from gwtool.agent.config import AgentConfig
from gwtool.agent.footprint import check_fits
from gwtool.agent.loss import expected_q, support
from gwtool.agent.network import ARCHITECTURE, RainbowNetwork
from gwtool.agent.replay import PrioritizedReplay, ReplayBatch
from gwtool.agent.update import make_step
from gwtool.errors import GwtoolError
from gwtool.fileio import atomic_write_bytes

CHECKPOINT_FORMAT = "gwtool-agent"
CHECKPOINT_VERSION = 1


def resolve_device(device: str | torch.device | None = "cpu") -> torch.device:
    """"auto" -> cuda when torch sees a CUDA device, else cpu; "cuda" without one is a GwtoolError."""
    name = str(device or "cpu")
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(name)
    except RuntimeError:
        raise GwtoolError(f"unknown device {name!r}; choose auto, cpu or cuda") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise GwtoolError(f"device {name!r} requested but torch {torch.__version__} sees no CUDA device "
                          "(a CPU build, or no GPU on this machine); use --device cpu or auto")
    if dev.type not in ("cpu", "cuda"):
        raise GwtoolError(f"unsupported device {name!r}; choose auto, cpu or cuda")
    return dev


class RainbowAgent:
    """Rainbow (dueling, C51, noisy, PER, n-step, double-Q) with DQfD demonstrations, on the CPU.

    Noise: `update` draws fresh, independent noise for the online and the target network before every
    gradient step; `act` reuses the online network's current noise; `act_greedy` uses mean weights only.
    How the networks run (float32 reference, float32 or bf16 speed paths) is the update step's business
    (`self.step`, chosen by `config.update_step`; see gwtool.agent.update); all steps share one torch Adam.
    """

    def __init__(
        self,
        config: AgentConfig | None = None,
        obs_shape: tuple[int, int, int] = (4, 84, 84),
        n_actions: int = 3,
        with_replay: bool = True,
        device: str | torch.device = "cpu",
    ) -> None:
        self.config = config = config or AgentConfig()
        self.device = resolve_device(device)  # networks and batches live here; the replay stays in host memory
        self.obs_shape = tuple(int(s) for s in obs_shape)
        self.n_actions = int(n_actions)
        if len(self.obs_shape) != 3 or self.obs_shape[1] != self.obs_shape[2]:
            raise GwtoolError(f"observation shape must be (stack, H, H), got {self.obs_shape}")
        with torch.random.fork_rng():
            torch.manual_seed(config.seed)
            self.online = RainbowNetwork(
                self.obs_shape[0], self.obs_shape[1], self.n_actions, config.atoms, config.hidden, config.noisy_std
            )
        self.online.to(self.device)
        self.target = copy.deepcopy(self.online)
        for p in self.target.parameters():
            p.requires_grad_(False)
        self.generator = torch.Generator(self.device).manual_seed(config.seed + 1)
        self.online.reset_noise(self.generator)
        self.target.reset_noise(self.generator)
        self.optimizer = torch.optim.Adam(
            self.online.parameters(), lr=config.lr, eps=config.adam_eps, weight_decay=config.weight_decay, fused=True
        )
        self.z = support(config.atoms, config.v_min, config.v_max).to(self.device)
        self.step = make_step(config, self.online, self.target, self.optimizer, self.z)
        self.updates = 0
        self.replay = (
            PrioritizedReplay.from_config(config, self.obs_shape[1:], self.obs_shape[0]) if with_replay else None
        )

    def weights_changed(self) -> None:
        """Tell the update step that online/target weights were edited by hand (load and reset_head do it)."""
        self.step.refresh()

    # ------------------------------------------------------------------ acting
    def _obs_tensor(self, obs: np.ndarray | torch.Tensor) -> torch.Tensor:
        x = torch.as_tensor(obs)
        if x.dim() == 3:
            x = x.unsqueeze(0)
        if tuple(x.shape[1:]) != self.obs_shape:
            raise GwtoolError(f"observation shape {tuple(x.shape[1:])} does not match the agent's {self.obs_shape}")
        return x.to(self.device)

    def q_values(self, obs: np.ndarray | torch.Tensor, noisy: bool = False) -> np.ndarray:
        """Expected Q (A,) for one observation or (B, A) for a batch."""
        q = expected_q(self.step.logits(self._obs_tensor(obs), noisy), self.z).cpu().numpy()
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
    def update(self, demo_only: bool = False, batch: ReplayBatch | None = None) -> dict[str, float]:
        """One gradient step on a prioritised batch; returns the logged quantities."""
        c = self.config
        if batch is None:
            if self.replay is None:
                raise GwtoolError("agent has no replay buffer")
            batch = self.replay.sample(c.batch_size, demo_only=demo_only)
        if self.device.type != "cpu":
            batch = batch.to(self.device)
        self.online.reset_noise(self.generator)
        self.target.reset_noise(self.generator)
        terms, grad_norm = self.step(batch)  # forwards, loss, backward, clipping, Adam, soft target update
        self.updates += 1
        priorities = terms.priorities.cpu().numpy()
        if self.replay is not None and batch.indices is not None:
            self.replay.update_priorities(batch.indices, priorities)
        return {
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
        self.weights_changed()

    def reset_noise_scale(self) -> None:
        """NoisyNet's sigma back to its initial value in every noisy layer, online and target, with the
        optimiser's moments of sigma dropped: a transferred network explores its new stage with fresh noise,
        not the noise its source run learned to shrink (a P2 model keeps 35-56 % of it)."""
        targets = self.target.noisy_layers()
        for name, layer in self.online.noisy_layers().items():
            layer.reset_sigma()
            targets[name].reset_sigma()
            for p in (layer.weight_sigma, layer.bias_sigma):
                self.optimizer.state.pop(p, None)
        self.online.reset_noise(self.generator)
        self.weights_changed()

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
        self.weights_changed()
        if weights_only:
            return
        self.updates = int(state["updates"])
        try:
            self.optimizer.load_state_dict(state["optimizer"])
            if state["generator"].numel() == self.generator.get_state().numel():
                self.generator.set_state(state["generator"])
            else:  # saved on another device type: that generator's state does not fit; reseed from the update count
                self.generator.manual_seed(self.config.seed + 1 + self.updates)
            if "replay" in state and self.replay is not None:
                self.replay.load_state_dict(state["replay"])
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            raise GwtoolError(f"checkpoint state does not fit this agent ({type(exc).__name__}: "
                              f"{str(exc).splitlines()[0] if str(exc) else ''})", path) from None

    def load_weights(self, path: str | Path) -> dict[str, Any]:
        """Initialise this agent's networks from a checkpoint (transfer learning); returns its metadata.

        The transferred network is the checkpoint's online network, in both online and target: a saved
        target lags its online network by the soft update (tau 0.005, about 200 updates), and a new
        stage starts, like any DQN run, with the target equal to the network it learns from."""
        state = read_checkpoint(path)
        self.load_state_dict(state, path, weights_only=True)
        self.target.load_state_dict(self.online.state_dict())
        self.weights_changed()
        return state["meta"]

    @classmethod
    def load(
        cls,
        path: str | Path,
        obs_shape: tuple[int, int, int] | None = None,
        n_actions: int | None = None,
        with_replay: bool = False,
        config_overrides: dict[str, Any] | None = None,
        device: str | torch.device = "cpu",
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
        agent = cls(config, saved_shape, meta["n_actions"], with_replay=with_replay, device=device)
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
