"""`gwtool demo script`: synthetic demonstrations from the scripted expert, in the demo episode format."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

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
) -> None:
    """Let the scripted expert perform episodes and write the successful ones as demonstration files."""
    from gwtool.demo.format import episode_paths, load_episode, next_episode_path, save_episode
    from gwtool.env.env import GuidewireEnv, resolve_targets
    from gwtool.env.expert import run_expert_episode

    if episodes < 1:
        raise GwtoolError("--episodes must be at least 1")
    check_output_folder(out)  # before any episode is recorded, so none is lost
    console = Console()
    env = GuidewireEnv(phantom=phantom, stage=None, targets=targets, device=device, seed=seed)
    names = resolve_targets(env.phantom, None, targets)
    existing = episode_paths(out, include_aborted=True) if out.is_dir() else []
    if existing:
        first = load_episode(existing[0])
        if first.phantom_hash and first.phantom_hash != str(env.phantom.hash):
            raise GwtoolError(f"folder holds demonstrations of another phantom ({first.phantom} {first.phantom_hash})", out)
    written = {n: 0 for n in names}
    # Appending to a folder continues the seed sequence, so no episode is repeated.
    attempts = len(existing)
    with Progress(TextColumn("scripted demonstrations {task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=console) as progress:
        task = progress.add_task("", total=episodes * len(names))
        for name in names:
            progress.update(task, description=name)
            tries = 0
            while written[name] < episodes and tries < episodes * max_attempts:
                tries += 1
                attempts += 1
                ep = run_expert_episode(env, name, seed + attempts - 1)
                if ep.success:
                    save_episode(next_episode_path(out), ep.to_demo(env.phantom, "script", "scripted-expert"))
                    written[name] += 1
                    progress.advance(task)
    total = sum(written.values())
    console.print(f"wrote {total} episodes to {out}/ in {attempts - len(existing)} attempts: "
                  + ", ".join(f"{n} {written[n]}/{episodes}" for n in names))
    short = [n for n in names if written[n] < episodes]
    if short:
        raise GwtoolError(f"the scripted expert reached {', '.join(short)} too rarely "
                          f"({max_attempts} attempts per wanted episode)", out)


def register(app, phantom_app=None, demo_app=None, stats_app=None) -> None:
    demo_app.command("script")(script)
