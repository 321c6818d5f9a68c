"""The whole wire from the robot's rollers to its tip: the drive line it lies along and its discretisation.

Drive line (proximal to distal, one arc length s): the tail of the wire behind the rollers (in the
robot's support channel; long enough that material stays under the rollers over the whole insertion
range), the rollers, the free length to the hemostasis valve at the catheter hub, the catheter's path
to its tip at the ostium, and beyond it the phantom.

Discretisation (cost where it buys fidelity): the wire slides along the drive line, so material at
distance xi from the tip visits s = s_tip0 - xi + d for every insertion d in the design range. An edge
there must be short enough for every place it visits: in a catheter bend of radius R, sqrt(8 delta R)
(a chord's sagitta delta, a small fraction of the wire-catheter clearance, so the coarse wire keeps
the clearance it can move across); in the free length at most half of it (a node mid-span, the
coarsest discretisation that can bow there); in the phantom
the device's own spacing; straight catheter runs take long edges. Contact samples along edges that
only ever lie in the catheter are spaced likewise (sqrt(8 delta_s R), the gap a chord between two
samples can cut into the inner wall), and at the simulator's spacing on edges that may enter the
phantom.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from gwtool.polyline import arc_length, points_at
from gwtool.rodsim import catheter_path as cp

GRID_MM = 0.5  # resolution of the spacing requirement along the drive line


@dataclass(frozen=True)
class Layout:
    """Discretisation choices of the whole wire (WireConfig holds the user-facing ones)."""

    travel_mm: float = 200.0  # insertion range served, 0 .. travel (the env's 500 commands x 0.4 mm)
    retract_mm: float = 20.0  # and this far back
    sagitta_mm: float = 0.15  # edge chord sagitta allowed in a bend (clearance 0.45 mm)
    sample_sagitta_mm: float = 0.05  # sample-to-sample chord sagitta (the barrier's activation gap is 0.1 mm)
    max_edge_mm: float = 50.0  # edges along straight runs
    growth: float = 1.5  # ratio between neighbouring edges (away from the tip)
    tail_margin_mm: float = 20.0  # wire kept behind the rollers beyond the insertion range


@dataclass
class DriveLine:
    """Polyline from the wire's tail to the catheter tip with the stations on it (arc lengths, mm)."""

    path_mm: np.ndarray
    s_rollers: float
    s_valve: float
    s_tip: float
    support_radius_mm: float
    catheter_radius_mm: float

    @property
    def s(self) -> np.ndarray:
        return arc_length(self.path_mm)

    def point(self, s_mm: float | np.ndarray) -> np.ndarray:
        """Points at arc lengths (extrapolated straight beyond both ends)."""
        return points_at(self.path_mm, s_mm, extrapolate=True)

    def tangent(self, s_mm: float) -> np.ndarray:
        a, b = self.point([s_mm - 0.25, s_mm + 0.25])
        return (b - a) / np.linalg.norm(b - a)

    def tube_segments_si(self, behind_mm: float) -> np.ndarray:
        """(m, 8) tube segments [m] of the support channel (extended `behind_mm` past the tail) and the
        catheter lumen, for the simulator's catheter surface."""
        p = self.path_mm
        s = self.s
        rows = []
        start = p[0] - self.tangent(0.0) * behind_mm
        pts = np.vstack([start, p])
        ss = np.r_[-behind_mm, s]
        for i in range(len(pts) - 1):
            mid = 0.5 * (ss[i] + ss[i + 1])
            r = self.support_radius_mm if mid < self.s_valve else self.catheter_radius_mm
            rows.append(np.r_[pts[i], pts[i + 1], r, r])
        return np.ascontiguousarray(np.asarray(rows) * 1e-3)


def drive_line(catheter_path_mm: np.ndarray, free_length_mm: float, tail_mm: float, support_diameter_mm: float,
               catheter_inner_diameter_mm: float) -> DriveLine:
    """The drive line: the catheter path (hub to tip) continued straight back through the free length
    and the rollers by the tail."""
    p = np.asarray(catheter_path_mm, dtype=float)
    d = p[1] - p[0]
    d /= np.linalg.norm(d)
    rollers = p[0] - d * free_length_mm
    tail = rollers - d * tail_mm
    path = np.vstack([tail, rollers, p])
    s_valve = tail_mm + free_length_mm
    return DriveLine(path_mm=path, s_rollers=tail_mm, s_valve=s_valve, s_tip=s_valve + arc_length(p)[-1],
                     support_radius_mm=0.5 * support_diameter_mm, catheter_radius_mm=0.5 * catheter_inner_diameter_mm)


def required_spacing(line: DriveLine, phantom_spacing_mm: float, layout: Layout, wire_radius_mm: float
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s grid, edge spacing, sample spacing) required at each drive-line position [mm]; beyond the
    catheter tip (the phantom) the device's spacing and the simulator's sampling (0: its default)."""
    s_end = line.s_tip + layout.travel_mm + 50.0
    grid = np.arange(-layout.retract_mm - 50.0, s_end + GRID_MM, GRID_MM)
    pts_s = line.s
    kappa = np.interp(grid, pts_s, _vertex_curvature(line.path_mm), left=0.0, right=0.0)
    # An edge of length h centred near s sees the tightest bend within h/2 of it.
    reach = max(1, int(round(0.5 * layout.max_edge_mm / GRID_MM)))
    kappa_w = ndimage.maximum_filter1d(kappa, 2 * reach + 1, mode="nearest")
    with np.errstate(divide="ignore"):
        h = np.minimum(layout.max_edge_mm, np.sqrt(8.0 * layout.sagitta_mm / kappa_w))
        hs = np.sqrt(8.0 * layout.sample_sagitta_mm / kappa_w)
    free = (grid > line.s_rollers) & (grid < line.s_valve)
    h[free] = np.minimum(h[free], (line.s_valve - line.s_rollers) / 2.0)
    phantom = grid >= line.s_tip - 2.0 * wire_radius_mm
    h[phantom] = np.minimum(h[phantom], phantom_spacing_mm)
    hs[phantom] = 0.0
    return grid, h, hs


def edge_lengths(line: DriveLine, s_tip0: float, length_mm: float, device, layout: Layout, sample_default_mm: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(edges, sample spacing) of the whole wire from its proximal end [mm]: the wire's tip at s_tip0 on
    the drive line at insertion 0, its length `length_mm`."""
    radius = device.outer_radius_mm
    grid, h_s, hs_s = required_spacing(line, device.shaft_spacing_mm, layout, radius)
    # Material xi from the tip visits s = s_tip0 - xi + d, d in [-retract, travel]: take the minimum
    # requirement over that window (a sliding minimum along s, shifted to the window's start).
    win = int(round((layout.travel_mm + layout.retract_mm) / GRID_MM)) + 1
    h_min = ndimage.minimum_filter1d(h_s, win, origin=-(win // 2), mode="nearest")
    # Sample spacing 0 means "the simulator's" (the phantom): the window's minimum then is 0.
    hs_min = ndimage.minimum_filter1d(hs_s, win, origin=-(win // 2), mode="nearest")
    s0 = s_tip0 - layout.retract_mm
    xi_grid = np.arange(0.0, length_mm + GRID_MM, GRID_MM)
    need = np.interp(s0 - xi_grid, grid, h_min)
    need_s = np.interp(s0 - xi_grid, grid, hs_min)
    # The device's own grading near the tip (fine, then growing to its shaft spacing, where it ends).
    tip = device.edge_lengths_mm(length_mm=min(length_mm, 400.0))[::-1]
    graded = np.flatnonzero(tip >= device.shaft_spacing_mm - 1e-9)
    tip = tip[: graded[0] + 1] if graded.size else tip
    tip_xi = np.r_[0.0, np.cumsum(tip)]
    need = np.minimum(need, np.interp(xi_grid, tip_xi[:-1], tip, right=np.inf))
    edges, samples = [], []
    xi, prev = 0.0, float(device.tip_spacing_mm)
    while xi < length_mm - 1e-9:
        h = min(prev * layout.growth, layout.max_edge_mm)
        for _ in range(60):
            lo, hi = int(xi / GRID_MM), int(math.ceil((xi + h) / GRID_MM)) + 1
            allowed = float(need[lo:hi].min())
            if h <= allowed * (1.0 + 1e-9):
                break
            h = max(allowed, 0.05)
        h = min(h, length_mm - xi)
        lo, hi = int(xi / GRID_MM), int(math.ceil((xi + h) / GRID_MM)) + 1
        ss = float(need_s[lo:hi].min())
        samples.append(sample_default_mm if ss <= 0.0 else max(min(ss, 0.5 * h), sample_default_mm))
        edges.append(h)
        xi += h
        prev = h
    if len(edges) > 1 and edges[-1] < 0.3 * edges[-2]:
        edges[-2] += edges.pop()
        samples.pop()
    return np.asarray(edges[::-1]), np.asarray(samples[::-1])


def _vertex_curvature(path_mm: np.ndarray) -> np.ndarray:
    return cp.curvature(path_mm)
