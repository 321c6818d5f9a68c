"""Geometry the wire lives in: a 2D lumen from a mask (signed distance field + channel depth),
a 3D tree of tubes, and the guiding catheter (a tube along a polyline ending at the ostium)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from gwtool.polyline import points_at

MM = 1e-3


@dataclass
class Lumen2D:
    """Planar channel: `mask` (H, W) True = lumen, pixel (row, col) at (x, y) = (col, row) * mm_per_px,
    confined between plates at z = +-depth_mm/2. The signed distance field (mm, positive inside)
    is computed from the mask with an exact Euclidean transform and smoothed by smooth_px."""

    mask: np.ndarray
    mm_per_px: float
    depth_mm: float
    smooth_mm: float = 0.08  # Gaussian smoothing of the field (removes the pixel staircase)
    grid_mm: float = 0.05  # the simulator samples the field on a grid at least this coarse
    sdf_mm: np.ndarray = field(init=False, repr=False)
    core_sdf_mm: np.ndarray = field(init=False, repr=False)
    core_spacing_mm: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        m = np.asarray(self.mask)
        if m.ndim != 2 or m.size == 0:
            raise ValueError(f"mask: expected a non-empty 2D array, got shape {m.shape}")
        m = m.astype(bool)
        if not m.any():
            raise ValueError("mask: empty (no lumen pixels)")
        if m.all():
            raise ValueError("mask: every pixel is lumen (no wall)")
        if not (np.isfinite(self.mm_per_px) and self.mm_per_px > 0):
            raise ValueError(f"mm_per_px: must be positive, got {self.mm_per_px}")
        if not (np.isfinite(self.depth_mm) and self.depth_mm > 0):
            raise ValueError(f"depth_mm: must be positive, got {self.depth_mm}")
        self.mask = m
        # The wall lies half a pixel beyond the last lumen pixel centre.
        inside = ndimage.distance_transform_edt(m) - 0.5
        outside = ndimage.distance_transform_edt(~m) - 0.5
        sdf = np.where(m, inside, -outside)
        if self.smooth_mm > 0:
            # Staircase bumps of a pixel mask give the wall a curvature of order 1/pixel, which the
            # contact Hessian feels; smoothing over ~0.1 mm removes them (walls move < 0.01 mm).
            sdf = ndimage.gaussian_filter(sdf, self.smooth_mm / self.mm_per_px, mode="nearest")
        self.sdf_mm = np.ascontiguousarray(sdf * self.mm_per_px, dtype=np.float64)
        step = max(1, int(self.grid_mm / self.mm_per_px + 1e-9))
        # A coarser copy for the simulator (cache-friendly; the cubic B-spline keeps straight walls exact).
        self.core_sdf_mm = np.ascontiguousarray(self.sdf_mm[::step, ::step])
        self.core_spacing_mm = self.mm_per_px * step

    @property
    def max_half_width_mm(self) -> float:
        """Largest distance from a lumen point to the wall [mm]."""
        return float(self.sdf_mm.max())

    def distance_mm(self, points_mm: np.ndarray) -> np.ndarray:
        """In-plane signed distance to the wall at (k, 2|3) points [mm] (bilinear in the field)."""
        p = np.asarray(points_mm, dtype=np.float64).reshape(-1, np.shape(points_mm)[-1])
        coords = np.vstack([p[:, 1], p[:, 0]]) / self.mm_per_px
        return ndimage.map_coordinates(self.sdf_mm, coords, order=1, mode="nearest")


@dataclass
class TubeTree:
    """3D lumen: union of tubes around centreline polylines (k_i, 3) with radii (k_i,) [mm]."""

    polylines_mm: list
    radii_mm: list

    def __post_init__(self) -> None:
        if len(self.polylines_mm) == 0:
            raise ValueError("polylines_mm: no centrelines")
        if len(self.polylines_mm) != len(self.radii_mm):
            raise ValueError("radii_mm: one radius array per polyline")
        lines, radii = [], []
        for i, (pl, r) in enumerate(zip(self.polylines_mm, self.radii_mm)):
            pl = np.asarray(pl, dtype=np.float64)
            r = np.broadcast_to(np.asarray(r, dtype=np.float64), (pl.shape[0],)).copy() if pl.ndim == 2 else np.asarray(r)
            if pl.ndim != 2 or pl.shape[1] != 3 or pl.shape[0] < 2:
                raise ValueError(f"polylines_mm[{i}]: expected a (k >= 2, 3) array, got {pl.shape}")
            if not (np.all(np.isfinite(pl)) and np.all(np.isfinite(r)) and np.all(r > 0)):
                raise ValueError(f"radii_mm[{i}]: radii must be positive and points finite")
            lines.append(pl)
            radii.append(r)
        self.polylines_mm, self.radii_mm = lines, radii

    @property
    def max_radius_mm(self) -> float:
        return float(max(r.max() for r in self.radii_mm))

    def segments_si(self) -> np.ndarray:
        """(m, 8) tapered segments ax ay az bx by bz ra rb [m]."""
        rows = [np.hstack([pl[:-1], pl[1:], r[:-1, None], r[1:, None]]) for pl, r in zip(self.polylines_mm, self.radii_mm)]
        return np.ascontiguousarray(np.vstack(rows) * MM)


@dataclass
class Catheter:
    """Guiding catheter: a tube of inner diameter `inner_diameter_mm` along `path_mm` (k, 2|3) from its
    hub to its tip at the ostium (the last point); 2D paths lie in the plane z = 0. mu_s, mu_k: friction
    of the wire against its wall (None: the wire's own coefficients)."""

    path_mm: np.ndarray
    inner_diameter_mm: float = 1.8
    mu_s: float | None = None
    mu_k: float | None = None

    def __post_init__(self) -> None:
        p = np.asarray(self.path_mm, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] not in (2, 3) or p.shape[0] < 2:
            raise ValueError(f"path_mm: expected a (k >= 2, 2|3) array, got shape {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValueError("path_mm: must be finite")
        if p.shape[1] == 2:
            p = np.hstack([p, np.zeros((p.shape[0], 1))])
        keep = np.r_[True, np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9]
        p = p[keep]
        if p.shape[0] < 2:
            raise ValueError("path_mm: all points coincide")
        if not (np.isfinite(self.inner_diameter_mm) and self.inner_diameter_mm > 0):
            raise ValueError(f"inner_diameter_mm: must be positive, got {self.inner_diameter_mm}")
        if (self.mu_s is None) != (self.mu_k is None):
            raise ValueError("mu_k: give both catheter friction coefficients or neither")
        if self.mu_s is not None and not (0 <= self.mu_k <= self.mu_s and np.isfinite(self.mu_s)):
            raise ValueError(f"mu_k: need 0 <= mu_k <= mu_s, got mu_s={self.mu_s}, mu_k={self.mu_k}")
        self.path_mm = p

    @property
    def length_mm(self) -> float:
        return float(np.linalg.norm(np.diff(self.path_mm, axis=0), axis=1).sum())

    def extended(self, min_length_mm: float) -> "Catheter":
        """The same catheter continued straight back beyond its first point to at least min_length_mm."""
        short = min_length_mm - self.length_mm
        if short <= 0:
            return self
        d = self.path_mm[1] - self.path_mm[0]
        d /= np.linalg.norm(d)
        start = self.path_mm[0] - d * short
        return Catheter(np.vstack([start, self.path_mm]), self.inner_diameter_mm, self.mu_s, self.mu_k)

    def segments_si(self) -> np.ndarray:
        r = 0.5 * self.inner_diameter_mm
        p = self.path_mm
        k = p.shape[0] - 1
        return np.ascontiguousarray(np.hstack([p[:-1], p[1:], np.full((k, 1), r), np.full((k, 1), r)]) * MM)

    def points_at(self, s_mm: np.ndarray) -> np.ndarray:
        """Points at arc lengths s_mm from the first point, extrapolated straight beyond both ends."""
        return points_at(self.path_mm, s_mm, extrapolate=True)
