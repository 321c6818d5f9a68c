"""The `gwtool` console script: assembles the sub-commands and turns user errors into one line + exit 2."""

from __future__ import annotations

import functools
import importlib
import sys

import typer

from gwtool.errors import GwtoolError

app = typer.Typer(
    help="gwtool: train and evaluate RL agents that steer a coronary guidewire in the rodsim simulator.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
phantom_app = typer.Typer(help="Import, build, show and list vessel phantoms.", no_args_is_help=True)
demo_app = typer.Typer(help="Record, script, list and replay demonstrations.", no_args_is_help=True)
stats_app = typer.Typer(help="Statistics and figures over run folders.", no_args_is_help=True)
app.add_typer(phantom_app, name="phantom")
app.add_typer(demo_app, name="demo")
app.add_typer(stats_app, name="stats")

# Each module defines register(app, phantom_app=..., demo_app=..., stats_app=...) and keeps heavy
# imports (torch, cv2) inside its command bodies so that `gwtool --help` stays fast.
_COMMAND_MODULES = (
    "gwtool.cli.phantom",
    "gwtool.cli.navigate",
    "gwtool.cli.demo_script",
    "gwtool.cli.demo_record",
    "gwtool.cli.demo_export",
    "gwtool.cli.train",
    "gwtool.cli.stats",
    "gwtool.cli.robot",
    "gwtool.cli.experiment",
    "gwtool.cli.calibrate",
)


def _register_all() -> None:
    groups = {"app": app, "phantom_app": phantom_app, "demo_app": demo_app, "stats_app": stats_app}
    for name in _COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:
                continue
            raise
        module.register(**groups)
    # Sub-apps a module adds itself (app.add_typer) are wrapped too.
    for group in {id(g): g for g in [*groups.values(), *(i.typer_instance for i in app.registered_groups)]}.values():
        for info in group.registered_commands:
            info.callback = _user_errors(info.callback)


def _user_errors(callback):
    """Wrap a command so a GwtoolError prints one red line and exits 2, also under typer's CliRunner."""
    if getattr(callback, "_gwtool_wrapped", False):
        return callback

    @functools.wraps(callback)
    def wrapper(*args, **kwargs):
        try:
            return callback(*args, **kwargs)
        except GwtoolError as exc:
            typer.secho(f"error: {exc}", err=True, fg="red")
            raise typer.Exit(exc.exit_code) from None

    wrapper._gwtool_wrapped = True
    return wrapper


_register_all()


def main() -> None:
    """Entry point: typer handles usage errors (exit 2); user errors (GwtoolError) print one line and exit 2."""
    try:
        app()
    except GwtoolError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        sys.exit(exc.exit_code)


if __name__ == "__main__":
    main()
