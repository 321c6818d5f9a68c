"""Guidewire device specification: material segments from the tip, pre-angled tip, and discretisation.

A `Device` is a pydantic model loaded from YAML presets in `gwtool/rodsim/devices/`. It knows the
wire's cross-sections along its length (stiff nitinol core shaft, tapered transition, floppy distal
tip, each with its own friction) and turns them into a `RodDescription` for the simulator with
`discretise()`: node 0 proximal at the origin, the shaft along +x and the angled tip bent in the
x-y plane, fine edges at the tip where the wire deforms most and coarse ones along the shaft.

Stiffness of a segment: a solid nitinol core of radius r_c (possibly tapered) inside a polymer
jacket up to the outer (contact) radius r_o, so EI = E_c pi r_c^4 / 4 + E_j pi (r_o^4 - r_c^4) / 4,
GJ = E/(2(1+nu)) * 2I per material, EA likewise; or give EI / GJ / EA directly.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from gwtool.errors import GwtoolError
from gwtool.yamlio import parse_yaml, read_text, validation_error

if TYPE_CHECKING:
    from gwtool.rodsim.simulator import RodDescription

DEVICES_DIR = Path(__file__).with_name("devices")
DEFAULT_PRESET = "radifocus_035_angled"


class DeviceError(GwtoolError, ValueError):
    """A device spec that cannot be used (bad YAML, bad field value); message names the file and field."""


class Segment(BaseModel):
    """One stretch of the wire, listed from the distal tip towards the robot."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = "segment"
    length_mm: float | None = Field(
        default=None, gt=0.0, description="Length along the wire; None on the last segment = the rest of the wire."
    )
    outer_radius_mm: float = Field(gt=0.0, description="Contact radius (half the outer diameter).")
    core_radius_mm: float | None = Field(
        default=None, gt=0.0, description="Nitinol core radius at the distal end of the segment (default: outer)."
    )
    core_radius_end_mm: float | None = Field(
        default=None, gt=0.0, description="Core radius at the proximal end (linear taper); default: constant."
    )
    E_GPa: float | None = Field(default=None, gt=0.0, description="Young's modulus of the core.")
    nu: float = Field(default=0.33, gt=-1.0, lt=0.5, description="Poisson ratio of the core (G = E / (2 (1 + nu))).")
    jacket_E_GPa: float = Field(default=0.0, ge=0.0, description="Young's modulus of the polymer jacket.")
    jacket_nu: float = Field(default=0.45, gt=-1.0, lt=0.5)
    core_density: float = Field(default=6450.0, gt=0.0, description="kg/m^3 (nitinol 6450).")
    jacket_density: float = Field(default=0.0, ge=0.0, description="kg/m^3 of the jacket (0: massless).")
    EI: float | None = Field(default=None, gt=0.0, description="Bending stiffness N m^2, overrides E_GPa.")
    GJ: float | None = Field(default=None, gt=0.0, description="Torsional stiffness N m^2, overrides E_GPa.")
    EA: float | None = Field(default=None, gt=0.0, description="Axial stiffness N, overrides E_GPa.")
    density: float | None = Field(
        default=None, gt=0.0, description="Effective density over the outer cross-section kg/m^3, overrides core/jacket."
    )
    mu_s: float = Field(ge=0.0, description="Static Coulomb friction coefficient against the wall.")
    mu_k: float = Field(ge=0.0, description="Kinetic Coulomb friction coefficient (<= mu_s).")

    @model_validator(mode="after")
    def _check(self) -> "Segment":
        if self.mu_k > self.mu_s:
            raise ValueError(f"mu_k ({self.mu_k}) must not exceed mu_s ({self.mu_s})")
        for field in ("core_radius_mm", "core_radius_end_mm"):
            value = getattr(self, field)
            if value is not None and value > self.outer_radius_mm:
                raise ValueError(f"{field} ({value}) must not exceed outer_radius_mm ({self.outer_radius_mm})")
        if self.core_radius_end_mm is not None and self.length_mm is None:
            raise ValueError("core_radius_end_mm (a taper) needs length_mm")
        missing = [k for k in ("EI", "GJ", "EA") if getattr(self, k) is None]
        if missing and self.E_GPa is None:
            raise ValueError(f"give E_GPa or all of EI, GJ, EA (missing {', '.join(missing)})")
        return self

    def core_radius_at(self, fraction: np.ndarray) -> np.ndarray:
        """Core radius in mm at a fraction 0 (distal end) .. 1 (proximal end) of the segment."""
        r0 = self.core_radius_mm if self.core_radius_mm is not None else self.outer_radius_mm
        r1 = self.core_radius_end_mm if self.core_radius_end_mm is not None else r0
        return r0 + (r1 - r0) * np.clip(fraction, 0.0, 1.0)

    def properties_at(self, fraction: np.ndarray) -> dict[str, np.ndarray]:
        """SI section properties (EI, GJ, EA, density over the outer section) at fractions along the segment."""
        fraction = np.asarray(fraction, dtype=float)
        ro = self.outer_radius_mm * 1e-3
        rc = self.core_radius_at(fraction) * 1e-3
        i_core, i_jacket = math.pi * rc**4 / 4.0, math.pi * (ro**4 - rc**4) / 4.0
        a_core, a_jacket = math.pi * rc**2, math.pi * (ro**2 - rc**2)
        e_core = (self.E_GPa or 0.0) * 1e9
        e_jacket = self.jacket_E_GPa * 1e9
        g_core, g_jacket = e_core / (2.0 * (1.0 + self.nu)), e_jacket / (2.0 * (1.0 + self.jacket_nu))
        ones = np.ones_like(fraction)
        ei = self.EI * ones if self.EI is not None else e_core * i_core + e_jacket * i_jacket
        gj = self.GJ * ones if self.GJ is not None else g_core * 2.0 * i_core + g_jacket * 2.0 * i_jacket
        ea = self.EA * ones if self.EA is not None else e_core * a_core + e_jacket * a_jacket
        if self.density is not None:
            rho = self.density * ones
        else:
            rho = (self.core_density * a_core + self.jacket_density * a_jacket) / (math.pi * ro**2)
        return {"EI": ei, "GJ": gj, "EA": ea, "density": rho}


class Device(BaseModel):
    """A guidewire: segments from the distal tip, a pre-angled tip, and default discretisation."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str
    description: str = ""
    segments: list[Segment] = Field(min_length=1)
    tip_angle_deg: float = Field(default=0.0, ge=0.0, le=180.0, description="Pre-bend angle of the angled tip.")
    bend_length_mm: float = Field(default=3.0, gt=0.0, description="Arc length over which the tip bend is formed.")
    tip_straight_mm: float = Field(default=0.0, ge=0.0, description="Straight stub distal to the bend.")
    length_mm: float = Field(default=200.0, gt=0.0, description="Simulated length (the distal part of the wire).")
    tip_spacing_mm: float = Field(default=1.0, gt=0.0, description="Edge length near the tip.")
    shaft_spacing_mm: float = Field(default=5.0, gt=0.0, description="Edge length along the shaft.")
    fine_length_mm: float = Field(default=25.0, ge=0.0, description="Distal length discretised at tip_spacing_mm.")
    growth: float = Field(default=1.3, gt=1.0, le=3.0, description="Ratio between neighbouring edges in the grading.")

    @model_validator(mode="after")
    def _check(self) -> "Device":
        for i, seg in enumerate(self.segments[:-1]):
            if seg.length_mm is None:
                raise ValueError(f"segments.{i}.length_mm: only the last segment may omit its length")
        if self.shaft_spacing_mm < self.tip_spacing_mm:
            raise ValueError("shaft_spacing_mm must be >= tip_spacing_mm")
        return self

    # ---- loading ---------------------------------------------------------------------------
    @classmethod
    def from_yaml(cls, path: str | Path) -> "Device":
        """Load and validate a device YAML; errors name the file and the offending field."""
        path = Path(path)
        try:
            text = read_text(path)  # bounded, UTF-8; no aliases and bounded depth below
            data = parse_yaml(text, path)
        except GwtoolError as exc:
            raise DeviceError(str(exc).removeprefix(f"{path}: "), path) from None
        if not isinstance(data, dict):
            raise DeviceError("device file must be a mapping of fields (name, segments, ...)", path)
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            raise DeviceError(str(validation_error(exc, None, text)), path) from None

    @classmethod
    def preset(cls, name: str) -> "Device":
        """A bundled preset by name (see `list_presets()`)."""
        path = DEVICES_DIR / f"{name}.yaml"
        if not path.is_file():
            raise DeviceError(f"unknown device preset {name!r}; bundled: {', '.join(list_presets())}", path)
        return cls.from_yaml(path)

    @classmethod
    def default(cls) -> "Device":
        """Terumo Radifocus 0.035 in angled hydrophilic nitinol wire (the paper's device)."""
        return cls.preset(DEFAULT_PRESET)

    @classmethod
    def load(cls, device: "Device | str | Path | None") -> "Device":
        """A Device: the default (None), a Device, a bundled preset name or a device YAML file."""
        if device is None:
            return cls.default()
        if isinstance(device, cls):
            return device
        if isinstance(device, str) and not device.endswith((".yaml", ".yml")) and not Path(device).exists():
            return cls.preset(device)
        if isinstance(device, (str, Path)):
            return cls.from_yaml(str(device))
        raise DeviceError(f"device: expected a preset name, a YAML file or a Device, got {type(device).__name__}")

    # ---- geometry --------------------------------------------------------------------------
    @property
    def outer_radius_mm(self) -> float:
        """Contact radius at the proximal shaft (the largest section of a guidewire)."""
        return self.segments[-1].outer_radius_mm

    def edge_lengths_mm(
        self,
        length_mm: float | None = None,
        tip_spacing_mm: float | None = None,
        shaft_spacing_mm: float | None = None,
        fine_length_mm: float | None = None,
    ) -> np.ndarray:
        """Edge lengths ordered from the proximal end: coarse shaft, geometric grading, fine tip."""
        length = _positive("length_mm", self.length_mm if length_mm is None else length_mm)
        tip = _positive("tip_spacing_mm", self.tip_spacing_mm if tip_spacing_mm is None else tip_spacing_mm)
        shaft = _positive("shaft_spacing_mm", self.shaft_spacing_mm if shaft_spacing_mm is None else shaft_spacing_mm)
        fine = self.fine_length_mm if fine_length_mm is None else float(fine_length_mm)
        if not math.isfinite(fine) or fine < 0.0:
            raise ValueError(f"fine_length_mm must be a finite number >= 0, got {fine_length_mm!r}")
        if shaft < tip:
            raise ValueError(f"shaft_spacing_mm ({shaft}) must be >= tip_spacing_mm ({tip})")
        if length < tip:
            raise ValueError(f"length_mm ({length}) is shorter than one edge (tip_spacing_mm={tip}): no nodes")
        edges: list[float] = []  # from the tip
        covered, h = 0.0, tip
        while covered < length - 1e-9:
            h = tip if covered + tip <= fine + 1e-9 else min(h * self.growth, shaft)
            edges.append(h)
            covered += h
        # Trim the overshoot from the proximal edge; merge it into its neighbour if it gets too short.
        edges[-1] -= covered - length
        if len(edges) > 1 and edges[-1] < 0.5 * edges[-2]:
            edges[-2] += edges.pop()
        return np.asarray(edges[::-1], dtype=float)

    def centreline_mm(self, arc_from_base_mm: np.ndarray, length_mm: float) -> np.ndarray:
        """Rest centreline: straight along +x, then a circular bend of tip_angle_deg towards +y, then a stub."""
        u = np.asarray(arc_from_base_mm, dtype=float)
        out = np.zeros((u.size, 3))
        angle = math.radians(self.tip_angle_deg)
        if angle == 0.0:
            out[:, 0] = u
            return out
        u_b = length_mm - self.tip_straight_mm - self.bend_length_mm
        u_e = length_mm - self.tip_straight_mm
        if u_b < 0.0:
            raise ValueError(
                f"length_mm ({length_mm}) is shorter than bend_length_mm + tip_straight_mm "
                f"({self.bend_length_mm + self.tip_straight_mm})"
            )
        kappa = angle / self.bend_length_mm
        phi = kappa * (np.clip(u, u_b, u_e) - u_b)
        out[:, 0] = np.minimum(u, u_b) + np.sin(phi) / kappa
        out[:, 1] = (1.0 - np.cos(phi)) / kappa
        beyond = np.maximum(u - u_e, 0.0)
        out[:, 0] += beyond * math.cos(angle)
        out[:, 1] += beyond * math.sin(angle)
        return out

    def section_properties(self, arc_from_tip_mm: np.ndarray) -> dict[str, np.ndarray]:
        """Per-point radius_mm, EI, GJ, EA, density, mu_s, mu_k at distances from the tip (mm)."""
        s = np.asarray(arc_from_tip_mm, dtype=float)
        keys = ("radius_mm", "EI", "GJ", "EA", "density", "mu_s", "mu_k")
        out = {k: np.empty_like(s) for k in keys}
        start = 0.0
        assigned = np.zeros(s.shape, dtype=bool)
        for i, seg in enumerate(self.segments):
            end = math.inf if seg.length_mm is None else start + seg.length_mm  # the last one extends
            last = i == len(self.segments) - 1
            sel = (s >= start) & ((s < end) | last) & ~assigned
            if np.any(sel):
                span = seg.length_mm if seg.length_mm is not None else 1.0
                props = seg.properties_at((s[sel] - start) / span)
                out["radius_mm"][sel] = seg.outer_radius_mm
                for k in ("EI", "GJ", "EA", "density"):
                    out[k][sel] = props[k]
                out["mu_s"][sel] = seg.mu_s
                out["mu_k"][sel] = seg.mu_k
                assigned |= sel
            start = end
        return out

    def discretise(
        self,
        length_mm: float | None = None,
        tip_spacing_mm: float | None = None,
        shaft_spacing_mm: float | None = None,
        fine_length_mm: float | None = None,
    ) -> "RodDescription":
        """A `RodDescription` of the distal `length_mm` of the wire at rest (mm, SI stiffness per edge)."""
        from gwtool.rodsim.simulator import RodDescription

        arrays = self.discretise_arrays(length_mm, tip_spacing_mm, shaft_spacing_mm, fine_length_mm)
        return RodDescription(**arrays)

    def discretise_arrays(
        self,
        length_mm: float | None = None,
        tip_spacing_mm: float | None = None,
        shaft_spacing_mm: float | None = None,
        fine_length_mm: float | None = None,
    ) -> dict[str, Any]:
        """The fields of the `RodDescription` as numpy arrays (rest positions and per-edge materials)."""
        return self.arrays_for_edges(self.edge_lengths_mm(length_mm, tip_spacing_mm, shaft_spacing_mm, fine_length_mm))

    def arrays_for_edges(self, edges_mm: np.ndarray) -> dict[str, Any]:
        """The `RodDescription` fields of the wire cut into the given edges (mm, from the proximal end)."""
        edges = np.asarray(edges_mm, dtype=float)
        if edges.ndim != 1 or edges.size == 0 or not np.all(np.isfinite(edges)) or np.any(edges <= 0):
            raise ValueError("edges_mm: expected positive finite edge lengths")
        total = float(edges.sum())
        u = np.concatenate([[0.0], np.cumsum(edges)])
        u[-1] = total
        positions = self.centreline_mm(u, total)
        mid_from_tip = total - 0.5 * (u[:-1] + u[1:])
        props = self.section_properties(mid_from_tip)
        return {"rest_positions_mm": positions, **props}


def list_presets() -> list[str]:
    """Names of the bundled device presets."""
    return sorted(p.stem for p in DEVICES_DIR.glob("*.yaml"))


def _positive(field: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{field} must be a finite number > 0, got {value!r}")
    return value
