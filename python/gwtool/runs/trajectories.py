"""Tip trajectories of episodes: `RUN/trajectories/episode_NNNNN.npz`, written by train/eval, read by stats.

Each file holds tip_px (T+1, 2) float (x, y) phantom pixels after reset and after each command,
actions (T,) int (0 forward, 1 backward, 2 rotate), target (str) and optionally zone ((T+1,) str,
the zone of the tip at each recorded position). NNNNN is the `episode` value of episodes.csv.
"""

from __future__ import annotations

import io
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gwtool.errors import GwtoolError
from gwtool.fileio import atomic_write_bytes
from gwtool.npzio import read_npz

_NAME = re.compile(r"^episode_(\d+)\.npz$")


@dataclass
class Trajectory:
    """One episode's tip path and the commands between its points (episode and path: where it was read)."""

    episode: int | None
    tip_px: np.ndarray
    actions: np.ndarray
    target: str
    zone: np.ndarray | None
    path: Path | None = None

    def __len__(self) -> int:
        return len(self.actions)


def trajectory_path(folder: str | Path, episode: int) -> Path:
    """trajectories/episode_NNNNN.npz of episode `episode`."""
    return Path(folder) / f"episode_{episode:05d}.npz"


def write_trajectory(folder: str | Path, episode: int, traj: Trajectory) -> Path:
    """Write one trajectory file atomically; `zone` is stored only when known."""
    buf = io.BytesIO()
    arrays = {"tip_px": np.asarray(traj.tip_px, np.float32).reshape(-1, 2),
              "actions": np.asarray(traj.actions, np.int64), "target": np.array(str(traj.target))}
    if traj.zone is not None:
        arrays["zone"] = np.array(traj.zone, dtype=str)
    np.savez_compressed(buf, **arrays)
    path = trajectory_path(folder, episode)
    atomic_write_bytes(path, buf.getvalue())
    return path


def load_trajectory(path: str | Path) -> Trajectory:
    """Read and validate one trajectory file; errors name the file and the array."""
    path = Path(path)
    m = _NAME.match(path.name)
    if not m:
        raise GwtoolError("trajectory file name is not episode_NNNNN.npz", path)
    data = read_npz(path, what="trajectory file")  # array sizes bounded before anything is allocated
    missing = [k for k in ("tip_px", "actions") if k not in data]
    if missing:
        raise GwtoolError(f"missing array(s) {', '.join(missing)} in trajectory file", path)
    tip = np.asarray(data["tip_px"], dtype=float)
    actions = np.asarray(data["actions"]).reshape(-1)
    t = len(actions)
    if tip.ndim != 2 or tip.shape != (t + 1, 2):
        raise GwtoolError(f"tip_px has shape {tip.shape}, expected ({t + 1}, 2) for {t} actions", path)
    if not np.all(np.isfinite(tip)):
        raise GwtoolError("tip_px holds non-finite values", path)
    if t and (not np.issubdtype(actions.dtype, np.integer) or actions.min() < 0 or actions.max() > 2):
        raise GwtoolError("actions must be integers 0 (F), 1 (B) or 2 (R)", path)
    zone = None
    if "zone" in data:
        zone = np.asarray(data["zone"]).astype(str).reshape(-1)
        if len(zone) not in (t, t + 1):
            raise GwtoolError(f"zone has length {len(zone)}, expected {t + 1}", path)
    target = str(data["target"]) if "target" in data else ""
    return Trajectory(int(m.group(1)), tip, actions.astype(np.int64), target, zone, path)


def list_trajectories(folder: Path) -> list[Path]:
    """Trajectory files of a run folder, by episode number (empty if the folder is absent)."""
    if not folder.is_dir():
        return []
    files = [p for p in folder.iterdir() if _NAME.match(p.name)]
    return sorted(files, key=lambda p: int(_NAME.match(p.name).group(1)))
