"""Safety limits between the agent and a robot: travel range, command rate, and what a stop means.

A command that would push the wire past `max_inserted_mm` (or pull it back past `min_inserted_mm`) from
the start position is refused and the robot is sent STOP; commands are spaced at least
1 / max_commands_per_s apart (the paper's robot ran about 10 per second), by waiting, so an agent that
acts faster than the hardware allows is slowed, never dropped. The env also stops on a lost tip
(gwtool.robot.backend). Every refusal is logged with status safety_stop.
"""

from __future__ import annotations

import time

from pydantic import BaseModel, ConfigDict, Field, model_validator


class SafetyConfig(BaseModel):
    """Limits enforced on every command sent to a robot."""

    model_config = ConfigDict(extra="forbid")

    max_inserted_mm: float = Field(150.0, gt=0, description="advance beyond the start position at the roller")
    min_inserted_mm: float = Field(-5.0, le=0, description="retraction behind the start position")
    max_commands_per_s: float = Field(10.0, gt=0, description="commands are spaced at least 1/this apart")

    @model_validator(mode="after")
    def _range(self) -> "SafetyConfig":
        if self.min_inserted_mm >= self.max_inserted_mm:
            raise ValueError("min_inserted_mm must be below max_inserted_mm")
        return self


class SafetyGuard:
    """Checks each command against the travel limits and paces commands to the maximum rate."""

    def __init__(self, config: SafetyConfig | None = None, clock=time.monotonic, sleep=time.sleep) -> None:
        self.config = config or SafetyConfig()
        self._clock, self._sleep = clock, sleep
        self._last: float | None = None

    def refusal(self, advance_mm: float, inserted_mm: float) -> str:
        """Why a command is refused ("" when allowed): the insertion after it would leave the allowed range."""
        after = inserted_mm + advance_mm
        cfg = self.config
        if advance_mm > 0 and after > cfg.max_inserted_mm + 1e-9:
            return f"inserting to {after:.1f} mm would pass max_inserted_mm {cfg.max_inserted_mm:g}"
        if advance_mm < 0 and after < cfg.min_inserted_mm - 1e-9:
            return f"retracting to {after:.1f} mm would pass min_inserted_mm {cfg.min_inserted_mm:g}"
        return ""

    def pace(self) -> float:
        """Wait until the next command is allowed; returns the seconds waited."""
        now = self._clock()
        waited = 0.0
        if self._last is not None:
            gap = 1.0 / self.config.max_commands_per_s - (now - self._last)
            if gap > 0:
                self._sleep(gap)
                waited = gap
                now = self._clock()
        self._last = now
        return waited
