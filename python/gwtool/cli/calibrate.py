"""`gwtool calibrate TARGET --params FILE -o OUT`: a thin wrapper over gwtool.calibrate.run.calibrate."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional

import typer


def calibrate(
    target: Path = typer.Argument(..., help="A robot log (LOG.csv beside LOG.json) or a motion-statistics JSON "
                                            "(`gwtool stats motion --json`)."),
    params: Path = typer.Option(..., "--params", "-p", help="Calibration file (YAML): base set-up, free parameters "
                                                            "and bounds (docs/calibration.md)."),
    out: Path = typer.Option(..., "-o", "--out", help="Folder for study.db, calibrated_setup.yaml and the report."),
    model: Optional[str] = typer.Option(None, help="Which model of a motion-statistics file with several."),
    trials: Optional[int] = typer.Option(None, help="Completed trials to reach (default: the file's search.trials)."),
    workers: Optional[int] = typer.Option(None, help="Worker processes sharing the study (default: usable cores)."),
    resume: bool = typer.Option(False, "--resume", help="Continue the study in OUT/study.db."),
) -> None:
    """Fit the simulator's set-up to a robot's command-to-motion statistics (Optuna CMA-ES, resumable)."""
    from gwtool.calibrate.run import calibrate as run
    from gwtool.calibrate.search import Interrupted

    n = workers if workers is not None else len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
    try:
        res = run(target, params, out, model=model, trials=trials, workers=n, resume=resume)
    except Interrupted as exc:
        typer.echo(f"{exc}; `gwtool calibrate ... --resume` continues the study in {out / 'study.db'}", err=True)
        raise typer.Exit(130) from None
    rep = res.report
    for p in rep["parameters"]:
        typer.echo(f"{p['path']}: {p['start']:.4g} -> {p['calibrated']:.4g}  (bounds {p['low']:g} .. {p['high']:g})")
    typer.echo(f"loss {rep['loss']['before']:.4f} -> {rep['loss']['after']:.4f}, count-weighted TV "
               f"{rep['tv']['before']:.4f} -> {rep['tv']['after']:.4f}, {rep['trials']['completed']} trials")
    for f in res.files:
        typer.echo(f"wrote {f}")


def register(app: typer.Typer, phantom_app: typer.Typer, demo_app: typer.Typer, stats_app: typer.Typer) -> None:
    """Add `gwtool calibrate`."""
    app.command("calibrate")(calibrate)
