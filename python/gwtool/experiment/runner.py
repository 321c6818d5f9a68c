"""Run an experiment graph: start every task whose inputs exist, skip finished ones, resume the rest.

Scheduling is the executor's (a process pool's slots, Ray's resources); the runner only keeps the
graph's order: a task is submitted once all its parents are done. Progress is read from the task
folders (episodes.csv rows, demonstration files), which is the same on one machine and on a
cluster with a shared path. Ctrl-C: the running trainers save a checkpoint and return, nothing new
starts, the runner exits with code 130 (`gwtool experiment run` again continues); a second Ctrl-C
aborts at once (the last checkpoints stay intact). A task whose worker died is restarted from its
checkpoint up to `retries` times.
"""

from __future__ import annotations

import signal
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import yaml
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from gwtool.agent import resolve_device
from gwtool.errors import GwtoolError
from gwtool.experiment.executors import LocalExecutor, LostWorker, RayExecutor, core_shares, usable_cpus
from gwtool.experiment.graph import DONE, Plan, build_plan, check_existing, last_success_rate, task_progress, task_state
from gwtool.experiment.spec import ExperimentSpec, load_spec
from gwtool.experiment.tasks import task_message
from gwtool.fileio import atomic_write_text

MANIFEST = "experiment.yaml"


@dataclass
class ExperimentResult:
    """States after a call: done / failed (with the error) / interrupted / blocked (a parent failed) / skipped."""

    out: Path
    states: dict[str, str]
    errors: dict[str, str] = field(default_factory=dict)
    interrupted: bool = False
    wall_s: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.interrupted and all(s == DONE for s in self.states.values())

    def summary(self) -> str:
        counts: dict[str, int] = {}
        for s in self.states.values():
            counts[s] = counts.get(s, 0) + 1
        parts = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
        state = "interrupted (run again to continue)" if self.interrupted else "finished" if self.ok else "incomplete"
        return f"{state}: {parts} in {self.wall_s / 60:.1f} min -> {self.out}"


def write_manifest(plan: Plan) -> Path:
    """OUT/experiment.yaml: the spec as run, each task's folder and where the demonstrations came from."""
    data = {
        "format": "gwtool-experiment", "format_version": 1,
        "spec": plan.spec.model_dump(mode="json", by_alias=True),
        "tasks": {t.id: {"node": t.node, "kind": t.kind, "seed": t.seed, "folder": t.folder.name,
                         "parents": plan.parents(t.id)} for t in plan.tasks.values()},
        "demonstrations": {n: s for n, s in plan.demo_sources.items() if s},
    }
    path = plan.out / MANIFEST
    plan.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, yaml.dump(data, Dumper=_PlainDumper, sort_keys=False))
    return path


class _PlainDumper(yaml.SafeDumper):
    """No anchors/aliases in the manifest (gwtool.yamlio refuses them when reading it back)."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def resolve_local_device(device: str) -> str:
    """auto -> cuda where torch sees one, else cpu; cuda without one: GwtoolError before anything starts."""
    return resolve_device(device).type


def make_executor(kind: str, workers: int | None, address: str | None, device: str, cpus_per_task: int = 1):
    if kind == "local":
        return LocalExecutor(workers, device=resolve_local_device(device))
    if kind == "ray":
        return RayExecutor(address, cpus_per_task=cpus_per_task, device=device,
                           num_cpus=workers * cpus_per_task if workers and not address else None)
    raise GwtoolError(f"unknown executor {kind!r}; choose local or ray")


class _Display:
    """A rich progress table of the graph (one bar per task); plain lines on state changes when disabled."""

    def __init__(self, plan: Plan, enabled: bool, echo: Callable[[str], None]) -> None:
        self.plan, self.enabled, self.echo = plan, enabled, echo
        self._progress = None
        self._bars: dict[str, Any] = {}

    def __enter__(self) -> "_Display":
        if self.enabled:
            self._progress = Progress(TextColumn("{task.description:<14}"), TextColumn("{task.fields[state]:<11}"),
                                      BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[info]}"),
                                      TimeElapsedColumn())
            self._progress.__enter__()
            for tid in self.plan.order():
                t = self.plan.tasks[tid]
                self._bars[tid] = self._progress.add_task(tid, total=t.total, completed=0, state="", info="")
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._progress is not None:
            self._progress.__exit__(*exc)

    def update(self, tid: str, state: str, done: int, info: str = "") -> None:
        if self._progress is not None:
            self._progress.update(self._bars[tid], completed=done, state=state, info=info)

    def note(self, text: str) -> None:
        if self._progress is not None:
            self._progress.console.print(text)
        else:
            self.echo(text)


def run_experiment(spec: str | Path | ExperimentSpec, out: str | Path, executor: str = "local",
                   workers: int | None = None, address: str | None = None, device: str = "auto",
                   demos: str | Path | None = None, overrides: dict[str, Any] | None = None, progress: bool = True,
                   poll_s: float = 2.0, retries: int = 2, cpus_per_task: int = 1,
                   echo: Callable[[str], None] = print) -> ExperimentResult:
    """Run (or continue) the experiment `spec` in folder `out`; returns the state of every task."""
    t0 = time.perf_counter()
    if isinstance(spec, ExperimentSpec):
        spec_obj, base = spec, None
    else:
        spec_obj, base = load_spec(spec, overrides)
    if executor == "local":
        device = resolve_local_device(device)  # a clear error for cuda without one, before anything is written
    threads = 1
    if executor == "local":
        cpus = usable_cpus()
        threads = len(core_shares(cpus, max(1, workers or len(cpus)))[0])
    plan = build_plan(spec_obj, out, base=base, demos=demos, threads=threads)
    states = {tid: task_state(t) for tid, t in plan.tasks.items()}
    for tid, t in plan.tasks.items():
        if states[tid] != DONE:
            check_existing(t)
    write_manifest(plan)
    result = ExperimentResult(plan.out, dict(states))
    pending = [tid for tid in plan.order() if states[tid] != DONE]
    if not pending:
        result.states = {tid: DONE for tid in states}
        result.wall_s = time.perf_counter() - t0
        return result
    ex = make_executor(executor, workers, address, device, cpus_per_task)
    echo(f"experiment {spec_obj.name}: {len(plan.tasks)} tasks ({len(plan.tasks) - len(pending)} done), "
         f"{ex.describe()}")
    for node, source in plan.demo_sources.items():
        if source:
            echo(f"  {node} demonstrations: {source}")
    running: set[str] = set()
    attempts: dict[str, int] = {}
    stopping = 0

    def on_sigint(signum: int, frame: Any) -> None:
        nonlocal stopping
        stopping += 1
        ex.interrupt()
        if stopping > 1:
            raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGINT, on_sigint)
    except ValueError:  # not the main thread
        previous = None
    try:
        with _Display(plan, progress, echo) as display:
            for tid in plan.order():
                display.update(tid, "done" if states[tid] == DONE else "waiting", task_progress(plan.tasks[tid]))
            while pending or running:
                if not stopping:
                    for tid in list(pending):
                        if len(running) >= ex.slots:
                            break
                        parents = plan.parents(tid)
                        if any(result.states.get(p) in ("failed", "blocked") for p in parents):
                            pending.remove(tid)
                            result.states[tid] = "blocked"
                            display.update(tid, "blocked", 0)
                            continue
                        if all(result.states[p] == DONE for p in parents):
                            pending.remove(tid)
                            running.add(tid)
                            attempts[tid] = attempts.get(tid, 0) + 1
                            ex.submit(task_message(plan.tasks[tid]))
                            result.states[tid] = "running"
                elif not running:
                    break
                for tid, res in ex.wait(poll_s):
                    running.discard(tid)
                    _finish(plan, result, display, tid, res, stopping, attempts, retries, pending)
                for tid in running:
                    t = plan.tasks[tid]
                    rate = last_success_rate(t.folder) if t.kind == "train" else None
                    display.update(tid, "running", task_progress(t), f"success {rate:.0%}" if rate is not None else "")
                if not running and pending and not stopping and not any(
                        all(result.states[p] == DONE for p in plan.parents(tid)) for tid in pending):
                    for tid in pending:  # nothing can start: every remaining task waits on a failure
                        result.states[tid] = "blocked"
                    pending.clear()
    except KeyboardInterrupt:
        result.interrupted = True
        for tid in running:
            result.states[tid] = "interrupted"
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
        ex.shutdown()
    if stopping:
        result.interrupted = True
        for tid in pending:
            result.states[tid] = task_state(plan.tasks[tid]) if result.states[tid] != "blocked" else "blocked"
    result.wall_s = time.perf_counter() - t0
    return result


def _finish(plan: Plan, result: ExperimentResult, display: _Display, tid: str, res: Any, stopping: int,
            attempts: dict[str, int], retries: int, pending: list[str]) -> None:
    task = plan.tasks[tid]
    done = task_progress(task)
    if isinstance(res, dict):
        if res.get("interrupted"):
            result.states[tid] = "interrupted"
            display.update(tid, "interrupted", done)
        else:
            result.states[tid] = task_state(task)
            display.update(tid, result.states[tid], done)
            display.note(f"{tid}: {res.get('summary', '')}")
        return
    if isinstance(res, LostWorker) and not stopping and attempts[tid] <= retries:
        display.note(f"{tid}: {res}; restarting from its last checkpoint")
        result.states[tid] = "waiting"
        pending.insert(0, tid)
        display.update(tid, "restarting", done)
        return
    if isinstance(res, KeyboardInterrupt) or stopping:
        result.states[tid] = "interrupted"
        display.update(tid, "interrupted", done)
        return
    message = str(res) if isinstance(res, GwtoolError) else f"{type(res).__name__}: {res}"
    result.states[tid] = "failed"
    result.errors[tid] = message
    display.update(tid, "failed", done, message[:60])
    display.note(f"{tid} failed: {message}")
