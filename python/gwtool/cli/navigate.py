"""`gwtool navigate`: the scripted expert drives the wire to each target; writes OUT/path.png and a summary."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from gwtool.cli.options import SETUP_HELP, check_seed, check_setup
from gwtool.fileio import atomic_write_bytes, atomic_write_text, check_output_folder


def navigate(
    phantom: str = typer.Option("lad2d", help="Bundled phantom name or a folder with phantom.yaml."),
    target: str = typer.Option("all", help="A target name, comma-separated names, or 'all'."),
    out: Path = typer.Option(Path("out/navigate"), "-o", "--out", help="Output folder for path.png and summary.json."),
    seed: int = typer.Option(0, help="Seed of the episodes (target k uses seed S+k)."),
    device: Optional[str] = typer.Option(None, help="Device preset name or YAML file (default: the bundled default wire)."),
    setup: Optional[str] = typer.Option(None, help=SETUP_HELP),
) -> None:
    """Drive the wire through the phantom with the scripted expert and picture the path it took."""
    import cv2

    from gwtool.env.env import GuidewireEnv, resolve_targets
    from gwtool.env.expert import run_expert_episode
    from gwtool.env.render import path_picture

    check_seed(seed)
    check_setup(setup)
    check_output_folder(out)
    console = Console()
    env = GuidewireEnv(phantom=phantom, stage=None, targets=target, device=device, seed=seed, setup=setup)
    names = resolve_targets(env.phantom, None, target)
    episodes, wires = [], []
    with Progress(TextColumn("navigating {task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=console) as progress:
        task = progress.add_task("", total=len(names))
        for k, name in enumerate(names):
            progress.update(task, description=name)
            episodes.append(run_expert_episode(env, name, seed + k))
            wires.append(env.wire_px())
            progress.advance(task)
    rows = [
        {
            "target": ep.target, "success": ep.success, "steps": ep.steps, "terminal_reason": ep.info.get("terminal_reason", ""),
            "operating_time_s": round(ep.operating_time_s, 3), "wall_time_s": round(ep.env_wall_time_s, 3),
            "total_reward": round(ep.total_reward, 4), "max_wall_force_n": float(ep.max_wall_force),
            "final_tip_px": [round(float(v), 2) for v in ep.tip_px[-1]],
            "path_distance_px": round(float(ep.info.get("path_distance_px", float("nan"))), 2), "seed": ep.seed,
        }
        for ep in episodes
    ]
    img = path_picture(env, episodes, wires)
    ok, png = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    atomic_write_bytes(out / "path.png", png.tobytes())
    summary = {"phantom": str(env.phantom.id), "phantom_hash": str(env.phantom.hash), "seed": seed,
               "reached": sum(r["success"] for r in rows), "targets": rows, "sim_errors": env.sim_errors}
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    table = Table(title=f"scripted navigation in {env.phantom.id}")
    for col in ("target", "result", "steps", "operating time (s)", "max wall force (N)"):
        table.add_column(col)
    for r in rows:
        table.add_row(r["target"], "reached" if r["success"] else r["terminal_reason"], str(r["steps"]),
                      f"{r['operating_time_s']:.1f}", f"{r['max_wall_force_n']:.3f}")
    console.print(table)
    console.print(f"reached {summary['reached']}/{len(rows)} targets; wrote {out / 'path.png'} and {out / 'summary.json'}")


def register(app, phantom_app=None, demo_app=None, stats_app=None) -> None:
    app.command("navigate")(navigate)
