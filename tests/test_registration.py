"""`import gwtool` registers gwtool's Gymnasium ids (issue 10), whichever of gwtool and Gymnasium comes first,
without importing Gymnasium itself; the README's environment example runs exactly as written."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import subprocess_env

README = Path(__file__).resolve().parents[1] / "README.md"


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], env=subprocess_env(), capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize("order", ["gwtool first", "gymnasium first"])
def test_import_gwtool_registers_the_environments(order):
    imports = "import gwtool, gymnasium" if order == "gwtool first" else "import gymnasium, gwtool"
    res = _run(f"{imports}\nfrom gymnasium.envs.registration import registry\n"
               "print(sorted(i for i in registry if i.startswith('gwtool/')))")
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "['gwtool/Guidewire-v0', 'gwtool/ToyGoalSide-v0']"


def test_import_gwtool_stays_cheap():
    res = _run("import sys, gwtool\nprint(sorted(m for m in ('gymnasium', 'numpy', 'torch') if m in sys.modules))")
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


def test_readme_environment_example_runs_as_written():
    text = README.read_text(encoding="utf-8")
    section = text[text.index("## Environment"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert code.startswith("import gymnasium as gym\nimport gwtool")
    res = _run(code + "\nprint(obs.shape, obs.dtype, info['goal'])")
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("(4, 84, 84) uint8 prox-")
