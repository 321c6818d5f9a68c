"""A run read back from its folder (or a bare episodes.csv): name, model, seed, config and episodes.

A run is one training or evaluation run (one seed). Runs whose config names the same `model`
(e.g. "P2") are independent repetitions of one experiment (gwtool.stats groups them). Folders
written by other tools are read too: `name`/`experiment` stand in for `model`, `train.seed` for
`seed`, `env.phantom` for `phantom`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gwtool.errors import GwtoolError
from gwtool.phantom.cache import load_cached
from gwtool.runs.episodes import EpisodeTable, load_episodes
from gwtool.runs.folder import RunFolder

UNNAMED_MODEL = "custom"  # RunConfig's default model name: treated as "not named"
_SEED_SUFFIX = re.compile(r"[-_.](seed|s|run|r)?\d+$", re.IGNORECASE)


@dataclass
class Run:
    """One run: its folder (or a bare csv), name, model, seed, config and episodes."""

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
        return RunFolder(self.folder).trajectories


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
        folder = RunFolder(path)
        csv = folder.episodes
        if not csv.is_file():
            raise GwtoolError("run folder has no episodes.csv", path)
    elif path.is_file():
        folder, csv = RunFolder(path.parent), path
    else:
        raise GwtoolError("run folder or episodes file not found", path)
    config = folder.read_config()
    name = folder.path.name if path.is_dir() or csv.name == "episodes.csv" else csv.stem
    return Run(path=path, name=name, model=_model_name(config, name), seed=_seed(config), config=config,
               episodes=load_episodes(csv))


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
    """The phantom named by the run's config, or None and the reason it is not available."""
    if not run.phantom:
        return None, "config names no phantom"
    try:
        return load_cached(run.phantom), ""
    except Exception as exc:  # noqa: BLE001 - any failure means "no phantom", reported to the user
        return None, f"phantom {run.phantom!r} not available ({type(exc).__name__}: {exc})"
