"""Parametric description of the bundled `rca3d` phantom: a 3D right coronary artery tree seen by a camera.

Like the paper's embedded coronary model (Figure 6): a C-shaped RCA in the atrioventricular groove
with conus, right-ventricular, acute-marginal and posterolateral branches and the posterior
descending artery as its continuation, wavy walls (a 6 mm-period radius ripple), seen by a close
pinhole camera (~50 deg field of view) so that vessels away from the image centre foreshorten.
Coordinates in mm: x right, y down, z away from the camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from gwtool.phantom.camera import Camera
from gwtool.phantom.render import coverage_from_supersampled
from gwtool.phantom.generate import spline_through
from gwtool.polyline import arc_length


@dataclass
class Tube3D:
    """A sampled 3D vessel: points (k, 3) mm from its origin, arc length s (k,), radii (k,) mm."""

    name: str
    parent: str | None
    points_mm: np.ndarray
    s_mm: np.ndarray
    radii_mm: np.ndarray


@dataclass
class Rca3dParams:
    """Knobs for rca3d variants (defaults: the bundled phantom)."""

    scale: float = 0.7  # size of the tree relative to the control points below
    wave_amplitude: float = 0.12  # relative radius ripple of the wavy silicone walls
    wave_period_mm: float = 6.0
    camera_distance_mm: float = 190.0
    focal_px: float = 600.0
    size_px: int = 560
    step_mm: float = 0.05


# name: (parent, origin arc length on the parent (mm), control points (mm), diameters (proximal, distal)).
# Side branches leave antegrade, as coronary branches do (the RV and acute-marginal branches run from the
# RCA towards the apex): take-off 60-80 deg from the parent's onward direction (TAKEOFF_MAX_DEG). A branch
# leaving backwards (> 90 deg) cannot be entered with the paper's 45-deg angled tip; clinically it needs a
# reversed-wire (hairpin) technique.
VESSELS: dict[str, tuple[str | None, float, list[tuple[float, float, float]], tuple[float, float]]] = {
    "RCA": (None, 0.0, [(-62, -62, 10), (-38, -60, 4), (-14, -50, -4), (8, -30, -8), (22, -4, -6),
                         (26, 22, 2), (18, 46, 12), (2, 62, 22), (-18, 70, 30), (-38, 78, 34)], (3.6, 2.4)),
    "conus": ("RCA", 14.0, [(0, 0, 0), (6, -14, -6), (16, -24, -10), (30, -30, -12)], (2.0, 1.6)),
    "RV": ("RCA", 48.0, [(0, 0, 0), (-5.3, 12.1, -8.3), (-14.6, 21.6, -15.5), (-24.4, 35.7, -21.0)], (2.2, 1.7)),
    "AM": ("RCA", 92.0, [(0, 0, 0), (-4.8, 11.5, -3.2), (-8.5, 26.4, -3.1), (-18.8, 41.2, -0.8)], (2.2, 1.7)),
    "PLV": ("RCA", 128.0, [(0, 0, 0), (8, 12, 6), (12, 26, 10), (10, 40, 12)], (2.1, 1.6)),
}
TARGETS = {"prox-main": ("RCA", 30.0), "prox-side": ("conus", 14.0), "med-main": ("RCA", 80.0),
           "med-side": ("RV", 22.0), "dist-main": ("RCA", 150.0), "dist-side": ("AM", 24.0)}
TAKEOFF_MAX_DEG = 80.0  # largest side-branch take-off (branch's first 2 mm vs the parent's tangent)
ZONES_RCA_ARC = (40.0, 86.0)  # proximal|medial, medial|distal on the RCA, in control-point mm (x scale)


def rca3d_tubes(p: Rca3dParams | None = None) -> dict[str, Tube3D]:
    """Sample the tree; branches start on their parent's centreline and leave along their control points."""
    p = p or Rca3dParams()
    out: dict[str, Tube3D] = {}
    for name, (parent, origin, ctrl, (d0, d1)) in VESSELS.items():
        ctrl = np.asarray(ctrl, float) * p.scale
        if parent is not None:
            par = out[parent]
            ctrl = ctrl + par.points_mm[int(np.argmin(np.abs(par.s_mm - origin * p.scale)))]
        pts = spline_through(ctrl, p.step_mm)
        s = np.arange(len(pts)) * p.step_mm
        base = (d0 + (d1 - d0) * s / s[-1]) / 2
        wave = 1.0 + p.wave_amplitude * np.sin(2 * np.pi * s / p.wave_period_mm)
        out[name] = Tube3D(name, parent, pts, s, base * wave)
    return out


def rca3d_camera(p: Rca3dParams | None = None) -> Camera:
    """The camera facing the phantom from `camera_distance_mm`, slightly tilted (an oblique view)."""
    p = p or Rca3dParams()
    eye = np.array([8.0, -10.0, -p.camera_distance_mm])
    return Camera.look_at(eye, np.array([0.0, 0.0, 10.0]), width_px=p.size_px, height_px=p.size_px,
                          focal_px=p.focal_px)


def target_points_mm(tubes: dict[str, Tube3D], p: Rca3dParams | None = None) -> dict[str, np.ndarray]:
    """3D target points (arc lengths in TARGETS scale with the tree)."""
    p = p or Rca3dParams()
    return {n: tubes[v].points_mm[int(np.argmin(np.abs(tubes[v].s_mm - s * p.scale)))] for n, (v, s) in TARGETS.items()}


def zones_px(tubes: dict[str, Tube3D], cam: Camera, p: Rca3dParams | None = None) -> dict[str, tuple[float, float]]:
    """Zone boundaries as projected path length along the RCA (what the image-space pipeline measures)."""
    p = p or Rca3dParams()
    rca = tubes["RCA"]
    s_px = arc_length(cam.project(rca.points_mm))
    a, b = (float(np.interp(z * p.scale, rca.s_mm, s_px)) for z in ZONES_RCA_ARC)
    return {"proximal": (0.0, a), "medial": (a, b), "distal": (b, float(s_px[-1]) * 2)}


def project_coverage(tubes: dict[str, Tube3D], cam: Camera, supersample: int = 4) -> np.ndarray:
    """Projected lumen coverage (H, W) in [0, 1]: each centreline sphere drawn with its perspective radius."""
    ss, shift = supersample, 4
    img = np.zeros((cam.height_px * ss, cam.width_px * ss), np.uint8)
    for t in tubes.values():
        uv = cam.project(t.points_mm[::4])
        r_px = cam.focal_px * t.radii_mm[::4] / cam.depth_mm(t.points_mm[::4])
        for (u, v), r in zip(uv, r_px):
            c = (int(round((u * ss + (ss - 1) / 2) * (1 << shift))), int(round((v * ss + (ss - 1) / 2) * (1 << shift))))
            cv2.circle(img, c, int(round(r * ss * (1 << shift))), 1, -1, cv2.LINE_8, shift)
    return coverage_from_supersampled(img, ss)
