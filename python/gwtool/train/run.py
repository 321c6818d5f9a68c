"""Run folders (contracts "Run folders"): config.yaml, episodes.csv, trajectories/, tb/, checkpoints/, model.pt."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gwtool.errors import GwtoolError
from gwtool.fileio import atomic_write_bytes, atomic_write_text
from gwtool.train.config import RunConfig, dump_config, load_config

EPISODE_COLUMNS = (
    "episode",
    "target",
    "success",
    "steps",
    "operating_time_s",
    "wall_time_s",
    "total_reward",
    "max_wall_force_n",
    "terminal_reason",
)


@dataclass
class RunFolder:
    """Paths of one run folder."""

    path: Path

    def __post_init__(self) -> None:
        self.path = Path(self.path)

    @property
    def config(self) -> Path:
        return self.path / "config.yaml"

    @property
    def episodes(self) -> Path:
        return self.path / "episodes.csv"

    @property
    def trajectories(self) -> Path:
        return self.path / "trajectories"

    @property
    def tb(self) -> Path:
        return self.path / "tb"

    @property
    def checkpoints(self) -> Path:
        return self.path / "checkpoints"

    @property
    def checkpoint(self) -> Path:
        """The latest resumable training state (network, target, optimiser, replay, RNGs, counters)."""
        return self.checkpoints / "last.pt"

    @property
    def model(self) -> Path:
        return self.path / "model.pt"

    def check_new(self) -> None:
        """Refuse to start a new run over one that has started."""
        if self.checkpoint.exists() or self.episodes.exists() or self.model.exists():
            raise GwtoolError("run folder already holds a run; pass --resume to continue it or choose another --out",
                              self.path)

    def start_new(self, cfg: RunConfig) -> None:
        """Create the folder for a new run with its config.yaml."""
        self.check_new()
        self.path.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.config, dump_config(cfg))

    def resume_config(self) -> RunConfig:
        """The config of a run to resume; a missing run or checkpoint raises GwtoolError."""
        if not self.path.is_dir():
            raise GwtoolError("cannot resume: run folder does not exist", self.path)
        if not self.config.is_file():
            raise GwtoolError("cannot resume: run folder has no config.yaml", self.path)
        if not self.checkpoint.is_file():
            raise GwtoolError("cannot resume: run has no checkpoint (checkpoints/last.pt)", self.path)
        return load_config(self.config)


def episodes_csv_text(rows: list[dict[str, Any]]) -> str:
    """episodes.csv contents for a list of row dicts."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=EPISODE_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: _fmt(row[k]) for k in EPISODE_COLUMNS})
    return buf.getvalue()


def _fmt(value: Any) -> Any:
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return f"{float(value):.6g}"
    return value


class EpisodeLog:
    """Rows of episodes.csv; the whole file is rewritten atomically after each episode (a few hundred kB)."""

    def __init__(self, path: Path, rows: list[dict[str, Any]] | None = None) -> None:
        self.path = Path(path)
        self.rows = list(rows or [])

    def append(self, row: dict[str, Any]) -> None:
        self.rows.append(row)
        atomic_write_text(self.path, episodes_csv_text(self.rows))

    def flush(self) -> None:
        atomic_write_text(self.path, episodes_csv_text(self.rows))

    @classmethod
    def read(cls, path: Path, keep: int) -> "EpisodeLog":
        """Reload the first `keep` rows of an existing episodes.csv (rows after a checkpoint are dropped)."""
        rows: list[dict[str, Any]] = []
        if Path(path).is_file():
            with open(path, newline="", encoding="utf-8") as fh:
                rows = list(csv.DictReader(fh))[:keep]
        if len(rows) != keep:
            raise GwtoolError(f"episodes.csv has {len(rows)} rows but the checkpoint is at episode {keep}", path)
        return cls(path, rows)


class EpisodeRecorder:
    """Accumulates one episode's actions, rewards, wall forces and tip positions from env infos."""

    def __init__(self, reset_info: dict[str, Any], zone_of: Any = None) -> None:
        self.tips = [np.asarray(reset_info["tip_px"], np.float32)] if "tip_px" in reset_info else None
        self.zone_of = zone_of
        self.zones = [zone_of(reset_info) or ""] if zone_of is not None else None
        self.actions: list[int] = []
        self.total_reward = 0.0
        self.max_force = 0.0
        self.info = reset_info
        self.truncated = False

    def step(self, action: int, reward: float, truncated: bool, info: dict[str, Any]) -> None:
        self.actions.append(int(action))
        self.total_reward += float(reward)
        self.max_force = max(self.max_force, float(info.get("max_wall_force", 0.0)))
        if self.tips is not None:
            self.tips.append(np.asarray(info["tip_px"], np.float32))
        if self.zones is not None:
            self.zones.append(self.zone_of(info) or "")
        self.truncated = truncated
        self.info = info

    def row(self, episode: int, wall_time_s: float) -> dict[str, Any]:
        """The episodes.csv row (operating time = simulated seconds of the episode)."""
        info = self.info
        return {
            "episode": episode,
            "target": str(info.get("goal", "")),
            "success": bool(info.get("success", False)),
            "steps": len(self.actions),
            "operating_time_s": float(info.get("episode_sim_time_s", 0.0)),
            "wall_time_s": float(wall_time_s),
            "total_reward": self.total_reward,
            "max_wall_force_n": self.max_force,
            "terminal_reason": str(info.get("terminal_reason", "")) or ("truncated" if self.truncated else ""),
        }

    def save_trajectory(self, folder: Path, episode: int) -> Path | None:
        """trajectories/episode_NNNNN.npz, when the environment reports tip positions."""
        if self.tips is None:
            return None
        zones = self.zones if self.zones is not None and any(self.zones) else None
        return write_trajectory(folder, episode, np.stack(self.tips), np.asarray(self.actions),
                                self.info.get("goal", ""), zones)


def write_trajectory(folder: Path, episode: int, tip_px: np.ndarray, actions: np.ndarray, target: str,
                     zones: list[str] | None = None) -> Path:
    """Tip trajectory of one episode: trajectories/episode_NNNNN.npz with tip_px (T+1, 2), actions (T,), target
    and, when known, zone (T+1,) str: the tip's zone at each position."""
    buf = io.BytesIO()
    arrays = {"tip_px": np.asarray(tip_px, np.float32).reshape(-1, 2), "actions": np.asarray(actions, np.int64),
              "target": np.array(str(target))}
    if zones is not None:
        arrays["zone"] = np.array(zones, dtype=str)
    np.savez_compressed(buf, **arrays)
    path = Path(folder) / f"episode_{episode:05d}.npz"
    atomic_write_bytes(path, buf.getvalue())
    return path
