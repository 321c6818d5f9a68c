"""Checks of command-line options shared by commands (one-line GwtoolError, exit 2)."""

from __future__ import annotations

from gwtool.errors import GwtoolError
from gwtool.seeds import SEED_MAX


SETUP_HELP = ("Bench set-up: a bundled preset (bench_jl35, the default) or a set-up YAML, e.g. the "
              "calibrated_setup.yaml of `gwtool calibrate`.")


def check_setup(setup: str | None) -> None:
    """--setup names a bundled set-up preset or a readable, valid set-up YAML (checked before any work)."""
    if setup is not None:
        from gwtool.rodsim.setup import load_setup

        try:
            load_setup(setup)
        except GwtoolError as exc:
            raise GwtoolError(f"--setup: {exc}") from None


def check_seed(seed: int | None, option: str = "--seed") -> None:
    """A seed is a 32-bit word (0 .. 2**32 - 1): numpy's and torch's generators and the episode seeds."""
    if seed is not None and not 0 <= seed <= SEED_MAX:
        raise GwtoolError(f"{option} must be between 0 and {SEED_MAX}, got {seed}")
