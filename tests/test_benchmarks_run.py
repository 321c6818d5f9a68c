"""Every benchmark script still starts against today's package: its imports resolve and --help exits 0.

Benchmarks are run by hand (their figures go in the README), so an API change that breaks one would
otherwise go unnoticed until the next measurement."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from conftest import subprocess_env

BENCHMARKS = sorted(p for p in (Path(__file__).resolve().parents[1] / "benchmarks").glob("*.py") if p.name != "cpu.py")


def test_there_are_benchmarks():
    assert {"rodsim_speed.py", "env_speed.py", "agent_speed.py", "motion_fidelity.py"} <= {p.name for p in BENCHMARKS}


@pytest.mark.parametrize("script", BENCHMARKS, ids=lambda p: p.stem)
def test_benchmark_starts(script):
    res = subprocess.run([sys.executable, str(script), "--help"], env=subprocess_env(), capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "usage" in res.stdout.lower()
