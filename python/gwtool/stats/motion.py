"""Tip motion per command (paper Figure 6c/d): visible displacement bins and commands before moving.

Visible displacement: a tracker reports a new tip position only when the tip has moved more than
`deadband` pixels from the last reported position (deadband 0 reports every change), so small
moves accumulate until they become visible. The displacement of command t is the distance
between the reported positions before and after it, rounded to whole pixels and binned into
0, 1-2, 3-5, 6-10 and >10 px, per command type (F/B/R) and per zone (the tip's zone before the
command, from the trajectory's `zone` array or else located on the run's phantom; "all" pools the
zones, and positions without a zone count only there). Commands before moving (Figure 6d): every time the reported tip moves,
the number of commands issued since its previous move (or the episode start), this one included,
binned 1, 2, 3, 4, 5, 6-10, >10 and attributed to the type of the command that moved it;
commands still waiting at an episode's end are counted as `censored`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from rich.progress import track

from gwtool.errors import GwtoolError
from gwtool.runs import Run, Trajectory, list_trajectories, load_trajectory, run_phantom
from gwtool.stats.groups import group_runs

DISPLACEMENT_BINS = ("0", "1-2", "3-5", "6-10", ">10")
_DISPLACEMENT_EDGES = np.array([0.5, 2.5, 5.5, 10.5])  # on the rounded pixel distance
WAIT_BINS = ("1", "2", "3", "4", "5", "6-10", ">10")
_WAIT_EDGES = np.array([1.5, 2.5, 3.5, 4.5, 5.5, 10.5])
ALL_ZONES = "all"
COMMANDS = ("F", "B", "R")  # action index -> command letter (paper Figure 6c)


def check_deadband(deadband: float) -> None:
    """A tracker deadband is a finite number of pixels >= 0."""
    if not (deadband >= 0 and math.isfinite(deadband)):  # NaN fails both
        raise GwtoolError(f"deadband must be >= 0 px and finite, got {deadband}")


def visible_displacements(tip_px: np.ndarray, deadband: float = 0.0) -> np.ndarray:
    """Per-command displacement (pixels) of the tip as reported by a tracker with a deadband."""
    check_deadband(deadband)
    tip = np.asarray(tip_px, dtype=float)
    steps = np.linalg.norm(np.diff(tip, axis=0), axis=1)
    if deadband == 0:
        return steps
    out = np.zeros(len(tip) - 1)
    shown = tip[0]
    for t in range(1, len(tip)):  # sequential by nature: each report depends on the previous one
        d = float(np.hypot(*(tip[t] - shown)))
        if d > deadband:
            out[t - 1], shown = d, tip[t]
    return out


def displacement_bin(d_px: np.ndarray) -> np.ndarray:
    """Bin index into DISPLACEMENT_BINS of each displacement, after rounding half up to whole pixels."""
    return np.searchsorted(_DISPLACEMENT_EDGES, np.floor(np.asarray(d_px, dtype=float) + 0.5), side="right")


def commands_before_move(displacement: np.ndarray, actions: np.ndarray) -> tuple[list[tuple[int, int]], int]:
    """(action of the moving command, commands since the previous move) for every move, and the
    number of commands at the end of the episode that never produced a move (censored)."""
    moved = np.flatnonzero(np.floor(np.asarray(displacement) + 0.5) > 0)
    waits, last = [], -1
    for t in moved:
        waits.append((int(actions[t]), int(t - last)))
        last = t
    return waits, int(len(actions) - 1 - last)


@dataclass
class MotionStats:
    """Counts for one model: displacement[zone][command] -> counts per bin; waits[command] -> counts."""

    deadband: float
    displacement: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    waits: dict[str, np.ndarray] = field(default_factory=dict)
    censored: int = 0
    episodes: int = 0

    def add(self, traj: Trajectory, zone_of: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        """Count one trajectory; `zone_of` maps tip positions to zones when the file has no `zone`."""
        disp = visible_displacements(traj.tip_px, self.deadband)
        bins = displacement_bin(disp)
        zones = traj.zone if traj.zone is not None else (zone_of(traj.tip_px) if zone_of is not None else None)
        zones = zones[: len(disp)] if zones is not None else None
        for zone in [ALL_ZONES] + (sorted(set(zones.tolist()) - {""}) if zones is not None else []):
            sel = np.ones(len(disp), bool) if zone == ALL_ZONES else zones == zone
            table = self.displacement.setdefault(zone, {c: np.zeros(len(DISPLACEMENT_BINS), np.int64)
                                                        for c in COMMANDS})
            for a, c in enumerate(COMMANDS):
                table[c] += np.bincount(bins[sel & (traj.actions == a)], minlength=len(DISPLACEMENT_BINS))
        waits, censored = commands_before_move(disp, traj.actions)
        for c in COMMANDS:
            self.waits.setdefault(c, np.zeros(len(WAIT_BINS), np.int64))
        for a, k in waits:
            self.waits[COMMANDS[a]][np.searchsorted(_WAIT_EDGES, k, side="right")] += 1
        self.censored += censored
        self.episodes += 1

    def rows(self, model: str) -> list[dict]:
        """Flat rows (model, zone, command, n, count and fraction per bin) for tables and CSV."""
        out = []
        for zone, table in self.displacement.items():
            for c, counts in table.items():
                n = int(counts.sum())
                row = {"model": model, "zone": zone, "command": c, "n": n}
                row.update({f"n_{b}": int(v) for b, v in zip(DISPLACEMENT_BINS, counts)})
                row.update({f"p_{b}": (float(v) / n if n else float("nan")) for b, v in zip(DISPLACEMENT_BINS, counts)})
                out.append(row)
        return out

    def wait_rows(self, model: str) -> list[dict]:
        """Rows (model, command, moves, count per commands-before-move bin)."""
        out = []
        for c, counts in self.waits.items():
            row = {"model": model, "command": c, "moves": int(counts.sum())}
            row.update({f"n_{b}": int(v) for b, v in zip(WAIT_BINS, counts)})
            out.append(row)
        return out


def motion_stats(trajectories: list[Trajectory], deadband: float = 0.0) -> MotionStats:
    """Figure 6c/d counts pooled over the given trajectories."""
    check_deadband(deadband)
    stats = MotionStats(deadband=float(deadband))
    for traj in trajectories:
        stats.add(traj)
    return stats


def motion_by_model(runs: list[Run], deadband: float = 0.0, progress: bool = True) -> dict[str, MotionStats]:
    """Figure 6c/d counts per model, pooling the trajectory files of its runs (seeds)."""
    check_deadband(deadband)
    out: dict[str, MotionStats] = {}
    for model, members in group_runs(runs).items():
        jobs = []
        for run in members:
            files = list_trajectories(run.trajectories_dir)
            if not files:
                raise GwtoolError("no trajectories/episode_NNNNN.npz files", run.trajectories_dir)
            phantom, _ = run_phantom(run)
            zone_of = phantom.zone_of if phantom is not None else None
            jobs += [(f, zone_of) for f in files]
        stats = out[model] = MotionStats(deadband=float(deadband))
        for f, zone_of in track(jobs, description=f"{model}: trajectories", disable=not progress):
            stats.add(load_trajectory(f), zone_of)
    return out
