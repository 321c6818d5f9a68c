"""The experiment as a task graph (networkx): one task per train node and seed, one per demos node.

Every task owns one folder under the experiment folder (`OUT/P2-seed0/` is a run folder as
`gwtool train` writes it, `OUT/demos/` a demonstration folder). A task's state is read from its
folder alone, so a rerun of the same spec skips finished tasks and resumes interrupted ones, and
any number of runners on a shared file system see the same picture.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import networkx as nx

from gwtool.demo.script import successful_counts
from gwtool.errors import GwtoolError
from gwtool.experiment.spec import ExperimentSpec, NodeSpec
from gwtool.runs import RunFolder
from gwtool.runs import RunFolder
from gwtool.runs.folder import setup_relative_to
from gwtool.train.config import load_run_config, merge
from gwtool.train.presets import compose_config

DONE, PARTIAL, NEW = "done", "partial", "new"


@dataclass(frozen=True)
class Task:
    """One unit of work: train node x seed (`P2-seed0`) or a demos node (`demos`)."""

    id: str
    node: str
    kind: str  # train | demos
    seed: int | None
    folder: Path
    total: int  # train: episodes; demos: successful episodes over all targets
    payload: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)  # what the worker needs


@dataclass
class Plan:
    """The resolved graph: tasks by id and the dependency DiGraph (edge parent -> child)."""

    spec: ExperimentSpec
    out: Path
    tasks: dict[str, Task]
    graph: nx.DiGraph
    demo_sources: dict[str, str]  # train node -> "scripted expert (OUT/demos)" | "recorded (DIR)" | ""

    def order(self) -> list[str]:
        """Task ids in a topological order that keeps the spec's node order where it can."""
        rank = {n: i for i, n in enumerate(self.spec.nodes)}
        return list(nx.lexicographical_topological_sort(
            self.graph, key=lambda t: (rank[self.tasks[t].node], self.tasks[t].seed or 0)))

    def parents(self, task_id: str) -> list[str]:
        return list(self.graph.predecessors(task_id))


def task_id(node: str, seed: int | None) -> str:
    return node if seed is None else f"{node}-seed{seed}"


def _resolve_path(value: str, base: Path | None) -> Path:
    p = Path(value).expanduser()
    return p if p.is_absolute() or base is None else base / p


def build_plan(spec: ExperimentSpec, out: str | Path, base: Path | None = None, demos: str | Path | None = None,
               threads: int = 1) -> Plan:
    """Resolve the spec into tasks with fully composed run configs (validated now, before anything runs).

    `demos`: a folder of recorded demonstrations that replaces every demos node (the paper's human ones)."""
    out = Path(out).resolve()
    recorded = Path(demos).resolve() if demos else None
    if recorded is not None:
        _check_demo_folder(recorded)
    tasks: dict[str, Task] = {}
    graph = nx.DiGraph()
    sources: dict[str, str] = {}
    needed_demo_nodes = set()
    for name, node in spec.train_nodes().items():
        if node.demos and node.demos in spec.nodes and recorded is None:
            needed_demo_nodes.add(node.demos)
    for name, node in spec.nodes.items():
        if node.kind == "demos" and name in needed_demo_nodes:
            _add(tasks, graph, _demos_task(spec, name, node, out))
    for name, node in spec.train_nodes().items():
        for seed in spec.seeds:
            tid = task_id(name, seed)
            parents: list[str] = []
            init = reset_head = reset_noise = None
            if node.init is not None:
                parent = task_id(node.init.source, seed)
                parents.append(parent)
                init = str(out / parent / "model.pt")
                reset_head = node.init.reset_head
                reset_noise = node.init.reset_noise
            demo_dir, sources[name] = None, ""
            if node.demos:
                if node.demos in spec.nodes:
                    if recorded is not None:
                        demo_dir, sources[name] = recorded, f"recorded ({recorded})"
                    else:
                        parents.append(node.demos)
                        demo_dir = out / node.demos
                        sources[name] = f"scripted expert ({demo_dir})"
                else:
                    demo_dir = _resolve_path(node.demos, base)
                    _check_demo_folder(demo_dir)
                    sources[name] = f"recorded ({demo_dir})"
            yaml_data = setup_relative_to(merge(spec.config, node.config), base)  # a set-up file beside the spec
            try:
                cfg = compose_config(node.preset, yaml_data, f"node {name}", stage=node.stage,
                                     phantom=node.phantom or spec.phantom, targets=node.targets,
                                     init=init, reset_head=reset_head, reset_noise=reset_noise,
                                     demos=str(demo_dir) if demo_dir else None,
                                     episodes=node.episodes or spec.episodes, seed=seed, model=name,
                                     threads=threads)
            except GwtoolError as exc:
                raise GwtoolError(f"experiment node {name}: {exc}") from None
            task = Task(tid, name, "train", seed, out / tid, cfg.episodes, {"config": cfg.to_dict()})
            _add(tasks, graph, task)
            for p in parents:
                graph.add_edge(p, tid)
    if not nx.is_directed_acyclic_graph(graph):
        cycle = " -> ".join(u for u, _ in nx.find_cycle(graph))
        raise GwtoolError(f"experiment graph has a cycle: {cycle}")
    return Plan(spec, out, tasks, graph, sources)


def _add(tasks: dict[str, Task], graph: nx.DiGraph, task: Task) -> None:
    tasks[task.id] = task
    graph.add_node(task.id)


def _demos_task(spec: ExperimentSpec, name: str, node: NodeSpec, out: Path) -> Task:
    per_target = node.episodes or 10
    payload = {"phantom": node.phantom or spec.phantom, "targets": list(node.targets or []),
               "episodes": per_target, "seed": node.seed}
    return Task(name, name, "demos", None, out / name, per_target * len(node.targets or []), payload)


def _check_demo_folder(folder: Path) -> None:
    if not folder.is_dir() or not any(folder.glob("episode_*.npz")):
        raise GwtoolError("no demonstration episodes (episode_*.npz) in folder", folder)


# ------------------------------------------------------------------ state of a task's folder
def episodes_done(folder: Path) -> int:
    """Rows of RUN/episodes.csv (0 when absent): episodes finished and logged."""
    path = Path(folder) / "episodes.csv"
    if not path.is_file():
        return 0
    with open(path, newline="", encoding="utf-8") as fh:
        return max(0, sum(1 for _ in csv.reader(fh)) - 1)


def last_success_rate(folder: Path, window: int = 100) -> float | None:
    """Success rate over the last `window` logged episodes (None before the first)."""
    path = Path(folder) / "episodes.csv"
    if not path.is_file():
        return None
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))[-window:]
    return sum(r["success"] in ("1", "True", "true") for r in rows) / len(rows) if rows else None


def task_progress(task: Task) -> int:
    """Units done: logged episodes of a run, successful demonstrations (capped per target) of a demos node."""
    if task.kind == "train":
        return episodes_done(task.folder)

    counts = successful_counts(task.folder)
    return sum(min(counts.get(t, 0), task.payload["episodes"]) for t in task.payload["targets"])


def task_state(task: Task) -> str:
    """done (nothing to do), partial (a checkpoint to resume from) or new (start from scratch)."""
    if task.kind == "demos":
        done = task_progress(task)
        return DONE if done >= task.total else PARTIAL if done else NEW

    folder = RunFolder(task.folder)
    if folder.model.is_file() and episodes_done(task.folder) >= task.total:
        return DONE
    return PARTIAL if folder.checkpoint.is_file() else NEW


def check_existing(task: Task) -> None:
    """A task folder that holds a run of another configuration is an error, never silently reused."""
    if task.kind != "train" or not (task.folder / "config.yaml").is_file():
        return

    saved = load_run_config(RunFolder(task.folder)).to_dict()
    want = task.payload["config"]
    keys = ("model", "preset", "stage", "phantom", "seed", "reset_head", "reset_noise", "fill")
    differ = [k for k in keys if saved.get(k) != want.get(k)]
    differ += [k for k in ("init", "demos") if bool(saved.get(k)) != bool(want.get(k))]  # paths move with OUT
    if differ:
        k = differ[0]
        raise GwtoolError(f"run folder holds another run ({k}: {saved.get(k)!r}, the spec wants {want.get(k)!r}); "
                          "remove it or choose another --out", task.folder)
