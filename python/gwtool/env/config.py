"""Environment settings (EnvConfig): robot step sizes, episode length, rewards, state image, reset motion
and the simulated wire (`wire`, gwtool.rodsim.WireConfig: discretisation and seconds per command).

Defaults are the paper's (Kweon et al., "Action", "Rewards", "State") and the authors' configuration
(../shared/design/environment.md); every value can be overridden by keyword or from a dict/YAML block.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Mapping

from pydantic import TypeAdapter, ValidationError

from gwtool.errors import GwtoolError, validation_message
from gwtool.rodsim import WireConfig
from gwtool.rodsim.setup import SetupError, load_setup

# Settings older gwtool versions kept at the env level (run folders' config.yaml still hold them there).
_MOVED_TO_WIRE = ("command_duration_s",)


@dataclass(frozen=True)
class EnvConfig:
    """All tunable numbers of GuidewireEnv, with the paper's defaults."""

    # Action (paper "Action"): fixed robot steps at the roller side.
    advance_mm: float = 0.4
    rotate_deg: float = 33.0
    # The roller units roll the wire by translating vertically, so the roll angle is bounded; the
    # rotation keeps its sign until the next step would pass +-max_roller_deg, then it reverses.
    max_roller_deg: float = 180.0
    initial_rotation_sign: int = 1

    # Episode and rewards (paper "Rewards"): -0.001 per step, 0 at a subgoal or the goal, -0.5 at a
    # terminal signal, which ends the episode; success = goal within max_steps.
    max_steps: int = 500
    step_reward: float = -0.001
    subgoal_reward: float = 0.0
    goal_reward: float = 0.0
    terminal_reward: float = -0.5
    # Radii in pixels; None takes the phantom target's own value.
    goal_radius_px: float | None = None
    subgoal_radius_px: float | None = None
    terminal_radius_px: float | None = None

    # State (paper "State"): 84x84 grayscale crop centred on the tip, four frames stacked; schematic
    # drawing like the real system's: black background, 1 px white lumen edges, wire ~3 px grey,
    # subgoals and goal as grey filled discs of radius ~4 px.
    obs_size: int = 84
    frame_stack: int = 4
    wire_width_px: int = 3
    wire_grey: int = 128
    disc_radius_px: int = 4
    disc_grey: int = 128
    edge_value: int = 255
    # Number of distal wire nodes drawn in the window (all nodes: 0).
    drawn_nodes: int = 0

    # Reset: wire back to the start from a snapshot, then a short random initial motion like the real
    # robot's: a uniform number of forward commands in [0, init_forward_max] and of rotate commands in
    # [0, init_rotate_max], drawn from the env's seeded generator.
    init_forward_max: int = 3
    init_rotate_max: int = 3

    # info["wall_time_s"] is the one non-deterministic info value; False reports 0.0 so that equal
    # seeds give identical info dicts (gymnasium's env checker compares them exactly).
    report_wall_time: bool = True

    # The simulated wire: discretisation, and wire.command_duration_s, the simulated seconds of one
    # robot command (0.1 s: the real robot ran about 10 commands per second).
    wire: WireConfig = field(default_factory=WireConfig)
    # The bench around the whole wire (gwtool.rodsim.setup: catheter path, rollers, valve): a preset
    # name or a set-up YAML file; None is the paper's bench, bench_jl35.
    setup: str | None = None

    def __post_init__(self) -> None:
        problems = []
        if self.setup is not None:
            try:
                load_setup(self.setup)
            except SetupError as exc:
                problems.append(f"setup: {exc}")
        if self.advance_mm <= 0:
            problems.append("advance_mm must be > 0")
        if self.rotate_deg <= 0:
            problems.append("rotate_deg must be > 0")
        if self.max_roller_deg < self.rotate_deg:
            problems.append("max_roller_deg must be >= rotate_deg")
        if self.initial_rotation_sign not in (-1, 1):
            problems.append("initial_rotation_sign must be -1 or +1")
        if self.wire.command_duration_s <= 0:
            problems.append("wire.command_duration_s must be > 0")
        if self.max_steps < 1:
            problems.append("max_steps must be >= 1")
        elif self.wire.length_mm is None and self.max_steps * self.advance_mm > self.wire.travel_mm * (1 + 1e-9):
            # the whole wire is discretised for insertions up to travel_mm (gwtool.rodsim.whole_wire.Layout)
            problems.append(f"wire.travel_mm ({self.wire.travel_mm:g} mm) is shorter than an episode can insert "
                            f"(max_steps x advance_mm = {self.max_steps * self.advance_mm:g} mm): raise wire.travel_mm")
        if self.obs_size < 8:
            problems.append("obs_size must be >= 8")
        if self.frame_stack < 1:
            problems.append("frame_stack must be >= 1")
        for name in ("wire_grey", "disc_grey", "edge_value"):
            if not 0 <= getattr(self, name) <= 255:
                problems.append(f"{name} must be in 0..255")
        for name in ("wire_width_px", "disc_radius_px", "init_forward_max", "init_rotate_max", "drawn_nodes"):
            if getattr(self, name) < 0:
                problems.append(f"{name} must be >= 0")
        for name in ("goal_radius_px", "subgoal_radius_px", "terminal_radius_px"):
            v = getattr(self, name)
            if v is not None and v <= 0:
                problems.append(f"{name} must be > 0")
        if problems:
            raise ValueError("invalid EnvConfig: " + "; ".join(problems))

    @classmethod
    def upgrade(cls, values: Mapping[str, Any]) -> dict[str, Any]:
        """A settings mapping in today's layout: keys older versions kept at the env level move into `wire`."""
        values = dict(values)
        moved = {k: values.pop(k) for k in _MOVED_TO_WIRE if k in values}
        if moved:
            wire = values.get("wire") or {}
            wire = dataclasses.asdict(wire) if dataclasses.is_dataclass(wire) else dict(wire)
            values["wire"] = {**wire, **moved}
        return values

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None, source: object | None = None) -> "EnvConfig":
        """Build from a dict (e.g. a YAML block); unknown keys or bad values raise GwtoolError naming `source`."""
        values = cls.upgrade(values or {})
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise GwtoolError(f"unknown environment setting(s): {', '.join(unknown)}", source)
        try:
            return _ADAPTER.validate_python(values)
        except ValidationError as exc:
            raise GwtoolError(validation_message(exc), source) from None

    def replace(self, **changes: Any) -> "EnvConfig":
        """A copy with some fields changed (validated)."""
        return self.from_mapping({**{f.name: getattr(self, f.name) for f in dataclasses.fields(self)}, **changes})


_ADAPTER = TypeAdapter(EnvConfig)
