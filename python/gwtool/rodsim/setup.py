"""The bench set-up around the wire, one typed config (pydantic, YAML presets in `gwtool/rodsim/setups/`):
the guiding catheter's path and its wall friction, the robot's drive (roller grip, rotation stage,
free length to the hemostasis valve), the wire (device preset, tip stiffness, vessel friction) and
the phantom's channel depth. GuidewireEnv, training, demos and `gwtool navigate` accept a preset
name, a YAML file or a `Setup`; the calibration (issue 13) fits the fields marked "calibrated".

Units as in gwtool.rodsim: millimetres for lengths, degrees for angles, SI for forces (N) and
stiffnesses (N/m, N m/rad).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal, Sequence

import numpy as np
from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, model_validator
from pydantic_core import InitErrorDetails, ValidationError

from gwtool import _rodsim
from gwtool.errors import GwtoolError
from gwtool.polyline import arc_length
from gwtool.rodsim import catheter_path as cp
from gwtool.rodsim.device import Device
from gwtool.rodsim.simulator import SimParams

SETUPS_DIR = Path(__file__).with_name("setups")
DEFAULT_SETUP = "bench_jl35"
MAX_PATH_POINTS = 20_000  # bounds what a setup file can make gwtool allocate
MAX_PATH_MM = 3000.0
MIN_RADIUS_MM = 2.0  # the wire (0.89 mm) cannot follow a catheter bent tighter
# The robot's support channel guides the wire from the rollers to the valve: wider than this many wire
# diameters it no longer does (the free length would bow as an unguided column, which its discretisation,
# edges of half the span, does not resolve).
MAX_SUPPORT_WIRE_DIAMETERS = 10.0


class SetupError(GwtoolError, ValueError):
    """A set-up that cannot be used (bad YAML, bad field); the message names the file and the field."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class StraightSpec(_Model):
    """A straight run of the catheter."""

    straight_mm: float = Field(gt=0.0, le=MAX_PATH_MM)


class ArcSpec(_Model):
    """A circular bend of the catheter, walking from its tip towards the hub: radius, turning angle,
    and the local direction (x, y, z) it turns towards (local frame: tip at the origin along +x, +z up)."""

    radius_mm: float = Field(ge=MIN_RADIUS_MM, le=10_000.0)
    angle_deg: float = Field(gt=0.0, le=360.0)
    toward: tuple[float, float, float]


def _segment_kind(v: Any) -> str:
    """A path segment is a straight run if it gives straight_mm, else an arc (errors name that kind)."""
    if isinstance(v, dict):
        return "straight" if "straight_mm" in v else "arc"
    return "straight" if isinstance(v, StraightSpec) else "arc"


PathSegment = Annotated[Annotated[StraightSpec, Tag("straight")] | Annotated[ArcSpec, Tag("arc")],
                        Discriminator(_segment_kind)]


class CatheterSpec(_Model):
    """The guiding catheter: its path (segments from the tip towards the hub, or points from the hub
    to the tip in the local frame), lumen and wall friction."""

    name: str = "guiding catheter"
    inner_diameter_mm: float | None = Field(
        None, gt=0.0, le=10.0, description="lumen; None: the phantom's catheter.inner_diameter_mm")
    mu_s: float = Field(0.10, ge=0.0, le=2.0, description="wire-catheter static friction (calibrated)")
    mu_k: float = Field(0.07, ge=0.0, le=2.0, description="wire-catheter kinetic friction (calibrated)")
    segments: list[PathSegment] | None = Field(None, max_length=1000)
    points_mm: list[tuple[float, float, float]] | None = Field(None, min_length=2, max_length=MAX_PATH_POINTS)

    @model_validator(mode="after")
    def _check(self) -> "CatheterSpec":
        if self.mu_k > self.mu_s:
            raise ValueError(f"mu_k ({self.mu_k}) must not exceed mu_s ({self.mu_s})")
        if (self.segments is None) == (self.points_mm is None):
            raise ValueError("give the catheter path as either segments or points_mm")
        local = self.local_path()
        if arc_length(local)[-1] > MAX_PATH_MM:
            raise ValueError(f"the catheter path is longer than {MAX_PATH_MM:g} mm")
        if self.points_mm is not None:
            seg = np.linalg.norm(np.diff(local, axis=0), axis=1)
            if np.any(seg < 1e-6):
                raise ValueError("points_mm: repeated points")
            kappa = cp.curvature(local)
            if kappa.max() > 1.0 / MIN_RADIUS_MM:
                i = int(np.argmax(kappa))
                raise ValueError(f"points_mm: the path bends tighter than radius {MIN_RADIUS_MM:g} mm at point {i} "
                                 "(give more, smoother points)")
        return self

    def local_path(self) -> np.ndarray:
        """Dense polyline (hub to tip) in the local frame [mm]."""
        if self.points_mm is not None:
            return cp.local_from_points(np.asarray(self.points_mm, dtype=float))
        pieces = [cp.Straight(s.straight_mm) if isinstance(s, StraightSpec) else cp.Arc(s.radius_mm, s.angle_deg, s.toward)
                  for s in self.segments or []]
        return cp.build_local(pieces)


class GripSetup(_Model):
    """A friction grip on the wire (terms/grips.hpp): total normal force, Coulomb coefficients and
    the elastic compliance of its stick regime."""

    normal_force_n: float = Field(ge=0.0, le=100.0)
    mu_s: float = Field(ge=0.0, le=3.0)
    mu_k: float = Field(ge=0.0, le=3.0)
    axial_stiffness_n_per_m: float = Field(gt=0.0, le=1e8)
    torsional_stiffness_nm_per_rad: float = Field(gt=0.0, le=1e3)

    @model_validator(mode="after")
    def _check(self) -> "GripSetup":
        if self.mu_k > self.mu_s:
            raise ValueError(f"mu_k ({self.mu_k}) must not exceed mu_s ({self.mu_s})")
        return self


class DriveSetup(_Model):
    """The robot's drive: the roller pair (grip, calibrated), the rotation stage's compliance (the
    rollers' torsional stiffness), the free length from the rollers to the hemostasis valve at the
    catheter hub inside the robot's support channel, and the valve's drag."""

    rollers: GripSetup
    valve: GripSetup | None = None
    free_length_mm: float = Field(40.0, gt=0.0, le=1000.0)
    support_diameter_mm: float = Field(2.5, gt=0.0, le=20.0)


class WireSetup(_Model):
    """The wire: a device preset or file, a scale on its distal stiffness and its friction against
    the vessel (None: the device's own)."""

    device: str = "radifocus_035_angled"
    tip_stiffness_scale: float = Field(1.0, gt=0.0, le=100.0, description="EI, GJ of the distal segments (calibrated)")
    vessel_mu_s: float | None = Field(None, ge=0.0, le=2.0, description="wire-vessel static friction (calibrated)")
    vessel_mu_k: float | None = Field(None, ge=0.0, le=2.0, description="wire-vessel kinetic friction (calibrated)")

    @model_validator(mode="after")
    def _check(self) -> "WireSetup":
        if (self.vessel_mu_s is None) != (self.vessel_mu_k is None):
            raise ValueError("give both vessel_mu_s and vessel_mu_k or neither")
        if self.vessel_mu_s is not None and self.vessel_mu_k > self.vessel_mu_s:
            raise ValueError(f"vessel_mu_k ({self.vessel_mu_k}) must not exceed vessel_mu_s ({self.vessel_mu_s})")
        return self


class PhantomSetup(_Model):
    """Overrides of the phantom's own numbers."""

    depth_mm: float | None = Field(None, gt=0.0, le=50.0, description="2D channel depth (calibrated); None: the phantom's")


class Setup(_Model):
    """Everything around the wire on the bench (see the module docstring)."""

    format: Literal["gwtool-setup"] = "gwtool-setup"
    version: Literal[1] = 1
    name: str
    description: str = ""
    catheter: CatheterSpec
    drive: DriveSetup
    wire: WireSetup = WireSetup()
    phantom: PhantomSetup = PhantomSetup()

    @model_validator(mode="after")
    def _fits_the_wire(self) -> "Setup":
        try:
            dev = self.device()
        except GwtoolError:
            return self  # a device that does not load is refused where the wire is built, naming its file
        problem = drive_problem(self.drive, dev.outer_radius_mm)
        if problem is not None:  # reported at the field (and its line in the file)
            field, text = problem
            raise ValidationError.from_exception_data(type(self).__name__, [InitErrorDetails(
                type="value_error", loc=tuple(field.split(".")), input=None, ctx={"error": ValueError(text)})])
        return self

    # ---- loading ---------------------------------------------------------------------------
    @classmethod
    def from_yaml(cls, path: str | Path) -> "Setup":
        """Load and validate a set-up YAML; errors name the file, the line and the field."""
        from gwtool.yamlio import read_mapping, read_text, validate

        path = Path(path)
        try:
            data = read_mapping(path, what="set-up file")
            wire = data.get("wire")
            device = named_file(wire.get("device"), path.parent) if isinstance(wire, dict) else None
            if device is not None:  # a device file named relative to this set-up file's folder
                data = {**data, "wire": {**wire, "device": str(device)}}
            return validate(cls, data, path, read_text(path))
        except GwtoolError as exc:
            raise SetupError(str(exc).removeprefix(f"{path}: "), path) from None

    @classmethod
    def preset(cls, name: str) -> "Setup":
        """A bundled preset by name (see `list_setups()`)."""
        path = SETUPS_DIR / f"{name}.yaml"
        if not path.is_file():
            raise SetupError(f"unknown set-up preset {name!r}; bundled: {', '.join(list_setups())}")
        return cls.from_yaml(path)

    @classmethod
    def default(cls) -> "Setup":
        """The paper's bench: robot, hemostasis valve, a 6 Fr JL 3.5 guide to a PCI trainer."""
        return cls.preset(DEFAULT_SETUP)

    def replace(self, **changes: Any) -> "Setup":
        """A validated copy with fields changed; nested fields by dotted name ("drive.rollers.mu_s"), list
        items by index ("catheter.segments.0.radius_mm")."""
        data = self.model_dump()
        for key, value in changes.items():
            node = data
            *parents, leaf = key.split(".")
            for p in parents:
                node = node[int(p)] if isinstance(node, list) else node[p]
            node[int(leaf) if isinstance(node, list) else leaf] = value
        return type(self).model_validate(data)

    # ---- what the simulator needs --------------------------------------------------------------
    def catheter_path_mm(self, ostium_mm: Sequence[float], direction: Sequence[float],
                         up: Sequence[float] = (0.0, 0.0, 1.0)) -> np.ndarray:
        """The catheter's world polyline (hub to tip) with its tip at the ostium pointing along `direction`."""
        return cp.place(self.catheter.local_path(), ostium_mm, direction, up)

    def device(self, device: Any = None) -> Any:
        """The wire's Device (this set-up's `wire.device`, or `device` where given: a preset name, a YAML file
        or a Device, which wins) with this set-up's tip stiffness scale and vessel friction applied."""
        return apply_wire_setup(Device.load(self.wire.device if device is None else device), self.wire)


def drive_problem(drive: DriveSetup, wire_radius_mm: float, params: SimParams | None = None) -> tuple[str, str] | None:
    """(field, problem) of a drive that does not fit the wire, else None: a support channel no wider than the
    wire or wider than MAX_SUPPORT_WIRE_DIAMETERS of it, or a roller grip whose slip tolerance (its stick range,
    terms/grips.hpp: 2 mu_s N / k axially, 2 mu_s N r / k_t in rotation) would take the roller drive more than
    MAX_ROLLER_SUBSTEPS steps for one sub-command of `params` (the core refuses that too)."""
    d_wire = 2.0 * float(wire_radius_mm)
    d = drive.support_diameter_mm
    if not d_wire < d <= MAX_SUPPORT_WIRE_DIAMETERS * d_wire:
        return "drive.support_diameter_mm", (f"{d:g} mm must be wider than the wire ({d_wire:g} mm) and at most "
                                             f"{MAX_SUPPORT_WIRE_DIAMETERS:g} wire diameters "
                                             f"({MAX_SUPPORT_WIRE_DIAMETERS * d_wire:g} mm)")
    g = drive.rollers
    if g.mu_s == 0.0 or g.normal_force_n == 0.0:
        return None  # no grip, no stick range to resolve
    p = params if params is not None else SimParams()
    slip_mm = 2e3 * g.mu_s * g.normal_force_n / g.axial_stiffness_n_per_m
    slip_deg = math.degrees(2.0 * g.mu_s * g.normal_force_n * wire_radius_mm * 1e-3 / g.torsional_stiffness_nm_per_rad)
    steps = max(p.max_command_advance_mm / slip_mm, p.max_command_rotation_deg / slip_deg)
    if steps > _rodsim.MAX_ROLLER_SUBSTEPS:
        return "drive.rollers", (f"the grip's slip tolerance (2 mu_s normal_force_n / axial_stiffness_n_per_m = "
                                 f"{slip_mm:.3g} mm, 2 mu_s normal_force_n r / torsional_stiffness_nm_per_rad = "
                                 f"{slip_deg:.3g} deg) would take {math.ceil(steps)} roller steps for one sub-command, "
                                 f"more than {_rodsim.MAX_ROLLER_SUBSTEPS}: raise normal_force_n or mu_s, or lower "
                                 "the stiffnesses")
    return None


def apply_wire_setup(dev: Any, wire: WireSetup) -> Any:
    """A Device with the vessel friction replaced and the distal segments (all but the core shaft)
    stiffened by tip_stiffness_scale: their moduli (so EI, GJ and EA) or their direct EI, GJ."""
    segments = []
    for i, seg in enumerate(dev.segments):
        upd: dict[str, Any] = {}
        if wire.vessel_mu_s is not None:
            upd.update(mu_s=wire.vessel_mu_s, mu_k=wire.vessel_mu_k)
        scale = wire.tip_stiffness_scale
        if scale != 1.0 and i < len(dev.segments) - 1:
            if seg.E_GPa is not None:
                upd.update(E_GPa=seg.E_GPa * scale, jacket_E_GPa=seg.jacket_E_GPa * scale)
            upd.update({k: getattr(seg, k) * scale for k in ("EI", "GJ") if getattr(seg, k) is not None})
        segments.append(seg.model_copy(update=upd) if upd else seg)
    return dev.model_copy(update={"segments": segments})


def named_file(spec: Any, folder: str | Path | None = None) -> Path | None:
    """The file a preset-or-file spec names (it ends in .yaml/.yml or names an existing file), None for a
    bundled preset name or anything else. A relative one is taken from `folder` (the folder of the file that
    gives the spec: a run config, a run folder, a set-up file; None: the working directory)."""
    if not isinstance(spec, (str, Path)):
        return None
    s = str(spec)
    path = Path(s) if folder is None or Path(s).is_absolute() else Path(folder) / s
    return path if s.endswith((".yaml", ".yml")) or path.exists() else None


def load_setup(setup: Any) -> Setup:
    """A Setup: the default (None), a Setup, a bundled preset name or a set-up YAML file."""
    if setup is None:
        return Setup.default()
    if isinstance(setup, Setup):
        return setup
    if isinstance(setup, (str, Path)):
        path = named_file(setup)
        return Setup.preset(str(setup)) if path is None else Setup.from_yaml(path)
    raise SetupError(f"setup: expected a preset name, a YAML file or a Setup, got {type(setup).__name__}")


def list_setups() -> list[str]:
    """Names of the bundled set-up presets."""
    return sorted(p.stem for p in SETUPS_DIR.glob("*.yaml"))
