"""Polylines as point arrays (k, d): arc length, points at arc positions and resampling, defined once.

Linear interpolation along the cumulative chord length (the polylines are centrelines sampled
densely enough that chords and arcs agree); every dimension is interpolated independently.
"""

from __future__ import annotations

import numpy as np


def arc_length(points: np.ndarray) -> np.ndarray:
    """Cumulative length (k,) from the first point: 0, |p1 - p0|, ..."""
    p = np.asarray(points, dtype=float)
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])


def points_at(points: np.ndarray, s, arc: np.ndarray | None = None, extrapolate: bool = False) -> np.ndarray:
    """Points (m, d) at arc positions `s` (m,) along the polyline: clamped to its ends, or with `extrapolate`
    continued straight along the first and last segments (a wire laid beyond a catheter's ends)."""
    p = np.asarray(points, dtype=float)
    arc = arc_length(p) if arc is None else arc
    s = np.atleast_1d(np.asarray(s, dtype=float))
    if not extrapolate:
        return np.column_stack([np.interp(s, arc, p[:, k]) for k in range(p.shape[1])])
    i = np.clip(np.searchsorted(arc, s, side="right") - 1, 0, len(p) - 2)
    t = (s - arc[i]) / (arc[i + 1] - arc[i])
    return p[i] + t[:, None] * (p[i + 1] - p[i])


def resample_even(points: np.ndarray, step: float) -> np.ndarray:
    """About every `step` along the polyline, evenly spaced, both ends kept (two points when shorter than `step`)."""
    p = np.asarray(points, dtype=float)
    arc = arc_length(p)
    if arc[-1] <= step:
        return p[[0, -1]] if len(p) > 1 else p
    return points_at(p, np.linspace(0.0, arc[-1], max(2, int(round(arc[-1] / step)) + 1)), arc)


def resample_from_start(points: np.ndarray, step: float, include_end: bool = False) -> np.ndarray:
    """A point every `step` from the first one; the last point only if it falls on the grid (`include_end`)."""
    p = np.asarray(points, dtype=float)
    arc = arc_length(p)
    return points_at(p, np.arange(0.0, arc[-1] + (1e-9 if include_end else 0.0), step), arc)
