"""rodsim: implicit discrete-elastic-rod guidewire simulator (C++ core gwtool._rodsim).

High level: `Wire(device, lumen, catheter)` stepped by robot `Command`s. Low level:
`Simulator(RodDescription, SimParams)` for validation set-ups (clamps, loads, planes, cylinders).
Lengths in millimetres, rotation commands in degrees, twist in radians, forces in newtons.
"""

from __future__ import annotations

from typing import Any

from .lumen import Catheter, Lumen2D, TubeTree
from .simulator import RodDescription, SimParams, Simulator, Snapshot, StepResult
from .wire import Command, Flags, Wire, WireConfig

__all__ = [
    "Catheter",
    "Command",
    "Device",
    "Flags",
    "Lumen2D",
    "RodDescription",
    "SimParams",
    "Simulator",
    "Snapshot",
    "StepResult",
    "TubeTree",
    "Wire",
    "WireConfig",
]


def __getattr__(name: str) -> Any:
    # Device lives in gwtool.rodsim.device (pydantic presets); imported on first use.
    if name == "Device":
        from .device import Device

        return Device
    raise AttributeError(f"module 'gwtool.rodsim' has no attribute {name!r}")
