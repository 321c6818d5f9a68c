"""Run folders and episode tables: load `RUN/episodes.csv` (+ `RUN/config.yaml`), validate, group seeds.

A run is one training or evaluation run (one seed). Runs whose config names the same `model`
(e.g. "P2") are independent repetitions of one experiment and are grouped for Table 2 style
summaries, as the paper repeated every experiment three times with a new guidewire.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gwtool.errors import GwtoolError
from gwtool.userfile import read_yaml_mapping
from gwtool.train.run import EPISODE_COLUMNS  # the run-folder format is the writer's

_NUMERIC = ("steps", "operating_time_s", "wall_time_s", "total_reward", "max_wall_force_n")
_TRUE = {"1", "true", "yes", "1.0"}
_FALSE = {"0", "false", "no", "0.0"}
UNNAMED_MODEL = "custom"  # RunConfig's default model name: treated as "not named"
_SEED_SUFFIX = re.compile(r"[-_.](seed|s|run|r)?\d+$", re.IGNORECASE)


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
        if name not in _NUMERIC:
            raise GwtoolError(f"unknown metric {name!r}; choose one of {', '.join(_NUMERIC)}")
        return getattr(self, name)

    @property
    def targets(self) -> list[str]:
        """Target names in order of first appearance."""
        return list(dict.fromkeys(self.target.tolist()))


@dataclass
class Run:
    """One run: its folder (or None for a bare csv), name, model, seed, config and episodes."""

    path: Path
    name: str
    model: str
    seed: int | None
    config: dict[str, Any] = field(default_factory=dict)
    episodes: EpisodeTable | None = None

    @property
    def folder(self) -> Path:
        return self.path if self.path.is_dir() else self.path.parent

    @property
    def phantom(self) -> str | None:
        """The phantom the run used, as named by its config (`phantom` or `env.phantom`)."""
        value = self.config.get("phantom")
        if value is None and isinstance(self.config.get("env"), dict):
            value = self.config["env"].get("phantom")
        return str(value) if value else None

    @property
    def trajectories_dir(self) -> Path:
        return self.folder / "trajectories"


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


def load_episodes(path: str | Path) -> EpisodeTable:
    """Read and validate an `episodes.csv`; errors name the file, the column and the row."""
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise GwtoolError("episodes file not found", path)
    try:
        df = pd.read_csv(path, dtype=str, keep_default_na=False)
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise GwtoolError(f"unreadable episodes table ({type(exc).__name__}: {str(exc).splitlines()[0]})", path) from exc
    df.columns = [c.strip() for c in df.columns]
    missing = [c for c in EPISODE_COLUMNS if c not in df.columns]
    if missing:
        raise GwtoolError(f"missing column(s) {', '.join(missing)} in episodes table", path)
    if len(df) == 0:
        raise GwtoolError("episodes table has no rows", path)
    cols: dict[str, np.ndarray] = {}
    for name in ("episode", *_NUMERIC):
        num = pd.to_numeric(df[name].str.strip(), errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(~np.isfinite(num))
        if len(bad):
            raise GwtoolError(f"column {name!r} row {bad[0] + 2}: {df[name].iloc[bad[0]]!r} is not a finite number", path)
        cols[name] = num
    episode = cols.pop("episode")
    if np.any(episode != np.round(episode)):
        raise GwtoolError("column 'episode' holds non-integer values", path)
    episode = episode.astype(np.int64)
    order = np.argsort(episode, kind="stable")
    dup = np.flatnonzero(np.diff(episode[order]) == 0)
    if len(dup):
        raise GwtoolError(f"episode {episode[order][dup[0]]} appears more than once", path)
    success = _parse_success(df["success"].tolist(), path)
    return EpisodeTable(
        path=path,
        episode=episode[order],
        target=df["target"].str.strip().to_numpy(dtype=str)[order],
        success=success[order],
        terminal_reason=df["terminal_reason"].str.strip().to_numpy(dtype=str)[order],
        **{k: v[order] for k, v in cols.items()},
    )


def _model_name(config: dict[str, Any], run_name: str) -> str:
    """Config `model` (or `name`/`experiment`) unless unset or the default "custom"; else the run name
    without a seed suffix (`P2-seed1` -> `P2`)."""
    for key in ("model", "name", "experiment"):
        if isinstance(config.get(key), (str, int)) and str(config[key]) not in ("", UNNAMED_MODEL):
            return str(config[key])
    return _SEED_SUFFIX.sub("", run_name) or run_name


def _seed(config: dict[str, Any]) -> int | None:
    seed = config.get("seed")
    if seed is None and isinstance(config.get("train"), dict):
        seed = config["train"].get("seed")
    try:
        return int(seed) if seed is not None else None
    except (TypeError, ValueError):
        return None


def load_run(path: str | Path) -> Run:
    """Load a run folder (`RUN/episodes.csv`, optional `RUN/config.yaml`) or a bare episodes csv."""
    path = Path(path)
    if path.is_dir():
        folder, csv = path, path / "episodes.csv"
        if not csv.is_file():
            raise GwtoolError("run folder has no episodes.csv", path)
    elif path.is_file():
        folder, csv = path.parent, path
    else:
        raise GwtoolError("run folder or episodes file not found", path)
    cfg_path = folder / "config.yaml"
    config = read_yaml_mapping(cfg_path, "run config") if cfg_path.is_file() else {}
    name = folder.name if path.is_dir() or csv.name == "episodes.csv" else csv.stem
    return Run(path=path, name=name, model=_model_name(config, name), seed=_seed(config), config=config, episodes=load_episodes(csv))


def load_runs(paths: list[str | Path]) -> list[Run]:
    """Load several runs; names are made unique (folder name, then parent/folder) for tables and plots."""
    runs = [load_run(p) for p in paths]
    if not runs:
        raise GwtoolError("no runs given")
    counts: dict[str, int] = {}
    for r in runs:
        counts[r.name] = counts.get(r.name, 0) + 1
    for r in runs:
        if counts[r.name] > 1:
            r.name = f"{r.folder.parent.name}/{r.name}"
    return runs


def run_phantom(run: Run) -> tuple[Any | None, str]:
    """The phantom named by the run's config, loaded with gwtool.phantom, or None and the reason."""
    if not run.phantom:
        return None, "config names no phantom"
    try:
        from gwtool.phantom import Phantom

        return Phantom.load(run.phantom), ""
    except Exception as exc:  # noqa: BLE001 - any failure means "no phantom", reported to the user
        return None, f"phantom {run.phantom!r} not available ({type(exc).__name__}: {exc})"


def group_runs(runs: list[Run]) -> dict[str, list[Run]]:
    """Runs of one model (same config `model`), in input order: the seeds of one experiment."""
    groups: dict[str, list[Run]] = {}
    for r in runs:
        groups.setdefault(r.model, []).append(r)
    return groups
