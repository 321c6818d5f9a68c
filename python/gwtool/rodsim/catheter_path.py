"""The guiding catheter's centreline as a 3D curve: built from straight runs and circular arcs listed
from the catheter tip towards the hub (or taken from points), placed so that the tip sits at a
phantom's ostium, and measured (arc length, curvature, total turning angle).

Local frame of a path description: the catheter tip at the origin pointing along +x (into the
vessel), +z "up" (out of a 2D phantom's plane, towards the camera), +y completing the right-handed
frame. Walking from the tip towards the hub, an arc of radius R turns the path by its angle towards
the direction `toward` (a local vector, taken perpendicular to the path there). A dense polyline
(arcs sampled every `max_turn_deg`) is what the simulator's tube contact and the wire's
discretisation use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

MAX_TURN_DEG = 2.0  # arcs sampled at most this turning per polyline segment


@dataclass(frozen=True)
class Straight:
    """A straight run of the catheter [mm]."""

    length_mm: float


@dataclass(frozen=True)
class Arc:
    """A circular bend: radius [mm], turning angle [deg], towards a local direction (x, y, z)."""

    radius_mm: float
    angle_deg: float
    toward: tuple[float, float, float]


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues rotation of v about the unit axis by angle [rad]."""
    c, s = math.cos(angle), math.sin(angle)
    return v * c + np.cross(axis, v) * s + axis * np.dot(axis, v) * (1.0 - c)


def build_local(pieces: Sequence[Straight | Arc], max_turn_deg: float = MAX_TURN_DEG) -> np.ndarray:
    """The polyline (k, 3) of a path description in its local frame, ordered from the hub to the tip
    (the last point is the origin, the last segment points along +x)."""
    p = np.zeros(3)
    back = np.array([-1.0, 0.0, 0.0])  # walking direction, from the tip towards the hub
    pts = [p.copy()]
    for i, piece in enumerate(pieces):
        if isinstance(piece, Straight):
            p = p + back * float(piece.length_mm)
            pts.append(p.copy())
            continue
        toward = np.asarray(piece.toward, dtype=float)
        n = toward - np.dot(toward, back) * back
        if np.linalg.norm(n) < 1e-6 * max(np.linalg.norm(toward), 1e-12):
            raise ValueError(f"segments.{i}.toward: must not be parallel to the path there ({np.round(back, 3).tolist()})")
        n /= np.linalg.norm(n)
        axis = np.cross(back, n)  # rotating `back` about it turns the path towards n
        total = math.radians(float(piece.angle_deg))
        steps = max(1, int(math.ceil(math.degrees(total) / max_turn_deg - 1e-9)))
        centre = p + n * float(piece.radius_mm)
        r0 = p - centre
        for k in range(1, steps + 1):
            a = total * k / steps
            pts.append(centre + _rotate(r0, axis, a))
        p = pts[-1].copy()
        back = _rotate(back, axis, total)
    return np.asarray(pts[::-1], dtype=float)


def local_from_points(points_mm: np.ndarray) -> np.ndarray:
    """Points ordered from the hub to the tip, moved rigidly into the local frame (tip at the origin,
    last segment along +x; the rotation is the smallest that does it, so "up" stays up)."""
    p = np.asarray(points_mm, dtype=float)
    p = p - p[-1]
    d = p[-1] - p[-2]
    d /= np.linalg.norm(d)
    return p @ rotation_onto(d, np.array([1.0, 0.0, 0.0])).T


def rotation_onto(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation matrix taking unit vector a onto unit vector b."""
    v = np.cross(a, b)
    c = float(np.dot(a, b))
    if np.linalg.norm(v) < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.cross(a, [0.0, 0.0, 1.0] if abs(a[2]) < 0.9 else [0.0, 1.0, 0.0])
        perp /= np.linalg.norm(perp)
        return 2.0 * np.outer(perp, perp) - np.eye(3)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


def place(local: np.ndarray, ostium_mm: Sequence[float], direction: Sequence[float], up: Sequence[float]) -> np.ndarray:
    """World polyline of a local path: origin to the ostium, +x to `direction`, +z towards `up`."""
    x = np.asarray(direction, dtype=float)
    x /= np.linalg.norm(x)
    u = np.asarray(up, dtype=float)
    z = u - np.dot(u, x) * x
    if np.linalg.norm(z) < 1e-9:
        raise ValueError("up: must not be parallel to the entry direction")
    z /= np.linalg.norm(z)
    y = np.cross(z, x)
    rot = np.column_stack([x, y, z])
    return np.asarray(local, dtype=float) @ rot.T + np.asarray(ostium_mm, dtype=float)


def curvature(path_mm: np.ndarray) -> np.ndarray:
    """Curvature [1/mm] at each polyline point: the turning angle there over the shorter adjacent segment
    (0 at the ends), exact for a sampled circular arc."""
    p = np.asarray(path_mm, dtype=float)
    seg = np.diff(p, axis=0)
    length = np.linalg.norm(seg, axis=1)
    t = seg / length[:, None]
    kappa = np.zeros(len(p))
    if len(p) > 2:
        cosang = np.clip(np.sum(t[1:] * t[:-1], axis=1), -1.0, 1.0)
        kappa[1:-1] = np.arccos(cosang) / np.minimum(length[1:], length[:-1])
    return kappa


def total_turning(path_mm: np.ndarray) -> float:
    """Total turning angle of the polyline [rad] (the Theta of the capstan exp(mu Theta))."""
    p = np.asarray(path_mm, dtype=float)
    t = np.diff(p, axis=0)
    t /= np.linalg.norm(t, axis=1)[:, None]
    return float(np.sum(np.arccos(np.clip(np.sum(t[1:] * t[:-1], axis=1), -1.0, 1.0))))
