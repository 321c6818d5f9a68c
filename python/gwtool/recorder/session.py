"""A recording session: one human operator drives a GuidewireEnv episode by episode, each finished
episode written at once (atomically) in the gwtool.demo.format layout, aborted ones under aborted/."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from gwtool.demo.format import episode_paths, load_episode, next_episode_path, save_episode
from gwtool.env import GuidewireEnv
from gwtool.errors import GwtoolError
from gwtool.rollout import EpisodeRecord

ACTION_NAMES = ("forward", "backward", "rotate")


class SessionStateError(GwtoolError):
    """A request that does not fit the session's state (a command with no episode running, a start after finish)."""


def parse_action(action: Any) -> int:
    """An action given as 0/1/2 or by name ("forward", "backward", "rotate")."""
    if isinstance(action, str):
        if action in ACTION_NAMES:
            return ACTION_NAMES.index(action)
        if action.isdigit():
            action = int(action)
    if isinstance(action, (int, np.integer)) and not isinstance(action, bool) and 0 <= int(action) <= 2:
        return int(action)
    raise GwtoolError(f"unknown action {action!r} (use 0/1/2 or {', '.join(ACTION_NAMES)})")


@dataclass(frozen=True)
class EpisodeResult:
    """One episode as written: where, for which target, how it ended."""

    number: int
    path: Path
    target: str
    steps: int
    success: bool
    aborted: bool
    terminal_reason: str
    total_reward: float


class RecordingSession:
    """Cycles the targets so each gets `episodes_per_target` completed episodes and writes each episode
    the moment it ends, so a crash or a closed browser loses at most the current episode.

    Human episodes already in `out_dir` (an interrupted session of the same phantom) count towards the quota.
    All public methods are thread-safe (the HTTP server calls them from its handler threads)."""

    def __init__(
        self,
        env: Any,
        out_dir: str | Path,
        targets: list[str],
        episodes_per_target: int = 10,
        operator: str = "",
        seed: int | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if episodes_per_target < 1:
            raise GwtoolError(f"--episodes must be at least 1 (got {episodes_per_target})")
        if not targets:
            raise GwtoolError("no targets given")
        valid = list(env.unwrapped.phantom.targets)
        unknown = [t for t in targets if t not in valid]
        if unknown:
            raise GwtoolError(
                f"unknown target {', '.join(unknown)} for phantom {env.unwrapped.phantom.id} "
                f"(valid: {', '.join(valid)})"
            )
        self.env = env
        self.out_dir = Path(out_dir)
        self.targets = list(dict.fromkeys(targets))
        self.quota = int(episodes_per_target)
        self.operator = operator
        self.seed = seed
        self._clock = clock
        self.lock = threading.RLock()
        self._episode: EpisodeRecord | None = None  # the running episode (what the operator has done so far)
        self._started = 0.0  # clock time of its reset
        self._last_info: dict[str, Any] = {}
        self._last_command: str = ""
        self._frame_id = 0
        self.finished = threading.Event()
        self.results: list[EpisodeResult] = []
        self.listeners: list[Callable[[EpisodeResult], None]] = []
        self.done = self._existing_counts()
        if self._remaining() == 0:
            self.finished.set()

    @classmethod
    def for_phantom(
        cls,
        phantom: str,
        targets: list[str],
        out_dir: str | Path,
        episodes_per_target: int = 10,
        operator: str = "",
        seed: int | None = None,
        **env_kwargs: Any,
    ) -> "RecordingSession":
        """A session on a fresh GuidewireEnv of `phantom` (bundled name or folder) rendering rgb arrays."""
        if episodes_per_target < 1:  # checked before the simulator is built
            raise GwtoolError(f"--episodes must be at least 1 (got {episodes_per_target})")

        env = GuidewireEnv(phantom=phantom, targets=list(targets) or None, seed=seed, render_mode="rgb_array",
                           **env_kwargs)
        return cls(env, out_dir, targets, episodes_per_target, operator=operator, seed=seed)

    # ---- bookkeeping -------------------------------------------------------------------------
    def _existing_counts(self) -> dict[str, int]:
        """Completed episodes per target already in out_dir; refuses a folder of another phantom."""
        counts = {t: 0 for t in self.targets}
        if not self.out_dir.exists():
            return counts
        if not self.out_dir.is_dir():
            raise GwtoolError("demonstration output is not a folder", self.out_dir)
        phantom = self.env.unwrapped.phantom
        for path in episode_paths(self.out_dir):
            ep = load_episode(path)
            if (ep.phantom and ep.phantom != phantom.id) or (ep.phantom_hash and ep.phantom_hash != phantom.hash):
                raise GwtoolError(
                    f"folder already holds demonstrations of phantom {ep.phantom} ({ep.phantom_hash[:12]}), "
                    f"not {phantom.id} ({phantom.hash[:12]}); choose another -o",
                    path,
                )
            if ep.target in counts and ep.source == "human":  # scripted episodes never fill a human quota
                counts[ep.target] += 1
        for path in episode_paths(self.out_dir / "aborted") if (self.out_dir / "aborted").is_dir() else []:
            load_episode(path)  # an unreadable or foreign-version file stops us before anything is written
        return counts

    def _remaining(self) -> int:
        return sum(max(0, self.quota - n) for n in self.done.values())

    def next_target(self) -> str | None:
        """The target with the fewest completed episodes that still needs some (ties: command-line order)."""
        with self.lock:
            open_targets = [t for t in self.targets if self.done[t] < self.quota]
            return min(open_targets, key=lambda t: self.done[t]) if open_targets else None

    @property
    def running(self) -> bool:
        return self._episode is not None

    # ---- operator actions --------------------------------------------------------------------
    def start(self) -> dict[str, Any]:
        """Reset the environment on the next target and begin recording an episode."""
        with self.lock:
            if self.finished.is_set():
                raise SessionStateError("the recording session is finished")
            if self._episode is not None:
                return self.state()
            target = self.next_target()
            # episode k of the folder (aborted ones included) always starts from seed + k - 1
            number = int(next_episode_path(self.out_dir).stem.split("_")[1])
            ep_seed = None if self.seed is None else self.seed + number - 1
            obs, info = self.env.reset(seed=ep_seed, options={"target": target})
            self._episode = EpisodeRecord(obs, info, seed=ep_seed, keep_frames=True)
            self._started = self._clock()
            self._last_info = info
            self._last_command = ""
            self._frame_id += 1
            return self.state()

    def command(self, action: Any) -> dict[str, Any]:
        """Apply one operator command in the simulator; an episode that ends is written at once."""
        a = parse_action(action)
        with self.lock:
            ep = self._episode
            if ep is None:
                raise SessionStateError("no episode is running (start one first)")
            pressed = self._clock() - self._started
            step = ep.add(a, *self.env.step(a), key_time=pressed)
            self._last_info = step.info
            self._last_command = ACTION_NAMES[a]
            self._frame_id += 1
            if step.done:
                self._write(aborted=False)
            return self.state()

    def abort(self) -> dict[str, Any]:
        """End the current episode by the operator's choice; it is kept apart in aborted/."""
        with self.lock:
            if self._episode is not None:
                self._write(aborted=True)
            return self.state()

    def finish(self) -> dict[str, Any]:
        """Stop recording: a running episode is kept as aborted, then the session ends."""
        with self.lock:
            if self._episode is not None:
                self._write(aborted=True)
            self.finished.set()
            return self.state()

    def _write(self, aborted: bool) -> None:
        ep = self._episode
        assert ep is not None
        demo = ep.to_demo(self.env.unwrapped.phantom, "human", self.operator, aborted=aborted,
                          extra={"episode_wall_time_s": round(self._clock() - self._started, 3)})
        path = save_episode(next_episode_path(self.out_dir, aborted=aborted), demo)
        self._episode = None
        if not aborted:
            self.done[ep.target] += 1
        result = EpisodeResult(
            number=int(path.stem.split("_")[1]),
            path=path,
            target=ep.target,
            steps=demo.steps,
            success=demo.success,
            aborted=aborted,
            terminal_reason=demo.terminal_reason,
            total_reward=float(demo.rewards.sum()),
        )
        self.results.append(result)
        if self._remaining() == 0:
            self.finished.set()
        for listener in self.listeners:
            listener(result)

    # ---- views -------------------------------------------------------------------------------
    def view_rgb(self) -> np.ndarray:
        """The whole phantom with wire, goal, subgoals and terminal signals (H, W, 3) uint8 RGB."""
        with self.lock:
            return np.asarray(self.env.render(), dtype=np.uint8)

    def window_gray(self) -> np.ndarray:
        """The agent's 84x84 focus window (newest frame)."""
        with self.lock:
            return np.asarray(self.env.unwrapped.last_frame, dtype=np.uint8)

    def state(self) -> dict[str, Any]:
        """Everything the page shows, as JSON-ready values."""
        with self.lock:
            ep = self._episode
            info = self._last_info
            last = self.results[-1] if self.results else None
            return {
                "status": "finished" if self.finished.is_set() else ("running" if ep else "ready"),
                "phantom": self.env.unwrapped.phantom.id,
                "operator": self.operator,
                "target": ep.target if ep else self.next_target(),
                "step": ep.steps if ep else 0,
                "elapsed_s": round(self._clock() - self._started, 3) if ep else 0.0,
                "last_command": self._last_command,
                "frame_id": self._frame_id,
                "tip_px": [float(v) for v in np.asarray(info.get("tip_px", (0.0, 0.0))).reshape(-1)[:2]],
                "subgoals_reached": int(info.get("subgoals_reached", 0) or 0),
                "progress": {t: [self.done[t], self.quota] for t in self.targets},
                "remaining": self._remaining(),
                "last_result": None
                if last is None
                else {
                    "file": str(last.path.relative_to(self.out_dir)),
                    "target": last.target,
                    "steps": last.steps,
                    "success": last.success,
                    "aborted": last.aborted,
                    "terminal_reason": last.terminal_reason,
                },
                "out_dir": str(self.out_dir),
            }
