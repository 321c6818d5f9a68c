"""`gwtool demo record | list | replay`: the browser recorder of human demonstrations and its folder tools."""

from __future__ import annotations

import time
import webbrowser
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from gwtool.cli.options import SETUP_HELP, check_setup
from gwtool.errors import GwtoolError


def _split_targets(targets: str) -> list[str]:
    return [t.strip() for t in targets.split(",") if t.strip()]


def record(
    phantom: str = typer.Option("lad2d", help="Bundled phantom name or a folder with phantom.yaml."),
    targets: str = typer.Option("prox-main,prox-side", help="Comma-separated target names."),
    episodes: int = typer.Option(10, help="Completed episodes to record per target (paper: 10)."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Demonstration folder (default: demos/PHANTOM-human)."),
    port: int = typer.Option(8765, help="TCP port of the page (0: any free port)."),
    host: str = typer.Option("127.0.0.1", help="Address to bind; anything but loopback needs --allow-remote."),
    allow_remote: bool = typer.Option(False, "--allow-remote", help="Allow binding a non-loopback address."),
    open_browser: bool = typer.Option(False, "--open/--no-open", help="Open the page in this machine's browser."),
    operator: str = typer.Option("", help="Operator id stored in every episode file."),
    seed: Optional[int] = typer.Option(None, help="Episode k of the folder resets with seed S+k-1."),
    max_steps: int = typer.Option(500, help="Steps after which an episode ends unfinished (paper: 500)."),
    setup: Optional[str] = typer.Option(None, help=SETUP_HELP),
) -> None:
    """Serve the recorder page, record episodes until every target has its quota or the operator finishes."""
    from gwtool.recorder.server import RecorderServer, check_port, is_loopback
    from gwtool.recorder.session import EpisodeResult, RecordingSession

    console = Console()
    if not is_loopback(host) and not allow_remote:
        raise GwtoolError(f"--host {host} is not a loopback address; add --allow-remote to expose the recorder")
    check_port(host, port)
    check_setup(setup)
    out_dir = out if out is not None else Path("demos") / f"{Path(phantom).name}-human"
    session = RecordingSession.for_phantom(
        phantom, _split_targets(targets), out_dir, episodes_per_target=episodes, operator=operator, seed=seed,
        max_steps=max_steps, setup=setup,
    )
    if session.finished.is_set():
        console.print(f"{out_dir}: every target already has {episodes} episodes; nothing to record")
        return
    server = RecorderServer(session, host=host, port=port)
    if not is_loopback(host):
        console.print(f"[bold red]warning:[/] the recorder is reachable from other machines at {escape(server.url)} "
                      "(anyone who can reach it can drive the simulator and write files)")
    port_now = server.server_address[1]
    console.print(f"recorder page: [bold]{escape(server.url)}[/]  (from another machine: ssh -L {port_now}:127.0.0.1:{port_now} "
                  "THIS_HOST, then open the same address there)", soft_wrap=True)
    console.print(f"writing episodes to {out_dir}/  (aborted ones to {out_dir}/aborted/)", markup=False, soft_wrap=True)
    total = episodes * len(session.targets)
    with Progress(TextColumn("demonstrations"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=console) as progress:
        task = progress.add_task("record", total=total, completed=total - session.state()["remaining"])

        def report(r: EpisodeResult) -> None:
            how = "aborted" if r.aborted else ("success" if r.success else f"ended ({r.terminal_reason})")
            counts = ", ".join(f"{t} {d}/{q}" for t, (d, q) in session.state()["progress"].items())
            progress.console.print(f"episode {r.number:5d} {r.target}: {how} in {r.steps} steps -> {r.path}  [{counts}]",
                                   markup=False, highlight=False, soft_wrap=True)
            progress.update(task, completed=total - session.state()["remaining"])

        session.listeners.append(report)
        server.start_background()
        if open_browser:
            webbrowser.open(server.url)
        try:
            while not session.finished.wait(0.2):
                pass
            time.sleep(0.5)  # let the page receive the final state before the server goes away
        except KeyboardInterrupt:
            session.finish()
        finally:
            server.stop()
    done = sum(1 for r in session.results if not r.aborted)
    aborted = sum(1 for r in session.results if r.aborted)
    console.print(f"recorded {done} episodes ({aborted} aborted) in {out_dir}", markup=False, soft_wrap=True)
    if server.refused:
        console.print(f"[bold red]warning:[/] refused {server.refused} requests that did not come from the recorder "
                      "page (another web site or a foreign Host name tried to drive it)", soft_wrap=True)


def list_demos(directory: Path = typer.Argument(..., help="Demonstration folder.")) -> None:
    """Summarise a demonstration folder: episodes per target, successes, steps mean ± sd."""
    from gwtool.recorder.listing import format_steps, summarise_folder

    summary = summarise_folder(directory)
    table = Table(title=f"{directory}")
    for col in ("phantom", "target", "episodes", "success", "steps (mean ± sd)", "source", "operator"):
        table.add_column(col)
    for row in (*summary.targets, summary.overall):
        table.add_row(row.phantom, row.target, str(row.episodes), f"{row.successes}/{row.episodes}",
                      format_steps(row), ",".join(row.sources), ",".join(row.operators))
    console = Console()
    console.print(table)
    console.print(f"{summary.transitions} transitions; {summary.aborted} aborted episodes kept apart in aborted/ "
                  "(paper: 40 human episodes, 3234 transitions, 82.1 ± 34.2 steps)", markup=False)


def replay(
    episode: Path = typer.Argument(..., help="Episode file (DIR/episode_00001.npz, DIR/episode_00001 or DIR/1)."),
    out: Path = typer.Option(..., "-o", "--out", help="Output GIF."),
    scale: int = typer.Option(4, help="Magnification of the 84x84 focus window."),
    fps: float = typer.Option(8.0, help="Frames per second."),
) -> None:
    """Render a demonstration episode as an annotated GIF of the focus window."""
    from gwtool.recorder.replay import render_gif

    path = render_gif(episode, out, scale=scale, fps=fps)
    typer.echo(f"wrote {path}")


def register(app: typer.Typer, phantom_app: typer.Typer, demo_app: typer.Typer, stats_app: typer.Typer) -> None:
    """Add record, list and replay to `gwtool demo`."""
    demo_app.command("record")(record)
    demo_app.command("list")(list_demos)
    demo_app.command("replay")(replay)
