"""Parametric vessel trees: spline centrelines with radius profiles, rasterised into a lumen mask.

A tree is a list of `VesselSpec`s (the first is the main vessel, given by control points; side
branches leave their parent at an arc length and an angle, and bend smoothly). Narrowings
(stenoses, narrowed ostia, obstructions) are Gaussian dips of the diameter. The same description
gives the ground truth (bifurcations, lengths, radii) that the imported graph is checked against.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from scipy.interpolate import splev, splprep

from gwtool.polyline import arc_length, resample_from_start


@dataclass
class Narrowing:
    """A Gaussian dip of the lumen diameter centred at arc length `s_mm` (full extent ~`length_mm`)."""

    s_mm: float
    diameter_mm: float
    length_mm: float = 4.0
    offset_mm: float = 0.0  # eccentric residual lumen: shift to the right of the travel direction


@dataclass
class VesselSpec:
    """One vessel of a parametric tree; arc lengths are measured from the vessel's origin."""

    name: str
    length_mm: float
    diameter_mm: tuple[float, float]  # proximal and distal lumen diameter (linear taper)
    points_mm: list[tuple[float, float]] | None = None  # main vessel: spline control points (x, y)
    parent: str | None = None
    origin_mm: float = 0.0  # arc length on the parent where this branch leaves it
    angle_deg: float = 45.0  # branching angle, + = to the right of the parent's travel direction
    bend_deg: float = 0.0  # total smooth turn along the branch, + = to the right
    wave_deg: float = 0.0  # amplitude of a gentle heading oscillation
    wave_period_mm: float = 30.0
    narrowings: list[Narrowing] = field(default_factory=list)
    targets: dict[str, float] = field(default_factory=dict)  # target name -> arc length on this vessel


@dataclass
class VesselCentreline:
    """A sampled vessel: points (k, 2) mm, arc length s (k,), diameter (k,) mm."""

    name: str
    parent: str | None
    points_mm: np.ndarray
    s_mm: np.ndarray
    diameter_mm: np.ndarray


def _diameter(spec: VesselSpec, s: np.ndarray) -> np.ndarray:
    d0, d1 = spec.diameter_mm
    d = d0 + (d1 - d0) * np.clip(s / spec.length_mm, 0.0, 1.0)
    for n in spec.narrowings:
        sigma = n.length_mm / 4.0
        d = d - np.clip(d - n.diameter_mm, 0.0, None) * np.exp(-0.5 * ((s - n.s_mm) / sigma) ** 2)
    return d


def _offset(spec: VesselSpec, s: np.ndarray) -> np.ndarray:
    off = np.zeros_like(s)
    for n in spec.narrowings:
        if n.offset_mm:
            off += n.offset_mm * np.exp(-0.5 * ((s - n.s_mm) / (n.length_mm / 4.0)) ** 2)
    return off


def spline_through(control: np.ndarray, step: float) -> np.ndarray:
    """Interpolating cubic spline (quadratic/linear for fewer points) through control points, every `step`."""
    ctrl = np.asarray(control, dtype=float)
    tck, _ = splprep(ctrl.T, s=0.0, k=min(3, len(ctrl) - 1))
    dense = np.column_stack(splev(np.linspace(0, 1, 20_000), tck))
    return resample_from_start(dense, step)


def _right_normal(points: np.ndarray) -> np.ndarray:
    t = np.gradient(points, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return np.column_stack([-t[:, 1], t[:, 0]])  # y grows downward: right of (tx, ty) is (-ty, tx)


def sample_tree(specs: list[VesselSpec], step_mm: float = 0.02) -> dict[str, VesselCentreline]:
    """Sample every vessel's centreline and diameter at `step_mm`; side branches start on their parent."""
    out: dict[str, VesselCentreline] = {}
    for spec in specs:
        if spec.points_mm is not None:
            pts = spline_through(spec.points_mm, step_mm)
            pts = pts[arc_length(pts) <= spec.length_mm]
        else:
            parent = out[spec.parent]
            i = int(np.searchsorted(parent.s_mm, spec.origin_mm))
            i = min(max(i, 1), len(parent.s_mm) - 2)
            t = parent.points_mm[i + 1] - parent.points_mm[i - 1]
            h0 = np.arctan2(t[1], t[0]) + np.radians(spec.angle_deg)
            s = np.arange(0.0, spec.length_mm, step_mm)
            heading = (h0 + np.radians(spec.bend_deg) * s / spec.length_mm
                       + np.radians(spec.wave_deg) * np.sin(2 * np.pi * s / spec.wave_period_mm))
            steps = np.column_stack([np.cos(heading), np.sin(heading)]) * step_mm
            pts = parent.points_mm[i] + np.vstack([[0.0, 0.0], np.cumsum(steps[:-1], axis=0)])
        s = np.arange(len(pts)) * step_mm
        off = _offset(spec, s)
        if np.any(off):
            pts = pts + _right_normal(pts) * off[:, None]
        out[spec.name] = VesselCentreline(spec.name, spec.parent, pts, s, _diameter(spec, s))
    return out


def rasterise(tree: dict[str, VesselCentreline], shape: tuple[int, int], mm_per_px: float,
              supersample: int = 1) -> np.ndarray:
    """Lumen mask (H*ss, W*ss) uint8 {0, 1}: the union of discs of the local diameter along each centreline."""
    h, w = shape[0] * supersample, shape[1] * supersample
    img = np.zeros((h, w), np.uint8)
    shift = 4
    scale = supersample / mm_per_px * (1 << shift)
    for v in tree.values():
        step_px = max(1, int(0.25 / (np.median(np.diff(v.s_mm)) / mm_per_px * supersample)))
        for p, d in zip(v.points_mm[::step_px], v.diameter_mm[::step_px]):
            c = (int(round((p[0] / mm_per_px * supersample + (supersample - 1) / 2) * (1 << shift))),
                 int(round((p[1] / mm_per_px * supersample + (supersample - 1) / 2) * (1 << shift))))
            cv2.circle(img, c, int(round(d / 2 * scale)), 1, thickness=-1, lineType=cv2.LINE_8,
                       shift=shift)
    return img


@dataclass
class TreeTruth:
    """Ground truth of a parametric tree in pixels: bifurcation points, end points, vessel lengths."""

    entry_px: np.ndarray
    bifurcations_px: np.ndarray  # (b, 2)
    ends_px: np.ndarray  # (e, 2), vessel ends other than the entry
    lengths_px: dict[str, float]
    targets_px: dict[str, np.ndarray]


def tree_truth(specs: list[VesselSpec], tree: dict[str, VesselCentreline], mm_per_px: float) -> TreeTruth:
    """The topology and geometry that an import of the rasterised tree must reproduce."""
    main = tree[specs[0].name]
    bifs, ends, targets = [], [], {}
    for spec in specs:
        v = tree[spec.name]
        ends.append(v.points_mm[-1])
        if spec.parent is not None:
            bifs.append(v.points_mm[0])
        for name, s in spec.targets.items():
            targets[name] = v.points_mm[int(np.argmin(np.abs(v.s_mm - s)))] / mm_per_px
    return TreeTruth(
        entry_px=main.points_mm[0] / mm_per_px,
        bifurcations_px=np.array(bifs).reshape(-1, 2) / mm_per_px,
        ends_px=np.array(ends) / mm_per_px,
        lengths_px={k: float(v.s_mm[-1] / mm_per_px) for k, v in tree.items()},
        targets_px=targets,
    )
