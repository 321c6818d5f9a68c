"""Per-episode demonstration files (`episode_NNNNN.npz`), written atomically, one file per episode.

Format version 1. Each file is a numpy .npz archive holding:
  frames     uint8   (T+1, 84, 84)  the focus-window frame after reset and after each step
                                    (observation t is frames[max(0,t-3)..t], first frame repeated)
  actions    int64   (T,)           0 forward, 1 backward, 2 rotate
  rewards    float32 (T,)
  tip_px     float32 (T+1, 2)       tip position in phantom pixels (x, y)
  key_times  float64 (T,)           seconds from episode start at which each command was issued
  meta       str (JSON)             format, format_version, gwtool_version, source ("script"|"human"),
                                    phantom, phantom_hash, target, success, terminated, truncated,
                                    aborted, terminal_reason, operator, seed, created (ISO time)
Aborted human episodes are written to DIR/aborted/ so they never feed training by accident.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import io
import json
import re
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, create_model

from gwtool import __version__, yamlio
from gwtool.errors import GwtoolError
from gwtool.fileio import atomic_write_bytes
from gwtool.npzio import read_npz

FORMAT_NAME = "gwtool-demo"
FORMAT_VERSION = 1
_ARRAYS = ("frames", "actions", "rewards", "tip_px", "key_times")
_MAX_META_CHARS = 1_000_000
EPISODE_NAME = re.compile(r"^episode_(\d+)\.npz$")  # other names in a demonstration folder are not episodes


@dataclass
class DemoEpisode:
    """One demonstration episode: frames, actions, rewards, tip trajectory, timestamps and metadata."""

    frames: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    tip_px: np.ndarray
    key_times: np.ndarray
    target: str
    source: str = "script"
    phantom: str = ""
    phantom_hash: str = ""
    success: bool = False
    terminated: bool = False
    truncated: bool = False
    aborted: bool = False
    terminal_reason: str = ""
    operator: str = ""
    seed: int | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.frames = np.asarray(self.frames, dtype=np.uint8)
        self.actions = np.asarray(self.actions, dtype=np.int64).reshape(-1)
        self.rewards = np.asarray(self.rewards, dtype=np.float32).reshape(-1)
        self.tip_px = np.asarray(self.tip_px, dtype=np.float32).reshape(-1, 2)
        self.key_times = np.asarray(self.key_times, dtype=np.float64).reshape(-1)
        t = len(self.actions)
        problems = []
        if self.frames.ndim != 3 or self.frames.shape[0] != t + 1:
            problems.append(f"frames shape {self.frames.shape} != ({t + 1}, H, W)")
        if len(self.rewards) != t:
            problems.append(f"rewards length {len(self.rewards)} != {t}")
        if len(self.tip_px) != t + 1:
            problems.append(f"tip_px length {len(self.tip_px)} != {t + 1}")
        if len(self.key_times) != t:
            problems.append(f"key_times length {len(self.key_times)} != {t}")
        if t and (self.actions.min() < 0 or self.actions.max() > 2):
            problems.append("actions outside 0..2")
        if problems:
            raise ValueError("inconsistent demonstration episode: " + "; ".join(problems))

    @property
    def steps(self) -> int:
        """Number of commands in the episode."""
        return int(len(self.actions))

    def meta(self) -> dict[str, Any]:
        """The JSON metadata block stored beside the arrays."""
        return {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "gwtool_version": __version__,
            "source": self.source,
            "phantom": self.phantom,
            "phantom_hash": self.phantom_hash,
            "target": self.target,
            "success": bool(self.success),
            "terminated": bool(self.terminated),
            "truncated": bool(self.truncated),
            "aborted": bool(self.aborted),
            "terminal_reason": self.terminal_reason,
            "operator": self.operator,
            "seed": self.seed,
            "steps": self.steps,
            "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            **({"extra": self.extra} if self.extra else {}),
        }


def _meta_model() -> type[BaseModel]:
    """The metadata fields of DemoEpisode as a strict pydantic model: a file that says "1" or [] where a
    number or flag belongs is refused, naming the field; other keys (steps, created, ...) are informational."""
    hints = typing.get_type_hints(DemoEpisode)
    spec = {}
    for f in dataclasses.fields(DemoEpisode):
        if f.name in _ARRAYS:
            continue
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else ...)
        spec[f.name] = (hints[f.name], default)
    return create_model("DemoMeta", __config__=ConfigDict(strict=True, extra="ignore"), **spec)


DemoMeta = _meta_model()


def save_episode(path: str | Path, episode: DemoEpisode) -> Path:
    """Write one episode atomically to `path` (a .npz file)."""
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        frames=episode.frames,
        actions=episode.actions,
        rewards=episode.rewards,
        tip_px=episode.tip_px,
        key_times=episode.key_times,
        meta=np.array(json.dumps(episode.meta())),
    )
    path = Path(path)
    atomic_write_bytes(path, buf.getvalue())
    return path


def load_episode(path: str | Path) -> DemoEpisode:
    """Read and validate one episode file; a truncated, foreign or newer-version file raises GwtoolError."""
    path = Path(path)
    data = read_npz(path, what="demonstration file")  # array sizes bounded before anything is allocated
    missing = [k for k in (*_ARRAYS, "meta") if k not in data]
    if missing:
        raise GwtoolError(f"not a gwtool demonstration episode (missing {', '.join(missing)})", path)
    if data["meta"].shape != () or data["meta"].dtype.kind != "U" or data["meta"].dtype.itemsize > 4 * _MAX_META_CHARS:
        raise GwtoolError(f"meta must be one JSON string of at most {_MAX_META_CHARS} characters", path)
    try:
        meta = json.loads(str(data["meta"]))
    except json.JSONDecodeError as exc:
        raise GwtoolError(f"meta is not valid JSON ({exc.msg} at character {exc.pos})", path) from None
    except RecursionError:
        raise GwtoolError("meta is nested too deeply", path) from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise GwtoolError("not a gwtool demonstration episode (meta is not a gwtool-demo JSON object)", path)
    version = meta.get("format_version")
    if type(version) is not int or version != FORMAT_VERSION:
        raise GwtoolError(
            f"demonstration format version {version!r} is not supported "
            f"(this gwtool {__version__} reads version {FORMAT_VERSION})",
            path,
        )
    fields = yamlio.validate(DemoMeta, meta, path).model_dump()
    try:
        return DemoEpisode(**{k: data[k] for k in _ARRAYS}, **fields)
    except ValueError as exc:
        raise GwtoolError(f"invalid demonstration episode: {exc}", path) from None


def episode_paths(directory: str | Path, include_aborted: bool = False) -> list[Path]:
    """Episode files of a demonstration folder in order; aborted ones only on request."""
    directory = Path(directory)
    if not directory.is_dir():
        raise GwtoolError("demonstration folder does not exist", directory)
    paths = _numbered(directory)
    if include_aborted:
        paths += _numbered(directory / "aborted")
    return paths


def _numbered(directory: Path) -> list[Path]:
    """`episode_NNNNN.npz` files of a folder by number (a stray episode_abc.npz is not an episode)."""
    if not directory.is_dir():
        return []
    files = [p for p in directory.iterdir() if EPISODE_NAME.match(p.name)]
    return sorted(files, key=lambda p: (int(EPISODE_NAME.match(p.name).group(1)), p.name))


def load_folder(directory: str | Path, include_aborted: bool = False) -> list[DemoEpisode]:
    """Load every episode of a demonstration folder (written by `demo script` or `demo record`)."""
    return [load_episode(p) for p in episode_paths(directory, include_aborted)]


def next_episode_path(directory: str | Path, aborted: bool = False) -> Path:
    """The next free `episode_NNNNN.npz` name in a folder (numbering shared with aborted/)."""
    directory = Path(directory)
    used = [int(EPISODE_NAME.match(p.name).group(1)) for p in _numbered(directory) + _numbered(directory / "aborted")]
    n = max(used, default=0) + 1
    return (directory / "aborted" if aborted else directory) / f"episode_{n:05d}.npz"
