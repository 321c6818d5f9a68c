"""Where tasks run: a local process pool (default) or a Ray cluster; the runner sees one small interface.

Local: `concurrent.futures.ProcessPoolExecutor` (spawned workers) with `workers` slots; the usable
cores are split into one share per slot and each task pins its worker to its slot's share
(`os.sched_setaffinity`, torch threads). Workers live in their own process group with SIGINT
ignored while idle, so a Ctrl-C reaches each running task exactly once, forwarded by the runner.
A worker that dies (killed, out of memory) breaks the pool: the runner gets `LostWorker` for the
tasks that were running and restarts them, from their checkpoints, on a fresh pool.

Ray: each task is a Ray task with `num_cpus` (and `num_gpus` for CUDA); Ray's scheduler places them
on the cluster and retries a task whose worker died. Run folders must be on a path every node sees.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor
from concurrent.futures import wait as wait_futures
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from gwtool.errors import GwtoolError
from gwtool.experiment.tasks import run_task


class LostWorker(Exception):
    """The process running a task died before it returned."""


def usable_cpus() -> list[int]:
    """The cores this process may run on."""
    if hasattr(os, "sched_getaffinity"):
        return sorted(os.sched_getaffinity(0))
    return list(range(os.cpu_count() or 1))


def core_shares(cpus: list[int], slots: int) -> list[list[int]]:
    """Split cores into `slots` disjoint, contiguous shares (more slots than cores: one core each, reused)."""
    if slots <= len(cpus):
        base, extra = divmod(len(cpus), slots)
        shares, i = [], 0
        for k in range(slots):
            n = base + (1 if k < extra else 0)
            shares.append(cpus[i:i + n])
            i += n
        return shares
    return [[cpus[k % len(cpus)]] for k in range(slots)]


def _init_local_worker() -> None:
    os.setpgrp()  # out of the terminal's process group: the runner forwards Ctrl-C once
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # idle workers survive it; train() handles it while running


class LocalExecutor:
    """A process pool with one core share per slot."""

    kind = "local"

    def __init__(self, workers: int | None = None, device: str = "cpu") -> None:
        cpus = usable_cpus()
        self.slots = max(1, workers or len(cpus))
        self.shares = core_shares(cpus, self.slots)
        self.device = device
        self._free = list(range(self.slots))
        self._running: dict[Future, tuple[str, int]] = {}
        self._pool = self._new_pool()

    def _new_pool(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(self.slots, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_init_local_worker)

    def describe(self) -> str:
        return f"local pool: {self.slots} worker(s), cores {self.shares}, device {self.device}"

    def submit(self, message: dict[str, Any]) -> Future:
        slot = self._free.pop(0)
        share = self.shares[slot]
        fut = self._pool.submit(run_task, message, share, len(share), self.device)
        self._running[fut] = (message["id"], slot)
        return fut

    def wait(self, timeout: float) -> list[tuple[str, dict[str, Any] | BaseException]]:
        """Tasks that ended within `timeout` s: (id, result dict or the exception it raised)."""
        if not self._running:
            return []
        done, _ = wait_futures(list(self._running), timeout=timeout, return_when=FIRST_COMPLETED)
        out = []
        for fut in done:
            tid, slot = self._running.pop(fut)
            self._free.append(slot)
            try:
                out.append((tid, fut.result()))
            except BrokenProcessPool:
                out.append((tid, LostWorker(f"the worker process running {tid} died")))
            except BaseException as exc:  # noqa: BLE001 - reported per task by the runner
                out.append((tid, exc))
        if any(isinstance(r, LostWorker) for _, r in out):
            out += self._restart_pool()
        return out

    def _restart_pool(self) -> list[tuple[str, BaseException]]:
        """A dead worker breaks the whole pool (its other workers are stopped too): every task still on it
        is lost, from its last checkpoint on; a fresh pool takes the resubmitted tasks."""
        lost = []
        for fut, (tid, slot) in list(self._running.items()):
            self._running.pop(fut)
            self._free.append(slot)
            lost.append((tid, LostWorker(f"{tid} stopped with the broken worker pool")))
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = self._new_pool()
        return lost

    @property
    def busy(self) -> int:
        return len(self._running)

    def interrupt(self) -> None:
        """Forward one SIGINT to every worker (the running trainers save a checkpoint and return)."""
        for child in multiprocessing.active_children():
            try:
                os.kill(child.pid, signal.SIGINT)
            except (ProcessLookupError, PermissionError):
                pass

    def shutdown(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class RayExecutor:
    """Tasks as Ray remote functions; Ray schedules them by their CPU (and GPU) requests."""

    kind = "ray"

    def __init__(self, address: str | None = None, cpus_per_task: int = 1, device: str = "cpu",
                 num_cpus: int | None = None, max_retries: int = 2) -> None:
        try:
            import ray
        except ImportError:
            raise GwtoolError("--executor ray needs Ray: pip install 'gwtool[ray]' (or pip install ray)") from None
        self.ray = ray
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
            if address:
                kwargs["address"] = address
            else:
                kwargs["num_cpus"] = num_cpus or len(usable_cpus())
                kwargs["object_store_memory"] = 128 * 1024**2
            try:
                ray.init(**kwargs)
            except ConnectionError as exc:
                raise GwtoolError(f"cannot connect to the Ray cluster at {address!r}: {exc}") from None
        resources = ray.cluster_resources()
        if device == "auto":
            device = "cuda" if resources.get("GPU", 0) >= 1 else "cpu"
        if device == "cuda" and resources.get("GPU", 0) < 1:
            raise GwtoolError("--device cuda: the Ray cluster has no GPU")
        self.device = device
        self.cpus_per_task = cpus_per_task
        self.slots = max(1, int(resources.get("CPU", 1) // cpus_per_task))
        self._remote = ray.remote(run_task).options(
            num_cpus=cpus_per_task, num_gpus=1 if device == "cuda" else 0, max_retries=max_retries)
        self._running: dict[Any, str] = {}

    def describe(self) -> str:
        res = self.ray.cluster_resources()
        return (f"ray: {int(res.get('CPU', 0))} CPUs, {int(res.get('GPU', 0))} GPUs, {self.cpus_per_task} CPU(s) "
                f"per task, device {self.device}")

    def submit(self, message: dict[str, Any]) -> Any:
        ref = self._remote.remote(message, None, self.cpus_per_task, self.device)
        self._running[ref] = message["id"]
        return ref

    def wait(self, timeout: float) -> list[tuple[str, dict[str, Any] | BaseException]]:
        if not self._running:
            return []
        ray = self.ray
        done, _ = ray.wait(list(self._running), num_returns=1, timeout=timeout)
        out = []
        for ref in done:
            tid = self._running.pop(ref)
            try:
                out.append((tid, ray.get(ref)))
            except ray.exceptions.TaskCancelledError:
                out.append((tid, KeyboardInterrupt(f"{tid} cancelled")))
            except (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError) as exc:
                out.append((tid, LostWorker(f"{tid}: {type(exc).__name__}")))
            except ray.exceptions.RayTaskError as exc:
                cause = exc.as_instanceof_cause()
                out.append((tid, cause if isinstance(cause, BaseException) else exc))
        return out

    @property
    def busy(self) -> int:
        return len(self._running)

    def interrupt(self) -> None:
        """Ray delivers KeyboardInterrupt (SIGINT handling) to each running task: the trainers save and return."""
        for ref in list(self._running):
            self.ray.cancel(ref, force=False)

    def shutdown(self) -> None:
        if self.ray.is_initialized():
            self.ray.shutdown()
