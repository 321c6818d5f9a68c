"""`gwtool calibrate` as a function: check the inputs, search, then write the calibrated set-up and the report.

OUT/ receives study.db (the Optuna study), calibrated_setup.yaml (the base set-up with the best
values, a valid set-up file for train / eval / demo / navigate), report.md, report.json and report.png.
Everything is written atomically, after the search; an interrupted search leaves only the study.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from optuna.trial import TrialState

from gwtool.calibrate.evaluate import Evaluation
from gwtool.calibrate.job import Job, Prepared, prepare
from gwtool.calibrate.report import build_report, plot_report, stats_from_json, to_markdown, write_json
from gwtool.calibrate.search import optimise
from gwtool.errors import GwtoolError
from gwtool.fileio import atomic_write_text, check_output_folder
from gwtool.yamlio import parse_yaml

SETUP_FILE = "calibrated_setup.yaml"


@dataclass(frozen=True)
class Result:
    report: dict[str, Any]
    out: Path
    files: tuple[Path, ...]


def calibrate(target: str | Path, calibration: str | Path, out: str | Path, model: str | None = None,
              trials: int | None = None, workers: int = 1, resume: bool = False, progress: bool = True) -> Result:
    """Fit the calibration file's free parameters to the target; see the module docstring for OUT/."""
    out = Path(out)
    check_output_folder(out)
    if workers < 1:
        raise GwtoolError(f"--workers must be at least 1, not {workers}")
    if trials is not None and trials < 1:
        raise GwtoolError(f"--trials must be at least 1, not {trials}")
    job = Job(str(calibration), str(target), model)
    prepared = prepare(job)
    n = trials or prepared.calibration.spec.search.trials
    db = out / "study.db"
    if db.exists() and not resume:
        raise GwtoolError("a calibration study is already here; --resume continues it, or choose another --out", db)
    if resume and not db.exists():
        raise GwtoolError("--resume: no calibration study here to continue", db)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise GwtoolError(f"cannot create output folder ({exc.strerror})", out) from None
    study = optimise(job, prepared, db, n, workers=workers, resume=resume, progress=progress)
    return finish(prepared, study, out)


def _evaluation(prepared: Prepared, trial: Any) -> Evaluation:
    t = prepared.target
    stats, steps = stats_from_json(trial.user_attrs["stats"], t.deadband_px, t.mm_per_px)
    ev = Evaluation(stats, steps, int(trial.user_attrs["sim_errors"]), int(trial.user_attrs["commands"]),
                    float(trial.user_attrs["wall_s"]))
    return prepared.evaluator.score(ev)


def finish(prepared: Prepared, study: Any, out: Path) -> Result:
    """Report and calibrated set-up from a finished study."""
    trials = study.get_trials(deepcopy=False)
    done = [t for t in trials if t.state == TrialState.COMPLETE]
    if not done:
        raise GwtoolError("no trial completed: every candidate was refused by the set-up model or failed", out)
    start = next((t for t in done if t.user_attrs.get("role") == "start"), None)
    if start is None:
        raise GwtoolError("the study has no completed start trial (trial 0); run it again without --resume", out)
    best = min(done, key=lambda t: t.value)
    summary = {"best_params": dict(best.params), "best_trial": best.number,
               "trials": {"completed": len(done), "pruned": sum(t.state == TrialState.PRUNED for t in trials),
                          "failed": sum(t.state == TrialState.FAIL for t in trials)}}
    rep = build_report(prepared, _evaluation(prepared, start), _evaluation(prepared, best), summary)
    calibrated = prepared.calibration.candidate(best.params)
    files = (write_setup(calibrated, rep, out / SETUP_FILE), write_json(rep, out / "report.json"))
    atomic_write_text(out / "report.md", to_markdown(rep))
    png = plot_report(rep, [(t.number, t.value) for t in done], out / "report.png")
    return Result(rep, out, files + (out / "report.md", png))


def write_setup(setup: Any, rep: dict[str, Any], path: Path) -> Path:
    """The calibrated set-up as YAML (a header says what it was fitted to), checked by loading it back."""
    data = setup.model_dump(mode="json")
    if "name" in data:
        data["name"] = f"{data['name']}_calibrated"
    fitted = ", ".join(f"{p['path']} = {p['calibrated']:.6g}" for p in rep["parameters"])
    header = (f"# Calibrated by gwtool calibrate to {rep['target']['path']} ({rep['target']['kind']}):\n"
              f"# {fitted}\n# loss {rep['loss']['before']:.4f} -> {rep['loss']['after']:.4f} "
              f"(count-weighted TV {rep['tv']['before']:.4f} -> {rep['tv']['after']:.4f})\n")
    text = header + yaml.safe_dump(data, sort_keys=False)
    type(setup).model_validate(parse_yaml(text, path))
    atomic_write_text(path, text)
    return path
