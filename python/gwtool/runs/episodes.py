"""`RUN/episodes.csv`: one row per episode (EPISODE_COLUMNS), rewritten atomically after each episode.

`EpisodeLog` writes it (and reloads its first rows when a run resumes); `load_episodes` reads and
validates it into columns for statistics (rows in any order, sorted by episode number).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gwtool.errors import GwtoolError
from gwtool.fileio import atomic_write_text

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
NUMERIC_COLUMNS = ("steps", "operating_time_s", "wall_time_s", "total_reward", "max_wall_force_n")
_TRUE = {"1", "true", "yes", "1.0"}
_FALSE = {"0", "false", "no", "0.0"}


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
        self.flush()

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


@dataclass
class EpisodeTable:
    """The per-episode columns of one run, sorted by episode number; arrays of equal length."""

    path: Path
    episode: np.ndarray
    target: np.ndarray
    success: np.ndarray
    steps: np.ndarray
    operating_time_s: np.ndarray
    wall_time_s: np.ndarray
    total_reward: np.ndarray
    max_wall_force_n: np.ndarray
    terminal_reason: np.ndarray

    def __len__(self) -> int:
        return len(self.episode)

    def metric(self, name: str) -> np.ndarray:
        """A numeric column by name (steps, operating_time_s, total_reward, ...)."""
        if name not in NUMERIC_COLUMNS:
            raise GwtoolError(f"unknown metric {name!r}; choose one of {', '.join(NUMERIC_COLUMNS)}")
        return getattr(self, name)

    @property
    def targets(self) -> list[str]:
        """Target names in order of first appearance."""
        return list(dict.fromkeys(self.target.tolist()))


def _parse_success(values: list[str], path: Path) -> np.ndarray:
    out = np.empty(len(values), dtype=bool)
    for i, v in enumerate(values):
        s = str(v).strip().lower()
        if s in _TRUE:
            out[i] = True
        elif s in _FALSE:
            out[i] = False
        else:
            raise GwtoolError(f"column 'success' row {i + 2}: {v!r} is not a boolean (0/1/true/false)", path)
    return out


def _read_rows(path: Path) -> tuple[list[str], list[list[str]]]:
    """Header and rows of a CSV file (blank lines skipped); an undecodable file raises GwtoolError."""
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            lines = [row for row in csv.reader(fh) if row]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise GwtoolError(f"unreadable episodes table ({type(exc).__name__}: {str(exc).splitlines()[0]})", path) from None
    if not lines:
        raise GwtoolError("unreadable episodes table (empty file)", path)
    return [c.strip() for c in lines[0]], lines[1:]


def _number(text: str) -> float:
    try:
        return float(text.strip())
    except ValueError:
        return float("nan")


def load_episodes(path: str | Path) -> EpisodeTable:
    """Read and validate an `episodes.csv`; errors name the file, the column and the row."""
    path = Path(path)
    if not path.is_file():
        raise GwtoolError("episodes file not found", path)
    header, rows = _read_rows(path)
    missing = [c for c in EPISODE_COLUMNS if c not in header]
    if missing:
        raise GwtoolError(f"missing column(s) {', '.join(missing)} in episodes table", path)
    if not rows:
        raise GwtoolError("episodes table has no rows", path)
    for i, row in enumerate(rows):
        if len(row) != len(header):
            raise GwtoolError(f"unreadable episodes table (row {i + 2} has {len(row)} fields, the header "
                              f"{len(header)})", path)
    text = {name: [row[header.index(name)] for row in rows] for name in EPISODE_COLUMNS}
    cols: dict[str, np.ndarray] = {}
    for name in ("episode", *NUMERIC_COLUMNS):
        num = np.array([_number(v) for v in text[name]], dtype=float)
        bad = np.flatnonzero(~np.isfinite(num))
        if len(bad):
            raise GwtoolError(f"column {name!r} row {bad[0] + 2}: {text[name][bad[0]]!r} is not a finite number", path)
        cols[name] = num
    episode = cols.pop("episode")
    if np.any(episode != np.round(episode)):
        raise GwtoolError("column 'episode' holds non-integer values", path)
    episode = episode.astype(np.int64)
    order = np.argsort(episode, kind="stable")
    dup = np.flatnonzero(np.diff(episode[order]) == 0)
    if len(dup):
        raise GwtoolError(f"episode {episode[order][dup[0]]} appears more than once", path)
    success = _parse_success(text["success"], path)
    strings = {name: np.array([v.strip() for v in text[name]], dtype=str)[order] for name in ("target", "terminal_reason")}
    return EpisodeTable(path=path, episode=episode[order], success=success[order], **strings,
                        **{k: v[order] for k, v in cols.items()})
