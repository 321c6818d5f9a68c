"""A calibration job: the files it reads, and everything built from them (the same in every worker).

`Job` is small and picklable (paths and names), so each worker process rebuilds the identical
`Prepared` (calibration, target, script, phantom, evaluator) from it instead of receiving objects.
"""

from __future__ import annotations

import hashlib
import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from gwtool.calibrate.evaluate import Evaluator
from gwtool.calibrate.parameters import Calibration, read_calibration
from gwtool.calibrate.script import Script, make_script
from gwtool.calibrate.targets import Target, load_target
from gwtool.errors import GwtoolError

DEFAULT_PHANTOM = "lad2d"


def load_base_setup(name: str | None, folder: Path | None) -> Any:
    """The base set-up of a calibration file: a bundled preset, or a YAML file (relative to the file's folder)."""
    from gwtool.rodsim.setup import load_setup

    if name is not None and name.endswith((".yaml", ".yml")) and folder is not None and not Path(name).is_absolute():
        name = str(folder / name)
    return load_setup(name)


@dataclass(frozen=True)
class Job:
    """What to fit (target), how (calibration file), and seams for the simulator and the base set-up
    ("module:function" names; None: the set-up's SimBackend and gwtool.rodsim.setup)."""

    calibration: str
    target: str
    model: str | None = None
    factory: str | None = None
    base_loader: str | None = None

    def fingerprint(self) -> str:
        """Digest of the two input files and the model: a study resumes only with the same inputs."""
        h = hashlib.sha256()
        for p in (self.calibration, self.target):
            h.update(Path(p).read_bytes())
        h.update(str(self.model).encode())
        return h.hexdigest()[:16]


@dataclass(frozen=True)
class Prepared:
    calibration: Calibration
    target: Target
    script: Script
    phantom: Any
    evaluator: Evaluator


def _resolve(name: str | None, default: Callable) -> Callable:
    if name is None:
        return default
    module, _, attr = name.partition(":")
    return getattr(importlib.import_module(module), attr)


def prepare(job: Job) -> Prepared:
    """Read and check the inputs, load the phantom, fix the script; GwtoolError naming the file otherwise."""
    from gwtool.calibrate.evaluate import setup_backend
    from gwtool.phantom.cache import load_cached

    target = load_target(job.target, job.model)
    cal = read_calibration(job.calibration, _resolve(job.base_loader, load_base_setup))
    name = cal.spec.phantom or target.phantom or DEFAULT_PHANTOM
    try:
        phantom = load_cached(name)
    except GwtoolError as exc:
        where = "invalid field phantom" if cal.spec.phantom else "the robot log's phantom"
        raise GwtoolError(f"{where}: {exc}", job.calibration) from None
    s = cal.spec.script
    script = make_script(target, s.episodes, s.steps, s.seed)
    try:
        evaluator = Evaluator(target, script, phantom, cal.spec.loss, _resolve(job.factory, setup_backend))
    except GwtoolError as exc:
        raise GwtoolError(str(exc), job.calibration) from None
    return Prepared(cal, target, script, phantom, evaluator)
