"""What this machine has: the CPU cores this process may run on and its physical memory.

Sizes read from files (threads, replay capacity, network width) are bounded by these, so a shared
config or checkpoint cannot make gwtool crash the interpreter or allocate without bound.
"""

from __future__ import annotations

import os


def cpu_cores() -> int:
    """Cores this process may use (its CPU affinity where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def memory_bytes() -> int:
    """Physical memory of the machine."""
    return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


def format_bytes(n: float) -> str:
    """1536 -> '1.5 KiB', 6.4e14 -> '582 TiB'."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"):
        if abs(n) < 1024 or unit == "EiB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.3g} EiB"
