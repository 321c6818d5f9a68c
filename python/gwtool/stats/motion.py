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
commands still waiting at an episode's end are counted as `censored`. Four-forward runs: every
window of four consecutive forward commands (overlapping within longer runs); `ffff_still` counts
those during which the tracker reported no move (the paper's Figure 3: "FFFF ... does not advance").

A camera resolution other than the phantom's (`camera_mm_per_px`, e.g. the paper's robot camera)
rescales the phantom-pixel trajectories into camera pixels before the tracker sees them, so the
deadband is in camera pixels.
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


def check_camera(camera_mm_per_px: float | None) -> None:
    """A camera resolution is None (the phantom's pixels) or a positive finite mm per pixel."""
    if camera_mm_per_px is not None and not (camera_mm_per_px > 0 and math.isfinite(camera_mm_per_px)):
        raise GwtoolError(f"camera mm per px must be > 0 and finite, got {camera_mm_per_px}")


def still_four_forward(displacement: np.ndarray, actions: np.ndarray) -> tuple[int, int]:
    """(windows of four consecutive forward commands, those with no visible move in any of them)."""
    fwd = np.asarray(actions) == 0
    moved = np.floor(np.asarray(displacement, dtype=float) + 0.5) > 0
    if len(fwd) < 4:
        return 0, 0
    win = np.lib.stride_tricks.sliding_window_view
    all_f = win(fwd, 4).all(axis=1)
    none_moved = ~win(moved, 4).any(axis=1)
    return int(all_f.sum()), int((all_f & none_moved).sum())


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
    """Counts for one model: displacement[zone][command] -> counts per bin; waits[command] -> counts;
    mm_per_px the scale of the counted (tracker) pixels (None: unknown); steps the commands counted."""

    deadband: float
    mm_per_px: float | None = None
    displacement: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    waits: dict[str, np.ndarray] = field(default_factory=dict)
    censored: int = 0
    episodes: int = 0
    ffff_runs: int = 0
    ffff_still: int = 0
    steps: int = 0

    @property
    def steps_per_episode(self) -> float | None:
        return self.steps / self.episodes if self.episodes else None

    def add(self, traj: Trajectory, zone_of: Callable[[np.ndarray], np.ndarray] | None = None,
            px_scale: float = 1.0) -> None:
        """Count one trajectory; `zone_of` maps tip positions (phantom px) to zones when the file has no
        `zone`; `px_scale` converts phantom px to the tracker's camera px."""
        disp = visible_displacements(traj.tip_px * px_scale, self.deadband)
        runs, still = still_four_forward(disp, traj.actions)
        self.ffff_runs += runs
        self.ffff_still += still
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
        self.steps += len(disp)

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


    def summary(self) -> dict[str, float]:
        """The issue-12 figures: shares of visible F and R commands, of R jumps (> 10 px) and of still
        four-forward runs (NaN where nothing was counted)."""
        t = self.displacement.get(ALL_ZONES, {})

        def share(c: str, bins: slice) -> float:
            counts = t.get(c)
            n = int(counts.sum()) if counts is not None else 0
            return float(counts[bins].sum()) / n if n else float("nan")

        return {"p_visible_F": share("F", slice(1, None)), "p_visible_R": share("R", slice(1, None)),
                "p_jump_R": share("R", slice(4, None)),
                "ffff_still": self.ffff_still / self.ffff_runs if self.ffff_runs else float("nan")}


def motion_stats(trajectories: list[Trajectory], deadband: float = 0.0, px_scale: float = 1.0) -> MotionStats:
    """Figure 6c/d counts pooled over the given trajectories (positions scaled by px_scale first)."""
    check_deadband(deadband)
    stats = MotionStats(deadband=float(deadband))
    for traj in trajectories:
        stats.add(traj, px_scale=px_scale)
    return stats


def motion_by_model(runs: list[Run], deadband: float = 0.0, progress: bool = True,
                    camera_mm_per_px: float | None = None) -> dict[str, MotionStats]:
    """Figure 6c/d counts per model, pooling the trajectory files of its runs (seeds); with
    camera_mm_per_px the tracker sees the tip through a camera of that resolution."""
    check_deadband(deadband)
    check_camera(camera_mm_per_px)
    out: dict[str, MotionStats] = {}
    for model, members in group_runs(runs).items():
        jobs, scales = [], set()
        for run in members:
            files = list_trajectories(run.trajectories_dir)
            if not files:
                raise GwtoolError("no trajectories/episode_NNNNN.npz files", run.trajectories_dir)
            phantom, _ = run_phantom(run)
            zone_of = phantom.zone_of if phantom is not None else None
            scale = 1.0
            if camera_mm_per_px is not None:
                if phantom is None:
                    raise GwtoolError("--camera-mm-per-px needs the run's phantom (its mm per px)", run.path)
                scale = float(phantom.mm_per_px) / camera_mm_per_px
            scales.add(camera_mm_per_px if camera_mm_per_px is not None
                       else float(phantom.mm_per_px) if phantom is not None else None)
            jobs += [(f, zone_of, scale) for f in files]
        mm_per_px = scales.pop() if len(scales) == 1 else None  # tracker pixels of one scale, else unknown
        stats = out[model] = MotionStats(deadband=float(deadband), mm_per_px=mm_per_px)
        for f, zone_of, scale in track(jobs, description=f"{model}: trajectories", disable=not progress):
            stats.add(load_trajectory(f), zone_of, scale)
    return out
