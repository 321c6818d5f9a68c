"""The calibration loss: count-weighted total-variation distance between target and simulated tables.

A row is one distribution over bins: visible displacement per (zone, command) (per zone when the target
has zones, else the pooled "all" rows) and commands-before-move per command. For a row with target
counts t (n = sum t > 0) and simulated counts s, TV = 1/2 sum_b |t_b / n - s_b / sum s| (1 when the
simulation has no command in the row: it never got there). The loss is sum_rows w n TV / sum_rows w n
with w = 1 for displacement rows and `waits_weight` for commands-before-move rows, plus
`steps_weight` x |mean simulated - mean target steps to the episode's end| / mean target.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gwtool.stats.motion import ALL_ZONES, COMMANDS, DISPLACEMENT_BINS, WAIT_BINS, MotionStats


@dataclass(frozen=True)
class Row:
    """One compared row: which table and cell, the target and simulated counts, and its TV distance."""

    table: str  # "displacement" | "commands_before_move"
    zone: str
    command: str
    bins: tuple[str, ...]
    target: np.ndarray
    sim: np.ndarray
    weight: float

    @property
    def tv(self) -> float:
        return tv_distance(self.target, self.sim)


def tv_distance(target: np.ndarray, sim: np.ndarray) -> float:
    """1/2 sum |p - q| of two count vectors; 1 when the simulated row is empty (0 when the target's is)."""
    t, s = np.asarray(target, float), np.asarray(sim, float)
    if t.sum() <= 0:
        return 0.0
    if s.sum() <= 0:
        return 1.0
    return float(0.5 * np.abs(t / t.sum() - s / s.sum()).sum())


def compare_rows(target: MotionStats, sim: MotionStats, waits_weight: float = 1.0) -> list[Row]:
    """The rows the loss compares, with counts of both (target rows with no count included, weight 0)."""
    zones = [z for z in target.displacement if z != ALL_ZONES] or [ALL_ZONES]
    empty_d = np.zeros(len(DISPLACEMENT_BINS), np.int64)
    rows = []
    for z in zones:
        for c in COMMANDS:
            t = target.displacement.get(z, {}).get(c, empty_d)
            s = sim.displacement.get(z, {}).get(c, empty_d)
            rows.append(Row("displacement", z, c, DISPLACEMENT_BINS, t, s, 1.0))
    if waits_weight > 0:
        empty_w = np.zeros(len(WAIT_BINS), np.int64)
        for c in COMMANDS:
            rows.append(Row("commands_before_move", ALL_ZONES, c, WAIT_BINS, target.waits.get(c, empty_w),
                            sim.waits.get(c, empty_w), float(waits_weight)))
    return rows


def weighted_tv(rows: list[Row]) -> float:
    """sum w n TV / sum w n over the rows (n: the target's count in the row)."""
    w = np.array([r.weight * float(np.sum(r.target)) for r in rows])
    if w.sum() <= 0:
        return 0.0
    return float(np.dot(w, [r.tv for r in rows]) / w.sum())


def steps_error(target_steps: list[int], sim_steps: list[int]) -> float:
    """|mean sim - mean target| / mean target of the steps to the episodes' ends (0 without any)."""
    if not target_steps:
        return 0.0
    mt = float(np.mean(target_steps))
    return abs(float(np.mean(sim_steps)) - mt) / max(mt, 1.0)
