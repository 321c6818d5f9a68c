"""A synthetic branching 2D lumen (a Y with two side branches) and an independent signed distance in numpy.

Used by the rodsim soak test and `benchmarks/rodsim_speed.py`: the mask is rasterised with cv2
from thick line segments (vessel radii 1.0-1.6 mm, like coronary arteries); the check SDF comes from
scipy's Euclidean distance transform of that mask (half-pixel boundary convention) and the exact
distance to the catheter axis, so it shares no code with the simulator's SDF.
"""

from __future__ import annotations

import numpy as np

MM_PER_PX = 0.025
DEPTH_MM = 3.0
WIDTH_MM, HEIGHT_MM = 65.0, 45.0
OSTIUM_MM = np.array([6.0, 20.0])  # the trunk starts 5 mm inside the image: walls all round it
CATHETER_INNER_DIAMETER_MM = 1.8
# (start, end, radius) in mm: trunk, two main branches, two side branches.
VESSELS = [
    ((5.0, 20.0), (25.0, 20.0), 1.6),
    ((25.0, 20.0), (50.0, 8.0), 1.3),
    ((25.0, 20.0), (50.0, 32.0), 1.3),
    ((37.5, 14.0), (60.0, 14.0), 1.0),
    ((50.0, 32.0), (63.0, 40.0), 1.1),
]


def branching_mask(mm_per_px: float = MM_PER_PX) -> np.ndarray:
    """(H, W) bool lumen mask: True inside the vessels."""
    import cv2

    h, w = int(round(HEIGHT_MM / mm_per_px)), int(round(WIDTH_MM / mm_per_px))
    img = np.zeros((h, w), np.uint8)
    shift = 4  # sub-pixel fixed point for cv2 drawing
    for (x0, y0), (x1, y1), r in VESSELS:
        p0 = (int(round(x0 / mm_per_px * 16)), int(round(y0 / mm_per_px * 16)))
        p1 = (int(round(x1 / mm_per_px * 16)), int(round(y1 / mm_per_px * 16)))
        cv2.line(img, p0, p1, 255, thickness=int(round(2 * r / mm_per_px)), lineType=cv2.LINE_8, shift=shift)
    return img > 127


def catheter_path_mm(length_mm: float = 400.0) -> np.ndarray:
    """Straight guiding catheter along +x ending at the ostium (extends beyond the image to the left)."""
    return np.array([[OSTIUM_MM[0] - length_mm, OSTIUM_MM[1]], [OSTIUM_MM[0], OSTIUM_MM[1]]])


class FreeSpaceSDF:
    """Signed distance (mm, positive inside) to the wall of lumen-union-catheter, capped by the plates."""

    def __init__(self, mask: np.ndarray, mm_per_px: float, depth_mm: float, catheter_mm: np.ndarray,
                 catheter_radius_mm: float) -> None:
        from scipy.ndimage import distance_transform_edt

        inside = distance_transform_edt(mask) - 0.5
        outside = distance_transform_edt(~mask) - 0.5
        self.grid = np.where(mask, inside, -outside) * mm_per_px
        self.mm_per_px = mm_per_px
        self.depth_mm = depth_mm
        self.cath = np.asarray(catheter_mm, dtype=float)
        self.cath_r = catheter_radius_mm

    def lumen(self, xy: np.ndarray) -> np.ndarray:
        """Bilinear interpolation of the mask SDF at (k, 2) points in mm; far outside the image: -inf."""
        h, w = self.grid.shape
        u, v = xy[:, 0] / self.mm_per_px, xy[:, 1] / self.mm_per_px
        ok = (u >= 0) & (v >= 0) & (u <= w - 1) & (v <= h - 1)
        u, v = np.clip(u, 0, w - 1.000001), np.clip(v, 0, h - 1.000001)
        i0, j0 = v.astype(int), u.astype(int)
        fv, fu = v - i0, u - j0
        g = self.grid
        val = ((1 - fv) * ((1 - fu) * g[i0, j0] + fu * g[i0, j0 + 1])
               + fv * ((1 - fu) * g[i0 + 1, j0] + fu * g[i0 + 1, j0 + 1]))
        return np.where(ok, val, -np.inf)

    def catheter(self, points_mm: np.ndarray) -> np.ndarray:
        """Catheter tube (centreline in the mid-plane): inner radius minus the 3D distance to its axis."""
        xy = points_mm[:, :2]
        best = np.full(xy.shape[0], np.inf)
        for a, b in zip(self.cath[:-1], self.cath[1:]):
            ab = b - a
            t = np.clip(((xy - a) @ ab) / (ab @ ab), 0.0, 1.0)
            best = np.minimum(best, np.linalg.norm(xy - (a + t[:, None] * ab), axis=1))
        return self.cath_r - np.hypot(best, points_mm[:, 2])

    def __call__(self, points_mm: np.ndarray) -> np.ndarray:
        """Free space = (lumen between the plates) union (catheter interior)."""
        plates = 0.5 * self.depth_mm - np.abs(points_mm[:, 2])
        channel = np.minimum(self.lumen(points_mm[:, :2]), plates)
        return np.maximum(channel, self.catheter(points_mm))
