"""RobotConfig: how GuidewireEnv drives a robot (the `robot=` argument, a dict or a YAML file of these fields)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from gwtool.camera.tracker import TrackerConfig
from gwtool.errors import GwtoolError, validation_message
from gwtool.robot.safety import SafetyConfig
from gwtool.yamlio import read_mapping


class RobotConfig(BaseModel):
    """Registration, log, protocol timeouts, camera timing, safety limits and tracker settings of a robot run."""

    model_config = ConfigDict(extra="forbid")

    registration: str = Field("auto", description="registration.yaml (gwtool camera register) or 'auto' (ORB on the first frame)")
    log: str | None = Field(None, description="robot log CSV (gwtool.robot.log) of every command and tip")
    timeout_s: float = Field(0.5, gt=0, description="wait for a status reply before sending again")
    retries: int = Field(3, ge=0, description="repeats of an unanswered request")
    reset_timeout_s: float = Field(20.0, gt=0, description="wait for RESET (the robot pulls the wire back)")
    camera_settle_s: float = Field(0.0, ge=0, description="wait after a command before reading the camera")
    safety: SafetyConfig = Field(default_factory=SafetyConfig)
    tracker: TrackerConfig = Field(default_factory=TrackerConfig)

    @classmethod
    def from_any(cls, value: Any) -> "RobotConfig":
        """None (defaults), a RobotConfig, a dict of its fields or a YAML file; GwtoolError naming the field."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        source = None
        if isinstance(value, (str, Path)):
            source = value
            value = read_mapping(value, "robot settings")
        if not isinstance(value, dict):
            raise GwtoolError(f"robot settings must be a mapping of fields, got {type(value).__name__}", source)
        try:
            return cls.model_validate(value)
        except ValidationError as exc:
            raise GwtoolError(f"robot settings: {validation_message(exc)}", source) from None
