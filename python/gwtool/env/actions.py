"""The paper's discrete action set and the roller drive that turns an action into a robot command.

Actions (paper "Action"): 0 forward, 1 backward, 2 rotate. The roller units roll the wire by a bounded
vertical translation, so a rotation keeps its direction until the roller's maximum angle and then reverses.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

FORWARD, BACKWARD, ROTATE = 0, 1, 2


class Action(IntEnum):
    """Discrete(3) action indices."""

    FORWARD = FORWARD
    BACKWARD = BACKWARD
    ROTATE = ROTATE


ACTION_NAMES = ("forward", "backward", "rotate")


@dataclass
class RollerDrive:
    """Tracks the roller's translation and roll angle and the current rotation sign."""

    advance_mm: float = 0.4
    rotate_deg: float = 33.0
    max_roller_deg: float = 180.0
    initial_sign: int = 1
    roller_mm: float = 0.0
    roller_deg: float = 0.0
    sign: int = 1

    def __post_init__(self) -> None:
        self.sign = self.initial_sign

    def reset(self) -> None:
        """Back to the start: roller at zero, rotation sign as configured."""
        self.roller_mm = 0.0
        self.roller_deg = 0.0
        self.sign = self.initial_sign

    def command(self, action: int) -> tuple[float, float]:
        """(advance_mm, rotate_deg) for an action, updating the roller state; reverses the sign at the limit."""
        if action == FORWARD:
            self.roller_mm += self.advance_mm
            return self.advance_mm, 0.0
        if action == BACKWARD:
            self.roller_mm -= self.advance_mm
            return -self.advance_mm, 0.0
        if action == ROTATE:
            # A small tolerance so that accumulated float error never flips the sign one step early.
            if abs(self.roller_deg + self.sign * self.rotate_deg) > self.max_roller_deg + 1e-9:
                self.sign = -self.sign
            delta = self.sign * self.rotate_deg
            self.roller_deg += delta
            return 0.0, delta
        raise ValueError(f"invalid action {action!r}: expected 0 (forward), 1 (backward) or 2 (rotate)")
