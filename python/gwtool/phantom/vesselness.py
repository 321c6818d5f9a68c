"""Multi-scale Hessian vesselness (Frangi et al. 1998) and its ridge lines, for dark or bright vessels.

At scale sigma the scale-normalised Hessian sigma^2 H of the image has eigenvalues |l1| <= |l2|;
a tube has |l1| << |l2| (Frangi's blobness ratio R_B = l1 / l2, eq. 15) and a strong second
eigenvalue, positive across a dark vessel and negative across a bright one. The response
R = exp(-R_B^2 / 2 beta^2) * sqrt(l1^2 + l2^2) is in units of image contrast (a vessel of relative
contrast c and radius r answers ~0.48 c at sigma ~ 0.8 r), so thresholds can be set against
the noise. Centrelines are the ridge of R across the vessel (non-maximum suppression along the
eigenvector of l2), kept by hysteresis: the halo that large scales put around thin vessels is not
a ridge, so it never becomes vessel. Large scales are computed on shrunk copies (the Hessian there
is that smooth).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage as ndi
from skimage.feature import hessian_matrix

from gwtool.phantom.fov import wide_blur

SIGMA_PER_RADIUS = 0.8  # scale of the strongest response to a tube of radius r (box-like profile)
RESPONSE_PER_CONTRAST = 0.48  # normalised Hessian response of a matched tube per unit contrast
NOISE_PER_SIGMA = 0.4  # rms of the normalised Hessian of white noise of unit std, times sigma
MIN_SIGMA = 1.05  # skimage's Gaussian derivatives switch to a 100-sigma kernel at sigma <= 1


@dataclass
class VesselnessParams:
    """Scales and thresholds of the filter; radii in px of the working image."""

    radius_px: tuple[float, float] = (1.0, 8.0)  # expected vessel radii (from --scale and --vessel-mm)
    scale_ratio: float = 1.4  # between successive scales
    beta: float = 0.5  # Frangi's blobness sensitivity
    high_frac: float = 0.25  # seed ridges: response above this fraction of the 99.5 % level ...
    low_frac: float = 0.1  # ... grown along ridges down to this fraction
    high_snr: float = 4.0  # and at least this many noise levels (at the pixel's scale)
    low_snr: float = 2.0
    min_contrast: float = 0.02  # relative contrast below which nothing is a vessel


@dataclass
class Ridges:
    """Vesselness of one polarity: response R, best scale index, ridge normal (rows, cols)."""

    response: np.ndarray
    scale_index: np.ndarray
    normal_r: np.ndarray
    normal_c: np.ndarray


def scales(p: VesselnessParams) -> np.ndarray:
    """Hessian scales (px) covering the radius range, at least MIN_SIGMA."""
    lo, hi = p.radius_px
    k = max(2, int(np.ceil(np.log(max(hi / lo, 1.0 + 1e-6)) / np.log(p.scale_ratio))) + 1)
    return np.unique(np.round(np.maximum(np.geomspace(lo, hi, k) * SIGMA_PER_RADIUS, MIN_SIGMA), 2))


def _hessian_eig(x: np.ndarray, s: float):
    """Eigenvalues (l1, l2, |l1| <= |l2|) of the normalised Hessian and the unit eigenvector of l2."""
    hrr, hrc, hcc = (h * s * s for h in hessian_matrix(x, s, mode="reflect", use_gaussian_derivatives=True))
    root = np.sqrt((hrr - hcc) ** 2 + 4 * hrc ** 2)
    a, b = 0.5 * (hrr + hcc + root), 0.5 * (hrr + hcc - root)
    a_big = np.abs(a) >= np.abs(b)
    l2, l1 = np.where(a_big, a, b), np.where(a_big, b, a)
    vr, vc = hrc, l2 - hrr
    flat = np.abs(vr) + np.abs(vc) < 1e-12  # diagonal Hessian: the axis of the larger curvature
    row_axis = np.abs(hrr) >= np.abs(hcc)
    vr, vc = np.where(flat, row_axis * 1.0, vr), np.where(flat, ~row_axis * 1.0, vc)
    norm = np.sqrt(vr ** 2 + vc ** 2)
    return l1, l2, vr / norm, vc / norm


def ridge_responses(n: np.ndarray, p: VesselnessParams) -> dict[str, Ridges]:
    """Max-over-scales vesselness of `n` (relative contrast, 0 = background) for dark and bright vessels."""
    h, w = n.shape
    sig = scales(p)
    out = {pol: Ridges(np.zeros((h, w), np.float32), np.zeros((h, w), np.int16),
                       np.zeros((h, w), np.float32), np.zeros((h, w), np.float32)) for pol in ("dark", "bright")}
    for i, s in enumerate(sig):
        q = max(1, int(s // 2))
        x = cv2.resize(n, (max(1, w // q), max(1, h // q)), interpolation=cv2.INTER_AREA) if q > 1 else n
        l1, l2, vr, vc = _hessian_eig(x, s / q)
        r0 = np.exp(-(l1 / np.maximum(np.abs(l2), 1e-12)) ** 2 / (2 * p.beta ** 2)) * np.sqrt(l1 ** 2 + l2 ** 2)
        up = (lambda a, m=cv2.INTER_LINEAR: cv2.resize(a.astype(np.float32), (w, h), interpolation=m)) if q > 1 else \
            (lambda a, m=None: a.astype(np.float32))
        vr, vc = up(vr, cv2.INTER_NEAREST), up(vc, cv2.INTER_NEAREST)
        for pol, sign in (("dark", l2 > 0), ("bright", l2 < 0)):
            r = up(r0 * sign)
            o = out[pol]
            better = r > o.response
            o.response[better], o.scale_index[better] = r[better], i
            o.normal_r[better], o.normal_c[better] = vr[better], vc[better]
    return out


def noise_level(n: np.ndarray, where: np.ndarray) -> np.ndarray:
    """Local robust std of the pixel noise of `n` (median absolute deviation from a 3x3 median, in windows).

    Relative contrast divides by the illumination, so a dim corner of an unevenly lit image is
    noisier than its bright centre: the noise is measured locally (Gaussian-weighted windows of a
    tenth of the image side) and never below a tenth of its global level.
    """
    res = np.abs(n - cv2.medianBlur(n.astype(np.float32), 3)).astype(np.float32)
    if not where.any():
        return np.zeros_like(res)
    glob = float(1.4826 * np.median(res[where]))
    # windows average |res| (a median per window would be costly); for Gaussian noise of std sigma,
    # mean |res| = 0.7979 sigma (median |res| = 0.6745 sigma, the global estimate's 1.4826 = 1 / 0.6745)
    w = where.astype(np.float32)
    side = max(n.shape) / 10.0
    local = wide_blur(res * w, side) / np.maximum(wide_blur(w, side), 1e-6)
    return np.maximum(1.4826 * 0.6745 / 0.7979 * local, 0.1 * glob).astype(np.float32)


def centrelines(rid: Ridges, p: VesselnessParams, where: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """Ridge pixels of the response kept by hysteresis (8-connected ridges holding a seed)."""
    h, w = rid.response.shape
    R = rid.response * where
    rr, cc = np.mgrid[0:h, 0:w].astype(np.float32)
    ahead = ndi.map_coordinates(R, [rr + rid.normal_r, cc + rid.normal_c], order=1, mode="nearest")
    behind = ndi.map_coordinates(R, [rr - rid.normal_r, cc - rid.normal_c], order=1, mode="nearest")
    ridge = (R >= ahead) & (R >= behind) & (R > 0)
    level = float(np.percentile(R[where], 99.5)) if where.any() else 0.0
    noise_r = NOISE_PER_SIGMA * noise / scales(p)[rid.scale_index]
    floor = RESPONSE_PER_CONTRAST * p.min_contrast
    hi = np.maximum.reduce([np.full_like(R, p.high_frac * level), p.high_snr * noise_r, np.full_like(R, floor)])
    lo = np.maximum.reduce([np.full_like(R, p.low_frac * level), p.low_snr * noise_r, np.full_like(R, floor)])
    cand = ridge & (R >= lo)
    labels, k = ndi.label(cand, structure=np.ones((3, 3), bool))
    seeded = np.zeros(k + 1, bool)
    seeded[np.unique(labels[cand & (R >= hi)])] = True
    seeded[0] = False
    return seeded[labels]
