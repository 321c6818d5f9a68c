"""Checks of command-line options shared by commands (one-line GwtoolError, exit 2)."""

from __future__ import annotations

from gwtool.errors import GwtoolError
from gwtool.seeds import SEED_MAX


def check_seed(seed: int | None, option: str = "--seed") -> None:
    """A seed is a 32-bit word (0 .. 2**32 - 1): numpy's and torch's generators and the episode seeds."""
    if seed is not None and not 0 <= seed <= SEED_MAX:
        raise GwtoolError(f"{option} must be between 0 and {SEED_MAX}, got {seed}")
