"""What the calibration fits to: the command-to-motion statistics of a real robot (docs/calibration.md).

Two inputs, one result (a `Target`):
- a robot log (gwtool.robot.log: LOG.csv + LOG.json): its episodes are counted with the same tracker
  emulation as `gwtool stats motion` (gwtool.stats.motion.MotionStats, the sidecar's deadband and scale),
  and their commands become the script the simulator replays;
- a motion-statistics JSON (gwtool.stats.motion_file, what `gwtool stats motion --json` prints): the
  counts as they are; the simulator then runs commands drawn from the file's command mix.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gwtool.env.config import EnvConfig
from gwtool.errors import GwtoolError
from gwtool.robot.log import read_log
from gwtool.runs import Trajectory
from gwtool.stats.motion import ALL_ZONES, COMMANDS, MotionStats, WAIT_BINS
from gwtool.stats.motion_file import read_motion_file


@dataclass(frozen=True)
class LoggedEpisode:
    """One logged episode: its commands (T,) 0/1/2 and the tip (T+1, 2) in the log's px."""

    actions: np.ndarray
    tip_px: np.ndarray


@dataclass(frozen=True)
class Target:
    """The statistics to match, their pixel scale and tracker deadband, and the robot's command sizes.

    `episodes` holds the logged commands and tips for a robot log (replayed by the script), None for a
    motion-statistics file. `zoned`: the counts are per zone (else only the pooled "all" rows).
    """

    stats: MotionStats
    path: Path
    kind: str  # "robot-log" | "motion-file"
    mm_per_px: float | None
    deadband_px: float
    advance_mm: float
    rotate_deg: float
    phantom: str
    episodes: tuple[LoggedEpisode, ...] | None = None

    @property
    def zoned(self) -> bool:
        return any(z != ALL_ZONES for z in self.stats.displacement)

    def command_mix(self) -> np.ndarray:
        """Shares of F, B, R among the counted commands (the pooled rows)."""
        table = self.stats.displacement.get(ALL_ZONES, {})
        n = np.array([float(np.sum(table.get(c, 0))) for c in COMMANDS])
        if n.sum() <= 0:
            raise GwtoolError("displacement: the pooled ('all') rows count no command", self.path)
        return n / n.sum()


def load_target(path: str | Path, model: str | None = None) -> Target:
    """A Target from a robot log (.csv with its .json sidecar) or a motion-statistics file (.json)."""
    path = Path(path)
    if path.suffix.lower() == ".csv":
        return _from_log(path)
    if path.suffix.lower() == ".json":
        return _from_motion_file(path, model)
    raise GwtoolError("a calibration target is a robot log (LOG.csv beside LOG.json) or a motion-statistics "
                      "file (.json, `gwtool stats motion --json`)", path)


def _from_log(path: Path) -> Target:
    log = read_log(path)
    meta = log.meta
    episodes = [e for e in log.episodes() if len(e.actions)]
    if not episodes:
        raise GwtoolError("the robot log holds no episode with a command", path)
    zoned = all(e.zone is not None for e in episodes)
    stats = MotionStats(deadband=float(meta.deadband_px), mm_per_px=float(meta.mm_per_px))
    for k, e in enumerate(episodes):
        # The log's tips are the tracker's reports (deadband applied already); counting them again with
        # the same deadband changes nothing, and it is the one implementation the simulator's tips go through.
        stats.add(Trajectory(k + 1, e.tip_px, e.actions, "", e.zone if zoned else None, path))
    return Target(stats=stats, path=path, kind="robot-log", mm_per_px=float(meta.mm_per_px),
                  deadband_px=float(meta.deadband_px), advance_mm=float(meta.advance_mm),
                  rotate_deg=float(meta.rotate_deg), phantom=meta.phantom,
                  episodes=tuple(LoggedEpisode(e.actions, e.tip_px) for e in episodes))


def _from_motion_file(path: Path, model: str | None) -> Target:
    f = read_motion_file(path)
    models = f.models()
    if model is None:
        if len(models) > 1:
            raise GwtoolError(f"the file holds several models ({', '.join(models)}); choose one with --model", path)
        model = models[0]
    elif model not in models:
        raise GwtoolError(f"no model {model!r} in the file (it has: {', '.join(models)})", path)
    stats = f.stats(model)
    if not stats.waits:
        stats.waits = {c: np.zeros(len(WAIT_BINS), np.int64) for c in COMMANDS}
    env = EnvConfig()
    return Target(stats=stats, path=path, kind="motion-file", mm_per_px=f.mm_per_px, deadband_px=f.deadband_px,
                  advance_mm=env.advance_mm, rotate_deg=env.rotate_deg, phantom="")
