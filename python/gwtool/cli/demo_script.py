"""`gwtool demo script`: synthetic demonstrations from the scripted expert, in the demo episode format."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from gwtool.cli.options import SETUP_HELP, check_setup
from gwtool.errors import GwtoolError
from gwtool.fileio import check_output_folder


def script(
    phantom: str = typer.Option("lad2d", help="Bundled phantom name or a folder with phantom.yaml."),
    targets: str = typer.Option("prox-main,prox-side", help="Comma-separated target names (or 'all')."),
    episodes: int = typer.Option(10, help="Successful episodes to write per target (paper: 10)."),
    out: Path = typer.Option(..., "-o", "--out", help="Demonstration folder."),
    seed: int = typer.Option(0, help="Attempt k (from 1) resets with seed S+E+k-1 (E: episodes already in the folder)."),
    max_attempts: int = typer.Option(3, help="Give up on a target after this many attempts per wanted episode."),
    device: Optional[str] = typer.Option(None, help="Device preset name or YAML file (default: the bundled default wire)."),
    setup: Optional[str] = typer.Option(None, help=SETUP_HELP),
) -> None:
    """Let the scripted expert perform episodes and write the successful ones as demonstration files."""
    from gwtool.demo.script import script_demos
    from gwtool.env.env import resolve_targets
    from gwtool.phantom.cache import load_cached

    if episodes < 1:
        raise GwtoolError("--episodes must be at least 1")
    check_setup(setup)
    check_output_folder(out)  # before any episode is recorded, so none is lost
    console = Console()
    names = resolve_targets(load_cached(phantom), None, targets)
    with Progress(TextColumn("scripted demonstrations {task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=console) as progress:
        task = progress.add_task("", total=max(episodes, 0) * len(names))
        result = script_demos(out, phantom=phantom, targets=targets, episodes=episodes, seed=seed,
                              max_attempts=max_attempts, device=device, setup=setup,
                              on_episode=lambda name: progress.update(task, advance=1, description=name))
    console.print(f"wrote {sum(result.written.values())} episodes to {out}/ in {result.attempts} attempts: "
                  + ", ".join(f"{n} {k}/{episodes}" for n, k in result.written.items()))


def register(app, phantom_app=None, demo_app=None, stats_app=None) -> None:
    demo_app.command("script")(script)
