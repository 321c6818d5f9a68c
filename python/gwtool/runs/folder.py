"""The paths of a run folder and its config.yaml (written atomically, read as a plain mapping)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from gwtool.errors import GwtoolError
from gwtool.fileio import atomic_write_text, check_output_folder
from gwtool.rodsim.setup import named_file
from gwtool.yamlio import read_mapping, read_text

SETUP_FILE = "setup.yaml"  # the run's copy of the set-up file its config names
DEVICE_FILE = "device.yaml"  # the run's copy of the device file that set-up names, if any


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

    @property
    def setup(self) -> Path:
        """The run's own copy of its set-up file (config.yaml: `env: {setup: setup.yaml}`), so that the folder
        is self-contained: it moves with the run and later edits of the original do not reach it."""
        return self.path / SETUP_FILE

    def store_setup(self, config: dict[str, Any]) -> dict[str, Any]:
        """`config` with the set-up file its env.setup names copied into the folder (atomically) and named
        relative to it, and the device file that set-up names (if any) beside it as device.yaml; a preset name
        or no set-up is kept as it is."""
        env = config.get("env")
        source = named_file(env.get("setup")) if isinstance(env, dict) else None
        if source is None:
            return config
        if source.resolve() != self.setup.resolve():
            self.path.mkdir(parents=True, exist_ok=True)
            text = read_text(source)
            data = read_mapping(source, "set-up file")
            wire = data.get("wire")
            device = named_file(wire.get("device"), source.parent) if isinstance(wire, dict) else None
            if device is not None:
                atomic_write_text(self.path / DEVICE_FILE, read_text(device))
                text = yaml.safe_dump({**data, "wire": {**wire, "device": DEVICE_FILE}}, sort_keys=False)
            atomic_write_text(self.setup, text)
        return {**config, "env": {**env, "setup": SETUP_FILE}}

    def resolve_setup(self, config: dict[str, Any]) -> dict[str, Any]:
        """`config` (as read from config.yaml) with its set-up file named from the folder, wherever the folder
        now lies. A run's set-up, and the device file it names, are its own copies: a file outside the folder
        is refused (GwtoolError)."""
        resolved = setup_relative_to(config, self.path)
        if resolved is config:
            return config
        setup = Path(resolved["env"]["setup"])
        if not setup.resolve().is_relative_to(self.path.resolve()):
            raise GwtoolError(f"env.setup: {config['env']['setup']} lies outside the run folder (a run keeps its "
                              f"set-up inside it, as {SETUP_FILE})", self.config)
        wire = read_mapping(setup, "set-up file").get("wire") if setup.is_file() else None
        device = named_file(wire.get("device"), setup.parent) if isinstance(wire, dict) else None
        if device is not None and not device.resolve().is_relative_to(self.path.resolve()):
            raise GwtoolError(f"wire.device: {wire['device']} lies outside the run folder (a run keeps its device "
                              f"file inside it, as {DEVICE_FILE})", setup)
        return resolved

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


def setup_relative_to(config: dict[str, Any], folder: str | Path | None) -> dict[str, Any]:
    """A config mapping with the set-up file its env.setup names taken from `folder` (the folder of the file that
    holds the config) when relative; the same mapping when it names no file (a preset, the default)."""
    env = config.get("env")
    path = named_file(env.get("setup"), folder) if isinstance(env, dict) else None
    return config if path is None else {**config, "env": {**env, "setup": str(path)}}
