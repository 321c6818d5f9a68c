"""The fixed command script every candidate runs (common random numbers: same commands, same order).

A robot log's script is its own episodes' commands, replayed from the start position (the reset's
initial motion is in the log as commands). A motion-statistics target has no commands: the script
draws `episodes` x `steps` commands from the target's F/B/R mix with a seeded generator, once.
Each episode may carry where the robot's episode ended (`end_px`, in the target's px) for the
steps-per-episode term.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gwtool.calibrate.targets import Target


@dataclass(frozen=True)
class ScriptEpisode:
    actions: np.ndarray  # (T,) 0 F, 1 B, 2 R
    end_px: np.ndarray | None = None  # (2,) target px: the logged tip after the episode's last command


@dataclass(frozen=True)
class Script:
    episodes: tuple[ScriptEpisode, ...]
    advance_mm: float
    rotate_deg: float

    @property
    def commands(self) -> int:
        return int(sum(len(e.actions) for e in self.episodes))


def make_script(target: Target, episodes: int, steps: int, seed: int) -> Script:
    """The target's own commands (robot log) or a seeded draw from its command mix (motion file)."""
    if target.episodes is not None:
        eps = tuple(ScriptEpisode(e.actions.copy(), e.tip_px[-1].copy()) for e in target.episodes)
    else:
        rng = np.random.default_rng(seed)
        mix = target.command_mix()
        eps = tuple(ScriptEpisode(rng.choice(3, size=steps, p=mix).astype(np.int64)) for _ in range(episodes))
    return Script(eps, target.advance_mm, target.rotate_deg)


def steps_to_end(tip_px: np.ndarray, end_px: np.ndarray, radius_px: float) -> int:
    """Commands until the tip first comes within `radius_px` of `end_px` (the episode's length if never):
    the steps the episode would take if it ended where the robot's ended."""
    tip = np.asarray(tip_px, dtype=float)
    near = np.flatnonzero(np.hypot(*(tip[1:] - np.asarray(end_px, float)).T) <= radius_px)
    return int(near[0] + 1) if len(near) else len(tip) - 1
