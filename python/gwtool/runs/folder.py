"""The paths of a run folder and its config.yaml (written atomically, read as a plain mapping)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from gwtool.errors import GwtoolError
from gwtool.fileio import atomic_write_text, check_output_folder
from gwtool.yamlio import read_mapping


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
        """Refuse to start a new run over one that has started (or where a file is in the way)."""
        check_output_folder(self.path)
        if self.checkpoint.exists() or self.episodes.exists() or self.model.exists():
            raise GwtoolError("run folder already holds a run; pass --resume to continue it or choose another --out",
                              self.path)

    def check_resumable(self) -> None:
        """A run to resume has its folder, config.yaml and checkpoint; else GwtoolError naming what is missing."""
        check_output_folder(self.path)
        if not self.path.is_dir():
            raise GwtoolError("cannot resume: run folder does not exist", self.path)
        if not self.config.is_file():
            raise GwtoolError("cannot resume: run folder has no config.yaml", self.path)
        if not self.checkpoint.is_file():
            raise GwtoolError("cannot resume: run has no checkpoint (checkpoints/last.pt)", self.path)

    def write_config(self, config: dict[str, Any]) -> None:
        """config.yaml from a plain mapping (keys in the given order)."""
        self.path.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.config, config_text(config))

    def read_config(self) -> dict[str, Any]:
        """config.yaml as a plain mapping ({} when the folder has none)."""
        return read_mapping(self.config, "run config") if self.config.is_file() else {}  # bounded, no aliases


def config_text(config: dict[str, Any]) -> str:
    """The YAML text of a run config mapping (what RUN/config.yaml holds)."""
    return yaml.safe_dump(config, sort_keys=False)
