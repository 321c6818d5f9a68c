"""The `gwtool` console script: assembles the sub-commands and turns user errors into one line + exit 2."""

from __future__ import annotations

import importlib
import sys

import typer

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
    "gwtool.cli.train",
    "gwtool.cli.stats",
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


_register_all()


def main() -> None:
    """Entry point: run the app, print user errors (GwtoolError, ValueError from validation) on one line."""
    from gwtool.errors import GwtoolError

    try:
        rv = app(standalone_mode=False)
    except GwtoolError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        sys.exit(exc.exit_code)
    except (typer.Abort, KeyboardInterrupt):
        typer.secho("aborted", err=True)
        sys.exit(130)
    except SystemExit:
        raise
    except Exception as exc:  # click usage errors arrive here in non-standalone mode
        import click

        if isinstance(exc, click.exceptions.ClickException):
            exc.show()
            sys.exit(2)
        raise
    sys.exit(rv if isinstance(rv, int) else 0)


if __name__ == "__main__":
    main()
