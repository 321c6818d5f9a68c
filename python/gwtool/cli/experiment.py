"""`gwtool experiment run | report`: thin wrappers over gwtool.experiment (Table 1's graph, Table 2 beside the paper)."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Optional

import typer

from gwtool.errors import GwtoolError


class ExecutorKind(str, Enum):
    local = "local"
    ray = "ray"


class DeviceKind(str, Enum):
    auto = "auto"
    cpu = "cpu"
    cuda = "cuda"


def _seeds(text: str | None) -> list[int] | None:
    if text is None:
        return None
    try:
        return [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise GwtoolError(f"--seeds wants comma-separated integers, got {text!r}") from None


def run(
    spec: str = typer.Argument(..., help="Bundled spec name (table1, chain_p2_m3_d2) or an experiment YAML."),
    out: Path = typer.Option(..., "-o", "--out", help="Experiment folder: one run folder per model and seed."),
    workers: Optional[int] = typer.Option(None, help="Tasks at once (local: default one per core; ray: local cluster size)."),
    executor: ExecutorKind = typer.Option(ExecutorKind.local, help="local process pool, or a Ray cluster."),
    address: Optional[str] = typer.Option(None, help="Ray cluster address (default: start a local one)."),
    device: DeviceKind = typer.Option(DeviceKind.auto, help="Where the networks train: auto picks cuda when present."),
    demos: Optional[Path] = typer.Option(None, help="Recorded demonstrations for P1/M1 (default: the scripted expert's)."),
    episodes: Optional[int] = typer.Option(None, help="Episodes per training run (default: the spec's)."),
    seeds: Optional[str] = typer.Option(None, help="Comma-separated seeds (default: the spec's)."),
    cpus_per_task: int = typer.Option(1, help="Ray: CPUs requested per task."),
    progress: bool = typer.Option(True, help="Show the graph's progress."),
) -> None:
    """Run the experiment graph: every model once its parents are trained; finished runs are skipped,
    interrupted ones resumed. Ctrl-C saves the running runs' checkpoints; run again to continue."""
    from gwtool.experiment.runner import run_experiment

    result = run_experiment(spec, out, executor=executor.value, workers=workers, address=address, device=device.value,
                            demos=demos, overrides={"episodes": episodes, "seeds": _seeds(seeds)}, progress=progress,
                            cpus_per_task=cpus_per_task, echo=typer.echo)
    for tid, message in result.errors.items():
        typer.secho(f"{tid}: {message}", err=True, fg="red")
    typer.echo(result.summary())
    if result.interrupted:
        raise typer.Exit(130)
    if not result.ok:
        raise typer.Exit(1)


def report(
    folder: Path = typer.Argument(..., help="Experiment folder written by `gwtool experiment run`."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Report folder (default: FOLDER/report)."),
) -> None:
    """Table 2 beside the paper's numbers, the paper's paired Wilcoxon comparisons and Figure 4 curves
    (report.md, report.json, figures)."""
    from gwtool.experiment.report import write_report

    paths = write_report(folder, out)
    typer.echo((paths["markdown"]).read_text(encoding="utf-8"))
    typer.echo(f"wrote {', '.join(str(p) for p in paths.values() if not isinstance(p, list))}")


def register(app: typer.Typer, phantom_app=None, demo_app=None, stats_app=None) -> None:
    experiment_app = typer.Typer(help="Table 1's graph of training runs as one command; Table 2 beside the paper.",
                                 no_args_is_help=True)
    experiment_app.command("run")(run)
    experiment_app.command("report")(report)
    app.add_typer(experiment_app, name="experiment")
