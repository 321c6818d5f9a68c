"""`gwtool stats summary | compare | plot | motion`: thin wrappers over gwtool.stats."""

from __future__ import annotations

import json
from enum import Enum
from pathlib import Path
from typing import List, Optional

import typer
from rich.console import Console
from rich.progress import track
from rich.table import Table

from gwtool.errors import GwtoolError
from gwtool.fileio import atomic_write_text, check_output_folder


class Metric(str, Enum):
    steps = "steps"
    time = "time"
    reward = "reward"


class Window(str, Enum):
    last500 = "last500"
    last100 = "last100"
    first100 = "first100"
    all = "all"


class ZeroMethod(str, Enum):
    wilcox = "wilcox"
    pratt = "pratt"
    zsplit = "zsplit"


def _print_table(title: str, header: list[str], cells: list[list[str]]) -> None:
    table = Table(title=title, show_lines=False)
    for h in header:
        table.add_column(h, overflow="fold")
    for line in cells:
        table.add_row(*line)
    Console(width=max(120, 14 * len(header))).print(table)


def _out_dir(out: Path) -> Path:
    """The output folder, created if needed; a file in its place is a user error."""
    check_output_folder(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise GwtoolError(f"cannot create output folder ({exc.strerror})", out) from None
    return out


def summary(
    runs: List[Path] = typer.Argument(..., help="Run folders or episodes.csv files."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Folder for summary.csv and summary.md."),
    window: int = typer.Option(100, help="Moving window (episodes) of the success rate."),
) -> None:
    """Table 2: success-rate milestones, steps / operating time / reward over first 100, last 100, last 500."""
    from gwtool.runs import load_runs
    from gwtool.stats.summary import display_table, summarise, to_csv, to_markdown

    if out is not None:
        check_output_folder(out)
    rows = summarise(load_runs(runs), window=window)
    header, cells = display_table(rows, window)
    _print_table(f"Run summary (success-rate window {window} episodes)", header, cells)
    if out is not None:
        out = _out_dir(out)
        atomic_write_text(out / "summary.csv", to_csv(rows))
        atomic_write_text(out / "summary.md", to_markdown(rows, window))
        typer.echo(f"wrote {out / 'summary.csv'} and {out / 'summary.md'}")


def compare(
    run_a: Path = typer.Argument(..., help="Run A (folder or episodes.csv)."),
    run_b: Path = typer.Argument(..., help="Run B (folder or episodes.csv)."),
    metric: Metric = typer.Option(Metric.steps, help="steps, time (operating time) or reward per episode."),
    window: Window = typer.Option(Window.last500, help="Episodes compared, episode-aligned."),
    zero_method: ZeroMethod = typer.Option(ZeroMethod.wilcox, help="scipy zero_method for zero differences."),
    also_a: List[Path] = typer.Option([], "--also-a", help="More seeds of A (paired in order with --also-b)."),
    also_b: List[Path] = typer.Option([], "--also-b", help="More seeds of B."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Paired Wilcoxon signed-rank test of A against B (d = A - B), significant at p < 0.001."""
    from gwtool.stats.compare import compare_runs
    from gwtool.runs import load_run

    runs_a = [load_run(p) for p in [run_a, *also_a]]
    runs_b = [load_run(p) for p in [run_b, *also_b]]
    res = compare_runs(runs_a, runs_b, metric.value, window.value, zero_method.value)
    if as_json:
        typer.echo(json.dumps(res.to_json()))
        return
    header = ["n", "A mean ± sd", "B mean ± sd", "non-zero", "statistic", "R+", "R-", "p-value",
              "median diff (A-B)", "effect size r", "p < 0.001"]
    cells = [[str(res.n), f"{res.mean_a:.2f} ± {res.sd_a:.2f}", f"{res.mean_b:.2f} ± {res.sd_b:.2f}",
              str(res.n_nonzero), f"{res.statistic:g}", f"{res.r_plus:g}", f"{res.r_minus:g}",
              f"{res.p_value:.3g}", f"{res.median_difference:g}", f"{res.effect_size:.3f}",
              "yes" if res.significant else "no"]]
    _print_table(f"Wilcoxon signed-rank, {metric.value}, {window.value}: {run_a} vs {run_b}", header, cells)


def plot(
    runs: List[Path] = typer.Argument(..., help="Run folders or episodes.csv files."),
    out: Path = typer.Option(..., "-o", "--out", help="Folder for the PNG and SVG figures."),
    window: int = typer.Option(100, help="Moving-average window (episodes)."),
    per_phase: int = typer.Option(5, help="Trajectories drawn per phase (early, middle, late)."),
) -> None:
    """Figure 4 (success rate overall and per target, steps, reward per episode), Figure 5 (tip trajectories)."""
    from gwtool.stats.plots import plot_learning_curves, plot_success_by_target, plot_trajectories
    from gwtool.runs import load_runs

    from gwtool.stats.success import check_window

    check_window(window)  # before the output folder is made
    if per_phase < 0:
        raise GwtoolError(f"--per-phase must be at least 0, not {per_phase}")

    check_output_folder(out)
    loaded = load_runs(runs)
    out = _out_dir(out)
    written = plot_learning_curves(loaded, out, window) + plot_success_by_target(loaded, out, window)
    for run in track(loaded, description="trajectory figures"):
        paths, note = plot_trajectories(run, out, per_phase)
        written += paths
        if note:
            typer.echo(f"{run.name}: {note}", err=True)
    for p in written:
        typer.echo(f"wrote {p}")


def motion(
    runs: List[Path] = typer.Argument(..., help="Run folders with trajectories/."),
    deadband: float = typer.Option(0.0, help="Tracker deadband (camera px): smaller moves stay invisible."),
    camera_mm_per_px: Optional[float] = typer.Option(
        None, "--camera-mm-per-px", help="See the tip through a camera of this resolution (default: the phantom's px)."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Folder for motion CSVs and Figure 6c/d."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object (the motion-statistics file "
                                 "`gwtool calibrate` reads; docs/calibration.md)."),
) -> None:
    """Figure 6c/d: visible tip displacement per command (F/B/R) per zone, commands before moving, still FFFF runs."""
    from gwtool.stats.motion import DISPLACEMENT_BINS, WAIT_BINS, motion_by_model
    from gwtool.stats.plots import plot_motion
    from gwtool.runs import load_runs

    if out is not None:
        check_output_folder(out)
    stats = motion_by_model(load_runs(runs), deadband, progress=not as_json, camera_mm_per_px=camera_mm_per_px)
    rows = [r for m, s in stats.items() for r in s.rows(m)]
    waits = [r for m, s in stats.items() for r in s.wait_rows(m)]
    if as_json:
        from gwtool.stats.motion_file import to_json

        typer.echo(json.dumps(to_json(stats, deadband, camera_mm_per_px)))
    else:
        _print_table(f"Visible tip displacement per command (deadband {deadband:g} px)",
                     ["Model", "Zone", "Cmd", "n"] + [f"{b} px" for b in DISPLACEMENT_BINS],
                     [[r["model"], r["zone"], r["command"], str(r["n"])]
                      + [f"{100 * r[f'p_{b}']:.1f}%" if r["n"] else "-" for b in DISPLACEMENT_BINS] for r in rows])
        _print_table("Commands before the tip moves",
                     ["Model", "Cmd", "moves"] + list(WAIT_BINS),
                     [[r["model"], r["command"], str(r["moves"])] + [str(r[f"n_{b}"]) for b in WAIT_BINS] for r in waits])
        for model, st in stats.items():
            typer.echo(f"{model}: {st.episodes} trajectories; {st.censored} commands at episode ends never moved the tip")
            typer.echo(f"{model}: " + " ".join(f"{k}={v:.3f}" for k, v in st.summary().items())
                       + f" (of {st.ffff_runs} four-forward runs)")
    if out is not None:
        from gwtool.stats.tables import to_csv

        out = _out_dir(out)
        atomic_write_text(out / "motion_displacement.csv", to_csv(rows))
        atomic_write_text(out / "motion_commands_before_move.csv", to_csv(waits))
        for p in plot_motion(stats, out):
            typer.echo(f"wrote {p}", err=as_json)


def register(app: typer.Typer, phantom_app: typer.Typer, demo_app: typer.Typer, stats_app: typer.Typer) -> None:
    """Add the stats sub-commands to `gwtool stats`."""
    stats_app.command("summary")(summary)
    stats_app.command("compare")(compare)
    stats_app.command("plot")(plot)
    stats_app.command("motion")(motion)
