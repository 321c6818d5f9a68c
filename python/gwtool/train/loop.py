"""The training loop of one stage: demonstrations, DQfD pre-training, initial fill, then episodes.

Order (paper "Training", Table 1): demonstrations go into permanent replay slots and the network is
pre-trained on them alone (DQfD, 1,000 updates); the replay is then filled by WRA / the transferred
policy with no updates; then each episode acts with the noisy network and updates every 4 steps.
Weight initialisation (WI, D2's reset_head) replaces the final layer when the fill is over: Table 1's
D2 fill is made by M3's policy in the proximal and medial zones, so the fill acts with the transferred
network as it was trained, and learning starts from the re-initialised head.

Ctrl-C (SIGINT) lets the episode in progress finish (a fill episode: to its end or the fill budget;
in pre-training: the update in progress), then saves a checkpoint and model.pt at that boundary and
returns; a second Ctrl-C aborts at once (the last checkpoint stays intact: every file is written
atomically). So a run resumed after Ctrl-C, like one resumed after kill -9 from its last checkpoint,
is update-for-update identical to an uninterrupted run. What a resume restores (checkpoints/last.pt):
  network, target network, optimiser state, noise buffers and the agent's noise generator;
  the whole replay incl. demonstrations, priorities, sum trees, n-step queue and sampling RNG
  (beta anneals with the replay's count of agent transitions, so the beta schedule continues);
  the counters (phase, demo transitions, pre-training updates, fill steps/episodes, episode,
  training steps, updates); the WRA generator, torch's global RNG and the loss statistics not yet
  written to TensorBoard; episodes.csv is cut back to the checkpoint's episode count. The environment
  needs no stored RNG: each episode resets it with a seed derived from (seed, phase, episode index)
  (gwtool.train.envs.episode_seed).
"""

from __future__ import annotations

import signal
import sys
import time
from collections import deque
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
from torch.utils.tensorboard import SummaryWriter

from gwtool import __version__
from gwtool.demo.format import episode_paths, load_episode
from gwtool.errors import GwtoolError
from gwtool.fileio import remove_stale_temps
from gwtool.rollout import Actor, EpisodeRecord, Step, rollout
from gwtool.runs import EpisodeLog, RunFolder, write_trajectory
from gwtool.train.agent_io import build_agent, load_pretrained, phantom_identity, save_model
from gwtool.train.checkpoint import Counters, read_state, write_state
from gwtool.train.config import RunConfig, load_run_config, validate_config
from gwtool.train.envs import episode_seed, make_env, tip_zone
from gwtool.train.fill import ZoneMixedActor, fill_actor
from gwtool.train.progress import RunProgress

SUCCESS_WINDOW = 100  # moving success rate over the last 100 episodes (Table 2's thresholds)


class _Interrupted(Exception):
    """Raised inside the loop after a Ctrl-C once the state is consistent."""


@dataclass
class TrainResult:
    """What a call to `train` did."""

    folder: Path
    counters: Counters
    interrupted: bool
    success_rate: float
    wall_s: float
    rows: list[dict[str, Any]] = field(default_factory=list)

    def summary(self) -> str:
        c = self.counters
        state = "interrupted (resume with --resume)" if self.interrupted else "finished"
        return (f"{state}: {c.episode} episodes, {c.train_steps} steps, {c.updates} updates, success rate "
                f"(last {SUCCESS_WINDOW}) {self.success_rate:.1%}, {self.wall_s / 60:.1f} min -> {self.folder}")


class Trainer:
    """One run: environment, agent, run folder, counters; `run()` executes the remaining phases."""

    def __init__(self, cfg: RunConfig, folder: RunFolder, resume: bool = False, progress: bool = True,
                 device: str = "cpu") -> None:
        torch.set_num_threads(cfg.threads)
        torch.manual_seed(cfg.seed)
        self.cfg, self.folder, self.show_progress = cfg, folder, progress
        self.env = make_env(cfg)
        base = self.env.unwrapped
        self.phantom = getattr(base, "phantom", None)
        self.phantom_id, self.phantom_hash = phantom_identity(self.phantom, cfg)
        self.zone_of = tip_zone(self.phantom)
        self.agent = build_agent(cfg, device)
        self.rng = np.random.default_rng(np.random.SeedSequence([cfg.seed & 0xFFFFFFFF, 7]))
        self.counters = Counters()
        self._stop = False
        self._window: deque[bool] = deque(maxlen=SUCCESS_WINDOW)
        self._stats: dict[str, list[float]] = {}
        self.writer = None
        if resume:
            self._load_checkpoint()
            if self.counters.phase == "done" and self.counters.episode < cfg.episodes:
                self.counters.phase = "train"  # a finished run extended with --episodes
            self.log = EpisodeLog.read(folder.episodes, self.counters.episode)
            self._window.extend(bool(int(r["success"])) for r in self.log.rows[-SUCCESS_WINDOW:])
        else:
            self.log = EpisodeLog(folder.episodes)
            if cfg.init:
                load_pretrained(self.agent, cfg.init, self.phantom_id, self.phantom_hash)
                if cfg.reset_noise:
                    self.agent.reset_noise_scale()  # before the fill, so the transferred policy's fill explores too
            self._load_demos()  # before anything is written: a bad demonstration file stops the run here
            self.counters.phase = "pretrain"

    def resolved_config(self) -> RunConfig:
        """The config with the environment's targets spelled out and the gwtool version (for config.yaml)."""
        update: dict[str, Any] = {"gwtool_version": __version__}
        names = getattr(self.env.unwrapped, "target_names", None)
        if self.cfg.guidewire and names:
            update["targets"] = list(names)
        return self.cfg.model_copy(update=update)

    # ------------------------------------------------------------------ phases
    def run(self) -> TrainResult:
        """Run the remaining phases; Ctrl-C saves and returns with `interrupted=True`."""
        t0 = time.perf_counter()
        self.writer = SummaryWriter(str(self.folder.tb))
        previous = _install_sigint(self._on_sigint)
        interrupted = False
        try:
            with RunProgress(self.show_progress) as bar:
                self.bar = bar
                if self.counters.phase == "pretrain":
                    self._pretrain()
                    self.counters.phase = "fill"
                if self.counters.phase == "fill":
                    self._fill()
                    if self.cfg.reset_head:
                        self.agent.reset_head()  # WI after the transferred policy's fill (module docstring)
                    self.counters.phase = "train"
                    self._save_checkpoint()
                if self.counters.phase == "train":
                    self._train()
                    self.counters.phase = "done"
            self._save_checkpoint()
            self._save_model()
        except _Interrupted:
            interrupted = True
            self._save_checkpoint()
            self._save_model()
        finally:
            _restore_sigint(previous)
            self.writer.close()
            self.env.close()
        rate = float(np.mean(self._window)) if self._window else 0.0
        return TrainResult(self.folder.path, self.counters, interrupted, rate, time.perf_counter() - t0, self.log.rows)

    def _on_sigint(self, signum: int, frame: Any) -> None:
        if self._stop:
            raise KeyboardInterrupt
        self._stop = True
        print("Ctrl-C: finishing the episode in progress, then saving (Ctrl-C again stops at once, without saving)",
              file=sys.stderr, flush=True)

    def _check_stop(self) -> None:
        if self._stop:
            raise _Interrupted

    def _load_demos(self) -> None:
        """Demonstrations into permanent replay slots (DQfD); they must come from the run's phantom."""
        if not self.cfg.demos:
            return

        paths = episode_paths(self.cfg.demos)
        if not paths:
            raise GwtoolError("no demonstration episodes (episode_*.npz) in folder", self.cfg.demos)
        for path in paths:
            ep = load_episode(path)
            if self.cfg.guidewire and ep.phantom and ep.phantom != self.phantom_id:
                raise GwtoolError(f"demonstration recorded on phantom {ep.phantom!r}, this run uses {self.phantom_id!r}",
                                  path)
            if self.cfg.guidewire and ep.phantom_hash and self.phantom_hash and ep.phantom_hash != self.phantom_hash:
                raise GwtoolError("demonstration recorded on another version of the phantom (hash differs)", path)
            n = self.agent.replay.add_demo_episode(ep.frames, ep.actions, ep.rewards, ep.terminated, ep.truncated)
            self.counters.demo_episodes += 1
            self.counters.demo_transitions += n

    def _pretrain(self) -> None:
        """DQfD pre-training on demonstrations alone (no environment steps)."""
        if not self.counters.demo_transitions:
            return
        total = self.agent.config.pretrain_steps
        task = self.bar.add("pretrain", total, self.counters.pretrain_updates)
        while self.counters.pretrain_updates < total:
            self._check_stop()
            stats = self.agent.update(demo_only=True)
            self.counters.pretrain_updates += 1
            self._record("pretrain", stats)
            self.bar.advance(task, 1)
        if self._stats:
            self._flush_stats("pretrain")

    def _fill(self) -> None:
        """Initial replay fill of exactly fill.steps transitions; the last fill episode is cut (truncated)."""
        total = self.cfg.fill.steps
        policy = self._act if self.cfg.fill.method != "wra" else None
        actor = fill_actor(self.cfg.fill, policy, self.rng, self.zone_of, self.phantom)
        task = self.bar.add("fill", total, self.counters.fill_steps)
        while self.counters.fill_steps < total:
            self._check_stop()
            self.counters.fill_episodes += 1
            if policy is not None:
                self.agent.resample_noise()  # no updates in the fill: vary the policy's noise per episode

            def after_step() -> None:
                self.counters.fill_steps += 1
                self.bar.advance(task, 1)

            rec = self._episode("fill", self.counters.fill_episodes, actor, after_step,
                                limit=total - self.counters.fill_steps)
            if isinstance(actor, ZoneMixedActor):
                self.counters.fill_policy_steps += actor.counts["policy"]
                self.counters.fill_wra_steps += actor.counts["wra"]
                actor.counts = {"policy": 0, "wra": 0}
            elif policy is not None:
                self.counters.fill_policy_steps += rec.steps
            else:
                self.counters.fill_wra_steps += rec.steps

    def _train(self) -> None:
        """Training episodes: noisy acting, an update every update_every steps, a row per episode."""
        cfg = self.cfg
        every = self.agent.config.update_every
        task = self.bar.add("train", cfg.episodes, self.counters.episode)

        def after_step() -> None:
            self.counters.train_steps += 1
            if self.counters.train_steps % every == 0:
                stats = self.agent.update()
                self.counters.updates += 1
                self._record("train", stats)

        while self.counters.episode < cfg.episodes:
            self._check_stop()
            t0 = time.perf_counter()
            u0 = self.counters.updates
            number = self.counters.episode + 1
            rec = self._episode("train", number, self._act, after_step)
            wall = time.perf_counter() - t0
            self.counters.episode = number
            row = rec.row(number, wall)
            self.log.append(row)
            self._window.append(row["success"])
            traj = rec.trajectory() if number % cfg.trajectory_every == 0 or number == 1 else None
            if traj is not None:
                write_trajectory(self.folder.trajectories, number, traj)
            ups = (self.counters.updates - u0) / max(wall, 1e-9)
            self._log_episode(row, ups)
            self.bar.advance(task, 1, success=f"{np.mean(self._window):.0%}", steps=row["steps"], ups=f"{ups:.1f}")
            if number % cfg.checkpoint_every == 0 and number < cfg.episodes:
                self._save_checkpoint()
            self._check_stop()

    def _act(self, obs: np.ndarray, info: dict[str, Any]) -> int:
        return int(self.agent.act(obs))

    def _episode(self, phase: str, number: int, actor: Actor, after_step: Callable[[], None],
                 limit: int | None = None) -> EpisodeRecord:
        """One whole episode into the replay (a Ctrl-C waits for its end); `after_step` runs after each stored
        step; `limit` cuts it (the fill budget: the last transition is stored as truncated)."""
        replay = self.agent.replay

        def on_step(step: Step, record: EpisodeRecord) -> bool:
            cut = limit is not None and record.steps >= limit and not step.done
            replay.add(step.action, step.reward, step.obs[-1], step.terminated, step.truncated or cut)
            after_step()
            return cut

        return rollout(self.env, actor, on_step, seed=episode_seed(self.cfg.seed, phase, number),
                       on_reset=lambda obs, info: replay.start_episode(obs[-1]), zone_of=self.zone_of)

    # ------------------------------------------------------------------ logging
    def _record(self, phase: str, stats: dict[str, float]) -> None:
        for key, value in stats.items():
            self._stats.setdefault(key, []).append(float(value))
        if len(next(iter(self._stats.values()), [])) >= self.cfg.log_every:
            self._flush_stats(phase)

    def _flush_stats(self, phase: str) -> None:
        """Means over the last `log_every` updates; x axis: pre-training updates, or updates after the fill."""
        step = self.counters.pretrain_updates if phase == "pretrain" else self.counters.updates
        for key, values in self._stats.items():
            self.writer.add_scalar(f"{phase}/{key}", float(np.mean(values)), step)
        for name, scale in self.agent.noise_scales().items():
            self.writer.add_scalar(name, scale, step)
        self.writer.add_scalar(f"{phase}/max_priority", float(self.agent.replay.max_priority), step)
        self._stats = {}

    def _log_episode(self, row: dict[str, Any], updates_per_s: float) -> None:
        n = row["episode"]
        self.writer.add_scalar("episode/success_rate", float(np.mean(self._window)), n)
        self.writer.add_scalar("episode/steps", row["steps"], n)
        self.writer.add_scalar("episode/total_reward", row["total_reward"], n)
        self.writer.add_scalar("episode/updates_per_s", updates_per_s, n)

    # ------------------------------------------------------------------ persistence
    def _save_checkpoint(self) -> None:
        write_state(self.folder.checkpoint, {
            "config": self.cfg.to_dict(),
            "counters": asdict(self.counters),
            "agent": self.agent.state_dict(include_replay=True),
            "wra_rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "pending_stats": self._stats,
        })

    def _load_checkpoint(self) -> None:
        path = self.folder.checkpoint
        state = read_state(path)
        counters = Counters.from_dict(state["counters"], path)
        self.agent.load_state_dict(state["agent"], path)
        try:
            self.rng.bit_generator.state = state["wra_rng"]
            torch.set_rng_state(state["torch_rng"])
        except (TypeError, ValueError, KeyError, RuntimeError) as exc:
            raise GwtoolError(f"checkpoint random generator state is invalid ({type(exc).__name__})", path) from None
        self.counters = counters
        self._stats = state.get("pending_stats", {})

    def _save_model(self) -> None:
        remove_stale_temps(self.folder.model)  # left by a process killed while writing model.pt
        save_model(self.agent, self.folder.model, self.cfg, self.phantom_id, self.phantom_hash,
                   episodes=self.counters.episode)


def train(cfg: RunConfig | None, out: str | Path, resume: bool = False, episodes: int | None = None,
          progress: bool = True, device: str = "cpu") -> TrainResult:
    """Train one run into folder `out` (new, or continued with `resume`; `episodes` may extend a resumed run).

    `device` places the networks ("cpu", "cuda", "auto"); it is not part of the run's config, so a run
    started on a GPU resumes on a CPU and back."""
    folder = RunFolder(Path(out))
    if resume:
        cfg = resume_config(folder)
        if episodes is not None and episodes != cfg.episodes:  # checked before config.yaml changes
            cfg = validate_config({**cfg.to_dict(), "episodes": episodes}, "--episodes")
        trainer = Trainer(cfg, folder, resume=True, progress=progress, device=device)
        if cfg.episodes < trainer.counters.episode:
            raise GwtoolError(f"--episodes {cfg.episodes} is fewer than the {trainer.counters.episode} episodes the run "
                              "has trained", folder.path)
        folder.write_config(folder.store_setup(cfg.to_dict()))
    else:
        if cfg is None:
            raise GwtoolError("train() needs a config for a new run")
        folder.check_new()
        trainer = Trainer(cfg, folder, progress=progress, device=device)  # validates env, agent, --init before writing anything
        trainer.cfg = cfg = trainer.resolved_config()
        folder.check_new()
        data = folder.store_setup(cfg.to_dict())  # the set-up file travels with the run
        folder.write_config(data)
        trainer.cfg = load_run_config(folder)
    return trainer.run()


def resume_config(folder: RunFolder) -> RunConfig:
    """The config of a run to resume; a missing run, config or checkpoint raises GwtoolError."""
    folder.check_resumable()
    return load_run_config(folder)


def _install_sigint(handler: Callable) -> Any:
    try:
        return signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main thread: Ctrl-C arrives as KeyboardInterrupt instead
        return None


def _restore_sigint(previous: Any) -> None:
    if previous is not None:
        signal.signal(signal.SIGINT, previous)
