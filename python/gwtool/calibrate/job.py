"""A calibration job: the files it reads, and everything built from them (the same in every worker).

`Job` is small and picklable (paths and names), so each worker process rebuilds the identical
`Prepared` (calibration, target, script, phantom, evaluator) from it instead of receiving objects.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gwtool.calibrate.evaluate import Evaluator
from gwtool.calibrate.parameters import Calibration, read_calibration
from gwtool.calibrate.script import Script, make_script
from gwtool.calibrate.targets import Target, load_target
from gwtool.errors import GwtoolError
from gwtool.phantom.cache import load_cached

DEFAULT_PHANTOM = "lad2d"


@dataclass(frozen=True)
class Job:
    """What to fit (target: a robot log or motion file), how (the calibration file) and which model of the file."""

    calibration: str
    target: str
    model: str | None = None

    def fingerprint(self) -> str:
        """Digest of the inputs (calibration file, its base set-up, the target, a robot log's LOG.json
        sidecar) and the model: a study resumes only with the same inputs."""
        h = hashlib.sha256()
        for p in (self.calibration, self.target):
            h.update(Path(p).read_bytes())
        sidecar = Path(self.target).with_suffix(".json")
        if Path(self.target).suffix.lower() == ".csv" and sidecar.is_file():
            h.update(sidecar.read_bytes())
        h.update(read_calibration(self.calibration).base.model_dump_json().encode())
        h.update(str(self.model).encode())
        return h.hexdigest()[:16]


@dataclass(frozen=True)
class Prepared:
    calibration: Calibration
    target: Target
    script: Script
    phantom: Any
    evaluator: Evaluator


def prepare(job: Job) -> Prepared:
    """Read and check the inputs, load the phantom, fix the script; GwtoolError naming the file otherwise."""
    target = load_target(job.target, job.model)
    cal = read_calibration(job.calibration)
    name = cal.spec.phantom or target.phantom or DEFAULT_PHANTOM
    try:
        phantom = load_cached(name)
    except GwtoolError as exc:
        where = "invalid field phantom" if cal.spec.phantom else "the robot log's phantom"
        raise GwtoolError(f"{where}: {exc}", job.calibration) from None
    s = cal.spec.script
    script = make_script(target, s.episodes, s.steps, s.seed)
    try:
        evaluator = Evaluator(target, script, phantom, cal.spec.loss)
    except GwtoolError as exc:
        raise GwtoolError(str(exc), job.calibration) from None
    return Prepared(cal, target, script, phantom, evaluator)
