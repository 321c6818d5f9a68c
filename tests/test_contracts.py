"""docs/contracts.md stays true: every import it shows runs and every gwtool.* name it mentions exists."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

CONTRACTS = Path(__file__).resolve().parents[1] / "docs" / "contracts.md"
_NAME = re.compile(r"\bgwtool(?:\.[A-Za-z_]\w*)+")


def _code_imports(text: str) -> list[str]:
    """`from gwtool... import ...` / `import gwtool...` lines of the python code blocks."""
    lines, inside = [], False
    for line in text.splitlines():
        if line.startswith("```"):
            inside = line.strip() == "```python"
            continue
        statement = line.split("#")[0].strip()
        if inside and re.match(r"(from gwtool\S* import |import gwtool)", statement):
            lines.append(statement)
    return lines


def _resolve(dotted: str) -> object:
    """The module or attribute a dotted name refers to (the longest importable module prefix, then attributes)."""
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ModuleNotFoundError as exc:
            if exc.name is not None and not ".".join(parts[:k]).startswith(exc.name):
                raise
            continue
        for attr in parts[k:]:
            obj = getattr(obj, attr)
        return obj
    raise ModuleNotFoundError(dotted)


TEXT = CONTRACTS.read_text(encoding="utf-8")


@pytest.mark.parametrize("statement", _code_imports(TEXT))
def test_every_import_in_the_contracts_runs(statement):
    exec(statement, {})


def test_every_gwtool_name_in_the_contracts_exists():
    names = sorted(set(_NAME.findall(TEXT)))
    assert len(names) > 30
    missing = []
    for name in names:
        try:
            _resolve(name)
        except (ImportError, AttributeError) as exc:
            missing.append(f"{name} ({type(exc).__name__}: {exc})")
    assert not missing, "names in docs/contracts.md that do not exist:\n" + "\n".join(missing)
