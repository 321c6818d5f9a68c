"""What a worker does with one task: pin itself to its cores, then train (new or resumed) or script demos.

`run_task` takes and returns plain dicts so that any executor (a local process pool, Ray) can ship
it. Training goes through the public `gwtool.train.loop.train`; a run with a checkpoint is resumed,
so a task restarted after a lost worker or a Ctrl-C loses at most the episodes since its last
checkpoint (Ctrl-C itself saves one: SIGINT reaches the trainer, which stores the step in progress).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from typing import Any, Iterator

import torch

from gwtool.demo.script import script_demos
from gwtool.runs import RunFolder
from gwtool.train.config import validate_config
from gwtool.train.loop import train


def pin_worker(cpus: list[int] | None, threads: int) -> None:
    """Restrict this process to `cpus` (where the OS allows) and torch to `threads` intra-op threads."""
    if cpus and hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, set(cpus))
        except OSError:
            pass  # a container may forbid it; the thread count still bounds the share
    os.environ["OMP_NUM_THREADS"] = str(threads)

    torch.set_num_threads(threads)


@contextlib.contextmanager
def _interruptible() -> Iterator[None]:
    """SIGINT raises KeyboardInterrupt inside the block (idle local workers ignore it; see executors)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def run_task(task: dict[str, Any], cpus: list[int] | None = None, threads: int = 1, device: str = "cpu") -> dict[str, Any]:
    """Run one task to its end (or to a Ctrl-C); returns {id, state, interrupted, done, wall_s, ...}."""
    pin_worker(cpus, threads)
    t0 = time.perf_counter()
    if task["kind"] == "demos":
        p = task["payload"]
        with _interruptible():
            result = script_demos(task["folder"], phantom=p["phantom"], targets=p["targets"],
                                  episodes=p["episodes"], seed=p["seed"], top_up=True)
        return {"id": task["id"], "interrupted": False, "done": sum(result.totals.get(t, 0) for t in p["targets"]),
                "wall_s": time.perf_counter() - t0, "summary": result.summary()}

    folder = RunFolder(task["folder"])
    cfg = validate_config(task["payload"]["config"], f"task {task['id']}")
    if folder.checkpoint.is_file():
        result = train(None, folder.path, resume=True, episodes=cfg.episodes, progress=False, device=device)
    else:
        # new, or stopped before its first checkpoint (at the end of the fill): start from scratch
        result = train(cfg.model_copy(update={"threads": threads}), folder.path, progress=False, device=device)
    return {"id": task["id"], "interrupted": bool(result.interrupted), "done": result.counters.episode,
            "wall_s": time.perf_counter() - t0, "success_rate": result.success_rate, "summary": result.summary()}


def task_message(task: Any) -> dict[str, Any]:
    """The picklable form of a graph Task that `run_task` receives."""
    return {"id": task.id, "node": task.node, "kind": task.kind, "seed": task.seed, "folder": str(task.folder),
            "payload": task.payload}
