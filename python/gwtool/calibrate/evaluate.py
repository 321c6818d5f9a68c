"""One candidate's score: the fixed script through the simulator, the tips through `stats motion`'s tracker
emulation, the loss against the target (gwtool.calibrate.loss).

Every candidate gets a fresh simulator built from its set-up and runs the same script from the same
start (common random numbers), so two candidates differ only by their parameters. The simulated tip is
seen in the target's pixels (phantom px x phantom mm/px / target mm/px), located in a zone with the
phantom's own zones (when the target has zones), and counted by gwtool.stats.motion.MotionStats with
the target's deadband: the same code that counted the robot's log or run folders.
Python loops over commands only; the rod's nodes and sub-steps are the C++ core's.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from gwtool.calibrate.loss import Row, compare_rows, steps_error, weighted_tv
from gwtool.calibrate.parameters import InvalidCandidate, LossSpec
from gwtool.calibrate.script import Script, steps_to_end
from gwtool.calibrate.targets import Target
from gwtool.env.actions import RollerDrive
from gwtool.env.backend import SimBackend
from gwtool.env.config import EnvConfig
from gwtool.errors import GwtoolError
from gwtool.rodsim import Command
from gwtool.runs import Trajectory
from gwtool.stats.motion import MotionStats

BackendFactory = Callable[[Any, Any], Any]  # (phantom, candidate set-up) -> a SimBackend


def setup_backend(phantom: Any, setup: Any) -> Any:
    """The simulator the env would build for this phantom and set-up (gwtool.env.backend.SimBackend)."""
    return SimBackend(phantom, None, 0, EnvConfig().wire, setup=setup)


@dataclass
class Evaluation:
    """What one candidate did: its counts, steps to the logged ends, failures, and the loss parts."""

    stats: MotionStats
    steps: list[int]
    sim_errors: int
    commands: int
    wall_s: float
    rows: list[Row] = field(default_factory=list)
    tv: float = float("nan")
    steps_error: float = 0.0
    loss: float = float("nan")


class Evaluator:
    """Scores candidate set-ups against a target with one fixed script."""

    def __init__(self, target: Target, script: Script, phantom: Any, loss: LossSpec,
                 factory: BackendFactory = setup_backend) -> None:
        if loss.steps_weight > 0 and target.episodes is None:
            raise GwtoolError("invalid field loss.steps_weight: the steps-per-episode term needs a robot log target (the "
                              "episodes' commands and where they ended); a motion-statistics file has neither")
        self.target, self.script, self.phantom, self.spec, self.factory = target, script, phantom, loss, factory
        self.scale = float(phantom.mm_per_px) / float(target.mm_per_px or phantom.mm_per_px)
        self.zone_of = phantom.zone_of if target.zoned else None
        self.target_steps = [steps_to_end(e.tip_px, e.tip_px[-1], loss.end_radius_px)
                             for e in (target.episodes or ())]

    def simulate(self, candidate: Any) -> Evaluation:
        """Run the script on a simulator built from `candidate`; InvalidCandidate if it cannot be built."""
        t0 = time.perf_counter()
        try:
            backend = self.factory(self.phantom, candidate)
        except (GwtoolError, ValueError) as exc:
            raise InvalidCandidate(str(exc)) from None
        try:
            tips, errors = replay(backend, [e.actions for e in self.script.episodes], self.script.advance_mm,
                                  self.script.rotate_deg)
        finally:
            backend.close()
        stats = MotionStats(deadband=self.target.deadband_px, mm_per_px=self.target.mm_per_px)
        steps = []
        for k, (ep, px) in enumerate(zip(self.script.episodes, tips)):
            seen = px * self.scale
            zone = self.zone_of(px) if self.zone_of is not None else None
            stats.add(Trajectory(k + 1, seen, np.asarray(ep.actions[: len(px) - 1], np.int64), "", zone, None))
            if ep.end_px is not None:
                steps.append(steps_to_end(seen, ep.end_px, self.spec.end_radius_px))
        ev = Evaluation(stats, steps, errors, int(sum(len(px) - 1 for px in tips)), time.perf_counter() - t0)
        return self.score(ev)

    def score(self, ev: Evaluation) -> Evaluation:
        """Fill in the rows, the TV distance, the steps error and the loss of an evaluation."""
        ev.rows = compare_rows(self.target.stats, ev.stats, self.spec.waits_weight)
        ev.tv = weighted_tv(ev.rows)
        ev.steps_error = steps_error(self.target_steps, ev.steps) if self.spec.steps_weight > 0 else 0.0
        ev.loss = ev.tv + self.spec.steps_weight * ev.steps_error
        return ev


def replay(backend: Any, episodes: list[np.ndarray], advance_mm: float, rotate_deg: float) -> tuple[list[np.ndarray], int]:
    """Each episode's commands from the start position through the roller drive: the tip (T'+1, 2) in
    phantom px per episode (T' < T when a physics failure ended it, as a non-ok row ends a logged one)
    and the number of failed episodes."""
    drive = RollerDrive(advance_mm, rotate_deg)
    out, errors = [], 0
    for actions in episodes:
        drive.reset()
        if not backend.start([]):
            out.append(np.asarray([backend.view().tip_px], dtype=np.float64))
            errors += 1
            continue
        tips = [backend.view().tip_px]
        for a in actions:
            if not backend.apply(Command(*drive.command(int(a)))):
                errors += 1
                break
            tips.append(backend.view().tip_px)
        out.append(np.asarray(tips, dtype=np.float64))
    return out, errors
