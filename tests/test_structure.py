"""The package's import structure: no import cycles, and imports at the top of modules except where a
heavy or optional library is deferred on purpose (each such place is listed here with its reason)."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import gwtool

ROOT = Path(gwtool.__file__).resolve().parent

# modules whose imports may sit inside functions, and why (a key ending in "." covers a package's modules)
DEFERRED = {
    "gwtool.cli.": "command bodies import what they need, so that `gwtool --help` stays fast",
    "gwtool.phantom.phantom": "the centreline pipeline (skan, numba) loads only when a phantom is built",
    "gwtool.phantom": "the image import pipeline (scikit-image, scipy.stats, skan, matplotlib) loads on first use",
    "gwtool.demo.minari_export": "minari is an optional dependency (pip install gwtool[minari])",
    "gwtool.phantom.mesh_import": "vtk (for .vtk/.vtp surface models) is optional",
    "gwtool.experiment": "the runner and the report (executors, stats, plotting) load on first use",
    "gwtool.experiment.executors": "Ray is optional (pip install gwtool[ray])",
    "gwtool.calibrate.report": "matplotlib loads only when the report's figure is drawn, not in the search's workers",
    "gwtool.registration": "`import gwtool` registers its environments without importing Gymnasium itself",
    "gwtool.env.backend": "the robot backend (protocol, camera, tracker), built on this module's WireView, loads "
                          "only for backend='robot://...'",
    "gwtool.rodsim": "owned by the physics core (its restructuring is under way)",
    "gwtool.rodsim.": "owned by the physics core (its restructuring is under way)",
}


def _deferred(name: str) -> bool:
    return any(name == k or (k.endswith(".") and name.startswith(k)) for k in DEFERRED)


def _modules() -> dict[str, Path]:
    mods = {}
    for path in ROOT.rglob("*.py"):
        parts = path.relative_to(ROOT.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        mods[name] = path
    return mods


def _imports(name: str, path: Path, mods: dict[str, Path]) -> tuple[set[str], list[tuple[int, str]]]:
    """gwtool modules `name` imports (at the top, and inside functions unless the module defers them on purpose)
    and the imports inside its functions."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    targets, nested = set(), []
    in_functions = {id(sub) for node in ast.walk(tree) if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
                    for sub in ast.walk(node)}
    for node in ast.walk(tree):
        if id(node) in in_functions and _deferred(name):
            continue
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([node.module] if node.module else []))
            subs = [f"{base}.{a.name}" for a in node.names]
            targets |= {s for s in subs if s in mods} | ({base} if any(s not in mods for s in subs) else set())
        elif isinstance(node, ast.Import):
            targets |= {a.name for a in node.names}
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not _deferred(name):
            nested += [(sub.lineno, ast.unparse(sub)) for sub in ast.walk(node)
                       if isinstance(sub, (ast.Import, ast.ImportFrom))]
    return {t for t in targets if t in mods and t != name}, nested


def test_no_import_cycles():
    mods = _modules()
    graph = {name: _imports(name, path, mods)[0] for name, path in mods.items()}
    state: dict[str, int] = {}
    cycles = []

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = 2

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for name in sorted(graph):
        if name not in state:
            visit(name, [name])
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_imports_at_the_top_of_modules():
    mods = _modules()
    late = []
    for name, path in sorted(mods.items()):
        late += [f"{name}:{line}: {text}" for line, text in _imports(name, path, mods)[1]]
    assert not late, "imports inside functions:\n" + "\n".join(late)
