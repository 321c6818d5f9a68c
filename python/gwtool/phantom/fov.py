"""Field of view of circular or vignetted images (fundus cameras, image intensifiers, endoscopes).

The field is the bright, solid region surrounded by a dark, border-connected surround; outside it
nothing is imaged, so vessel filters must not respond to its rim. `extend_outside` fills the
surround with a smooth continuation of the image inside, which removes the rim's step edge.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage as ndi
from skimage.filters import threshold_otsu
from skimage.measure import regionprops


@dataclass
class FovParams:
    """A field of view is accepted only when it is clearly one: solid, large, with a dark surround."""

    min_fraction: float = 0.2  # of the image area
    max_fraction: float = 0.97  # above this the surround is just dark corners (vignetting)
    min_solidity: float = 0.9  # area / convex hull area: a disc or a rectangle with a notch
    max_surround_ratio: float = 0.25  # surround median brightness / field median brightness
    margin_frac: float = 0.01  # the rim band (darkened by the optics) left out, as a fraction of the side


def wide_blur(x: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blur computed on a copy shrunk by ~sigma/4 (the result is that smooth)."""
    q = max(1, int(sigma // 4))
    if q == 1:
        return cv2.GaussianBlur(x, (0, 0), sigma)
    h, w = x.shape
    small = cv2.resize(x, (max(1, w // q), max(1, h // q)), interpolation=cv2.INTER_AREA)
    return cv2.resize(cv2.GaussianBlur(small, (0, 0), sigma / q), (w, h), interpolation=cv2.INTER_LINEAR)


def field_of_view(grey: np.ndarray, p: FovParams | None = None) -> np.ndarray | None:
    """Boolean field of view (already shrunk by the rim margin), or None when the whole image is imaged."""
    p = p or FovParams()
    g = np.nan_to_num(np.asarray(grey, np.float32))
    h, w = g.shape
    b = wide_blur(g, max(h, w) / 200)
    if float(b.max() - b.min()) < 1e-6:
        return None
    bright = b > 0.5 * threshold_otsu(b)
    labels, n = ndi.label(bright)
    if n == 0:
        return None
    field = ndi.binary_fill_holes(labels == int(np.argmax(np.bincount(labels.ravel())[1:])) + 1)
    frac = float(field.mean())
    if not p.min_fraction < frac < p.max_fraction:
        return None
    if regionprops(field.astype(np.uint8))[0].solidity < p.min_solidity:
        return None
    if float(np.median(b[~field])) > p.max_surround_ratio * float(np.median(b[field])):
        return None
    m = max(2, int(round(p.margin_frac * max(h, w))))
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * m + 1, 2 * m + 1))
    return cv2.erode(field.astype(np.uint8), k).astype(bool)


def extend_outside(g: np.ndarray, fov: np.ndarray, sigmas: tuple[float, ...]) -> np.ndarray:
    """`g` inside the field; outside, normalised convolutions of the inside at growing scales (a smooth fill)."""
    out = g.astype(np.float32).copy()
    inside = fov.astype(np.float32)
    todo = ~fov
    for s in sigmas:
        num, den = wide_blur(g * inside, s), wide_blur(inside, s)
        ok = todo & (den > 1e-3)
        out[ok] = num[ok] / den[ok]
        todo &= ~ok
    if todo.any():
        out[todo] = float(np.median(g[fov]))
    return out
