"""Lumen segmentation of real vessel images (photos of phantoms, fundus photos, X-ray angiograms) by vesselness.

Steps, each named in its errors: field of view (circular/vignetted images) -> relative contrast
(the image over its large-scale illumination, the surround filled smoothly) -> channel and
polarity (the colour channel and vessel polarity whose vesselness answers most strongly) ->
centrelines (ridges of the multi-scale vesselness, hysteresis) -> lumen (each pixel near a
centreline is lumen when its contrast is at least half that of its centreline: the full width at
half maximum, unbiased for blurred walls) -> the tree holding the entry.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage as ndi
from skimage.morphology import remove_small_holes, remove_small_objects

from gwtool.errors import GwtoolError
from gwtool.phantom.fov import extend_outside, field_of_view, wide_blur
from gwtool.phantom.segmentation import SegmentParams, keep_entry_tree
from gwtool.phantom.vesselness import (
    NOISE_PER_SIGMA,
    SIGMA_PER_RADIUS,
    VesselnessParams,
    centrelines,
    noise_level,
    ridge_responses,
    scales,
)

WORK_SIDE = 2048  # larger images are segmented on a copy of this size (vessels are wider than 2 px there)
PICK_SIDE = 512  # channel and polarity are decided on a copy of at most this size
HINT = "try --polarity dark|bright, --vessel-mm MIN,MAX with --scale, or --roi X,Y,W,H around the vessels"


def default_radius_px(shape: tuple[int, int]) -> tuple[float, float]:
    """Without a size prior: 1 px to 1/40 of the larger side (phantom channels, angiograms, fundus vessels)."""
    return 1.0, max(2.0, max(shape) / 40.0)


def relative_contrast(g: np.ndarray, fov: np.ndarray | None) -> np.ndarray:
    """g / illumination - 1 (0 = background, -0.3 = a vessel 30 % darker), the surround filled smoothly."""
    side = max(g.shape)
    if fov is not None:
        g = extend_outside(g, fov, (4.0, side / 50, side / 10))
    bg = wide_blur(g, side / 12)
    return (g / np.maximum(bg, 1e-3) - 1.0).astype(np.float32)


def _channels(image: np.ndarray) -> dict[str, np.ndarray]:
    if image.ndim == 2:
        return {"grey": np.ascontiguousarray(image, np.float32)}
    out = {"grey": np.ascontiguousarray(image @ np.array([0.299, 0.587, 0.114], np.float32))}
    out.update({n: np.ascontiguousarray(image[..., k], np.float32) for k, n in enumerate(("red", "green", "blue"))})
    return out


def _shrink(x: np.ndarray, f: float) -> np.ndarray:
    if f <= 1:
        return x
    h, w = x.shape[:2]
    return cv2.resize(x, (max(1, int(round(w / f))), max(1, int(round(h / f)))), interpolation=cv2.INTER_AREA)


def pick_channel_and_polarity(channels: dict[str, np.ndarray], fov: np.ndarray | None, p: VesselnessParams,
                              polarity: str) -> tuple[str, str]:
    """The channel and polarity whose significant vesselness has the highest 99.5 % level (on a small copy).

    Significant: above the seed level over the local noise; a dim corner's amplified noise would
    otherwise outvote the vessels in a noisy, unevenly lit image."""
    f = max(1.0, max(next(iter(channels.values())).shape) / PICK_SIDE)
    lo, hi = p.radius_px
    small_p = VesselnessParams(radius_px=(max(1.0, lo / f), max(1.5, hi / f)), scale_ratio=2.0)
    best = None
    for name, ch in channels.items():
        small = _shrink(ch, f)
        fs = None if fov is None else cv2.resize(fov.astype(np.uint8), small.shape[::-1], interpolation=cv2.INTER_NEAREST) > 0
        n = relative_contrast(small, fs)
        rid = ridge_responses(n, small_p)
        where = np.ones(small.shape, bool) if fs is None else fs
        noise = np.maximum(noise_level(n, where), 1e-6)
        for pol in ("dark", "bright") if polarity == "auto" else (polarity,):
            r = rid[pol].response
            significant = r >= small_p.high_snr * NOISE_PER_SIGMA * noise / scales(small_p)[rid[pol].scale_index]
            level = float(np.percentile(np.where(significant, r, 0.0)[where], 99.5))
            if best is None or level > best[0]:
                best = (level, name, pol)
    return best[1], best[2]


def lumen_from_centrelines(s: np.ndarray, cl: np.ndarray, radius_of_cl: np.ndarray, where: np.ndarray,
                           noise: np.ndarray) -> np.ndarray:
    """Pixels within reach of a centreline whose contrast is at least half that of their nearest centreline point.

    `s` is the contrast, positive in vessels and clipped at 0 (the background's halo of the
    illumination estimate then stays 0). It is read at a smoothing of 0.25 r for a vessel of radius
    r: a box profile blurred by a Gaussian of sigma 0.25 r keeps its half-maximum at r (the centre
    still reaches erf(2.83) = 100 % of the plateau; more smoothing would widen vessels the camera
    already blurred), while white noise of std e falls to e / (2 sqrt(pi) 0.25 r), so wide vessels
    in noisy images stay whole. Centreline pixels are dropped first where their contrast is under 3
    such noise levels, or under half that of the strongest centreline within a few radii (the ridge
    running on past a vessel's end, noise ridges touching it).
    """
    radii = np.unique(radius_of_cl[cl]) if cl.any() else np.array([1.0])
    sig = {float(r): max(0.7, 0.25 * float(r)) for r in radii}
    blurred = {r: cv2.GaussianBlur(s, (0, 0), sg) for r, sg in sig.items()}
    r_map = np.where(cl, radius_of_cl, 0.0)
    s_cl = np.zeros_like(s)
    for r, b in blurred.items():
        at = cl & (r_map == r)
        s_cl[at] = np.where(b[at] >= 3.0 * noise[at] / (2.0 * np.sqrt(np.pi) * sig[r]), b[at], 0.0)
    cl = cl & (s_cl > 0)
    reach = int(np.ceil(2.0 * float(radius_of_cl[cl].max(initial=1.0)))) + 1
    strongest = ndi.maximum_filter(s_cl, size=2 * reach + 1)
    cl = cl & (s_cl >= 0.5 * strongest)
    dist, (iy, ix) = ndi.distance_transform_edt(~cl, return_indices=True)
    c_loc, r_loc = s_cl[iy, ix], r_map[iy, ix]
    s_here = np.zeros_like(s)
    for r, b in blurred.items():
        at = r_loc == r
        s_here[at] = b[at]
    mask = (s_here >= 0.5 * c_loc) & (c_loc > 0) & (dist <= 2.0 * r_loc + 2.0) & where
    labels, _ = ndi.label(mask, structure=np.ones((3, 3), bool))
    keep = np.unique(labels[cl & mask])
    return np.isin(labels, keep[keep > 0])


def segment_vessels(image: np.ndarray, entry_px=None, params=None, path: object = None):
    """Binary lumen of the vessel tree containing `entry_px` (or the most vessel-like tree) in `image`."""
    sp = params or SegmentParams()
    h, w = image.shape[:2]
    f = max(1.0, max(h, w) / WORK_SIDE)
    work = _shrink(np.nan_to_num(image.astype(np.float32)), f)
    r_lo, r_hi = sp.radius_px if sp.radius_px is not None else default_radius_px((h, w))
    vp = VesselnessParams(radius_px=(max(1.0, r_lo / f), max(1.5, r_hi / f)))
    channels = _channels(work)
    fov = field_of_view(channels["grey"])
    channel, polarity = pick_channel_and_polarity(channels, fov, vp, sp.polarity)
    n = relative_contrast(channels[channel], fov)
    where = np.ones(n.shape, bool) if fov is None else fov
    rid = ridge_responses(n, vp)[polarity]
    noise = noise_level(n, where)
    cl = remove_small_objects(centrelines(rid, vp, where, noise), max_size=5, connectivity=2)
    if not cl.any():
        raise GwtoolError(f"vesselness step found no {polarity} vessel-like structure; {HINT}", path)
    radius = (scales(vp) / SIGMA_PER_RADIUS)[rid.scale_index]
    mask = lumen_from_centrelines(np.clip(-n if polarity == "dark" else n, 0.0, None), cl, radius, where, noise)
    mask = ndi.binary_opening(mask, structure=np.ones((3, 3), bool))
    mask = remove_small_objects(mask, max_size=sp.min_object_px)
    mask = remove_small_holes(mask, max_size=max(64, int(sp.max_hole_frac * mask.size)))
    if f > 1:
        mask = cv2.resize(mask.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR) > 0.5
        where = cv2.resize(where.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST) > 0
    mask = (cv2.GaussianBlur(mask.astype(np.float32), (0, 0), 1.0) > 0.5) & where
    if not mask.any():
        raise GwtoolError(f"lumen step: the vessel centrelines have no lumen at half their contrast; {HINT}", path)
    seg = keep_entry_tree(mask, entry_px, sp, path, polarity=polarity, channel=channel)
    seg.method, seg.fov = "vesselness", (None if fov is None else where)
    if fov is not None:
        seg.notes.append(f"field of view found ({100 * where.mean():.0f} % of the image); nothing outside it is used")
    return seg
