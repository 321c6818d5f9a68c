"""A robot log written by the simulator at known parameters: the identifiability case (tests, benchmark).

The simulated tip is reported like the camera tracker reports it (it moves only beyond the deadband),
with the phantom's zone of the true tip, in the robot log format of gwtool.robot.log, so the fit reads
it exactly as it reads a real robot's log.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from gwtool.calibrate.evaluate import BackendFactory, replay, setup_backend
from gwtool.robot.log import LogMeta, RobotLogWriter
from gwtool.stats.motion import COMMANDS


def mixed_commands(episodes: int, steps: int, mix: Sequence[float] = (0.8, 0.05, 0.15), seed: int = 0) -> list[np.ndarray]:
    """Seeded command sequences with the paper's trained-agent mix (about 80 % F, 5 % B, 15 % R; issue 12)."""
    rng = np.random.default_rng(seed)
    return [rng.choice(3, size=steps, p=np.asarray(mix) / np.sum(mix)).astype(np.int64) for _ in range(episodes)]


def write_simulated_log(path: str | Path, phantom: Any, setup: Any, commands: list[np.ndarray],
                        deadband_px: float = 1.0, factory: BackendFactory = setup_backend,
                        advance_mm: float = 0.4, rotate_deg: float = 33.0) -> Path:
    """Run `commands` on the simulator built from `setup` and log them as a robot would (LOG.csv + LOG.json)."""
    backend = factory(phantom, setup)
    try:
        tips, _ = replay(backend, commands, advance_mm, rotate_deg)
    finally:
        backend.close()
    meta = LogMeta(mm_per_px=float(phantom.mm_per_px), deadband_px=float(deadband_px), advance_mm=advance_mm,
                   rotate_deg=rotate_deg, phantom=str(getattr(phantom, "id", "")), robot="simulator")
    writer = RobotLogWriter(path, meta)
    try:
        for actions, px in zip(commands, tips):
            writer.start_episode()
            zones = phantom.zone_of(px)
            shown = px[0]
            for k, (p, z) in enumerate(zip(px, zones)):
                if np.hypot(*(p - shown)) > deadband_px:
                    shown = p  # the tracker's report holds until the tip moved beyond the deadband
                writer.row(k, "" if k == 0 else COMMANDS[int(actions[k - 1])], shown,
                           phase="start" if k == 0 else "agent", zone=str(z))
    finally:
        writer.close()
    return Path(path)
