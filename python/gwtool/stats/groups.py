"""Seeds of one experiment: runs whose config names the same `model` (the paper repeated each three times)."""

from __future__ import annotations

from gwtool.runs import Run


def group_runs(runs: list[Run]) -> dict[str, list[Run]]:
    """Runs of one model (same config `model`), in input order: the seeds of one experiment."""
    groups: dict[str, list[Run]] = {}
    for r in runs:
        groups.setdefault(r.model, []).append(r)
    return groups
