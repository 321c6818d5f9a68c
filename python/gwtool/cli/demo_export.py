"""`gwtool demo export`: a demonstration folder as a standard offline-RL dataset (Minari)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer


def export(
    directory: Path = typer.Argument(..., help="Demonstration folder (episode_*.npz from demo script / record)."),
    minari_id: str = typer.Option(..., "--minari", help="Minari dataset id, e.g. gwtool/lad2d-expert-v0."),
    root: Optional[Path] = typer.Option(None, help="Minari datasets root (default: $MINARI_DATASETS_PATH or ~/.minari/datasets)."),
    include_aborted: bool = typer.Option(False, "--include-aborted", help="Also export aborted/ episodes (stored truncated)."),
    force: bool = typer.Option(False, "--force", help="Replace an existing dataset with the same id."),
) -> None:
    """Export demonstrations as a Minari dataset (observations (4, 84, 84) uint8 frame stacks, Discrete(3) actions)."""
    from gwtool.demo.minari_export import export_minari, require_minari

    require_minari()  # minari (+ h5py) is imported only here so that `gwtool --help` stays fast
    path = export_minari(directory, minari_id, root=root, include_aborted=include_aborted, force=force, progress=True)
    typer.echo(f"wrote Minari dataset {minari_id} to {path}")


def register(app, phantom_app=None, demo_app=None, stats_app=None) -> None:
    demo_app.command("export")(export)
