"""Shared test helpers."""

from __future__ import annotations

import os
from pathlib import Path

import gwtool


def subprocess_env(**extra: str) -> dict[str, str]:
    """Environment for `python -m gwtool` subprocesses: the gwtool this test session imported
    (installed wheel or a dev tree) comes first on PYTHONPATH, so both see the same build."""
    root = str(Path(gwtool.__file__).resolve().parents[1])
    path = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH", "")) if p)
    return {**os.environ, "PYTHONPATH": path, **extra}
