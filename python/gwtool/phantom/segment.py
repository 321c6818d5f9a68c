"""Lumen segmentation of a phantom photo, angiogram-like image or mask: the method choice and the threshold method.

`segment_lumen` picks the method: `threshold` (below) for clean two-level images such as masks and
rendered or evenly lit phantom photos, `vesselness` (segment_vesselness.py) for real images. `auto`
uses vesselness for images with a field of view (circular or vignetted), when a vessel size prior
is given, or when the threshold finds no vessel; otherwise threshold, which is the more accurate
on two-level images (benchmarks/import_quality.py measures both).

Threshold pipeline: pick the colour channel with the best vessel/background separation, decide the
polarity (vessels darker or brighter than the background), divide out the uneven illumination
with a background estimated by normalised convolution over non-vessel pixels, hysteresis
threshold at Otsu's level (an adaptive threshold, since the background is flattened), clean up
(opening, small objects, hole filling for reflections, smoothing) and keep the connected tree
containing the entry.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage as ndi
from scipy.stats import skew
from skimage.filters import apply_hysteresis_threshold, threshold_otsu
from skimage.morphology import remove_small_holes, remove_small_objects

from gwtool.errors import GwtoolError
from gwtool.phantom.fov import field_of_view, wide_blur
from gwtool.phantom.segment_vesselness import segment_vessels
from gwtool.phantom.segmentation import Segmentation, SegmentParams, keep_entry_tree


WORK_SIDE = 1024  # illumination is smooth: estimate it on at most this many px a side


def _otsu(x: np.ndarray) -> float:
    return float(threshold_otsu(x))


def _polarity(g: np.ndarray, sigma: float) -> str:
    """Vessels are the minority, thin structures: the residual from a large blur is skewed toward them."""
    d = g - wide_blur(g, sigma)
    return "dark" if skew(d.ravel()) < 0 else "bright"


def _closing_background(g: np.ndarray, frac: float) -> np.ndarray:
    """Background under thin dark structures: a grey closing wider than any vessel, then blurred.

    Broad dark regions (vignetting, shadows) survive the closing and so stay background.
    """
    h, w = g.shape
    r_full = max(8.0, frac * max(h, w))
    f = max(1, int(r_full // 8))  # work where the closing disc is ~8 px: its cost grows with the disc area
    small = cv2.resize(g, (max(1, w // f), max(1, h // f)), interpolation=cv2.INTER_AREA) if f > 1 else g
    r = max(2, int(round(r_full / f)))
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    bg = cv2.GaussianBlur(cv2.morphologyEx(small, cv2.MORPH_CLOSE, k, borderType=cv2.BORDER_REFLECT), (0, 0), r / 2)
    return cv2.resize(bg, (w, h), interpolation=cv2.INTER_LINEAR) if f > 1 else bg


def _background(g: np.ndarray, sigma: float, closing_frac: float) -> np.ndarray:
    """Illumination under dark vessels, so that 1 - image / background is the vessel contrast in [0, 1].

    The first vessel estimate comes from a closing (a black top-hat); the background is then
    re-estimated by normalised convolution over the non-vessel pixels, twice.
    """
    bg = np.maximum(_closing_background(g, closing_frac), 1e-3)
    for _ in range(2):
        s = np.clip(1.0 - g / bg, 0.0, 1.0)
        if s.max() - s.min() < 1e-6:
            return bg
        fg = s > _otsu(s)
        w = (~cv2.dilate(fg.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)).astype(np.float32)
        num, den = wide_blur(g * w, sigma), wide_blur(w, sigma)
        fill = float(np.median(g[w > 0])) if w.any() else 1.0
        bg = np.maximum(np.where(den > 1e-3, num / np.maximum(den, 1e-3), fill), 1e-3)
    return bg


def _separation(s: np.ndarray) -> float:
    """Otsu's between-class variance over total variance (1 = perfectly two-valued)."""
    t = _otsu(s)
    a, b = s[s <= t], s[s > t]
    if a.size == 0 or b.size == 0:
        return 0.0
    wa, wb = a.size / s.size, b.size / s.size
    return float(wa * wb * (a.mean() - b.mean()) ** 2 / max(s.var(), 1e-12))


METHODS = ("auto", "threshold", "vesselness")


def segment_lumen(image: np.ndarray, entry_px: tuple[float, float] | None = None,
                  params: SegmentParams | None = None, path: object = None) -> Segmentation:
    """Binary lumen of the vessel tree containing `entry_px` (or the largest tree) in `image` (float [0,1])."""
    p = params or SegmentParams()
    if p.polarity not in ("auto", "dark", "bright"):
        raise GwtoolError(f"polarity must be auto, dark or bright, not {p.polarity!r}", path)
    if p.method not in METHODS:
        raise GwtoolError(f"method must be {', '.join(METHODS)}, not {p.method!r}", path)
    if float(np.nanmax(image) - np.nanmin(image)) < 0.02:
        raise GwtoolError("image is empty or uniform (no contrast)", path)
    if p.method == "vesselness":
        return segment_vessels(image, entry_px, p, path)
    if p.method == "auto":
        grey = image if image.ndim == 2 else image.mean(axis=2)
        if p.radius_px is not None or field_of_view(grey) is not None:
            return segment_vessels(image, entry_px, p, path)
    try:
        return segment_threshold(image, entry_px, p, path)
    except GwtoolError as exc:
        if p.method == "threshold" or "no vessel found" not in str(exc):
            raise
        try:
            seg = segment_vessels(image, entry_px, p, path)
        except GwtoolError:
            raise exc from None
        seg.notes.append("the threshold method found no vessel: segmented by vesselness")
        return seg


def segment_threshold(image: np.ndarray, entry_px, p: SegmentParams, path: object) -> Segmentation:
    """The threshold pipeline of the module docstring."""
    h, w = image.shape[:2]
    # Illumination, polarity and channel are decided on a working copy of at most WORK_SIDE px.
    f = max(1, int(np.ceil(max(h, w) / WORK_SIDE)))
    def work(x: np.ndarray) -> np.ndarray:
        return cv2.resize(x, (w // f, h // f), interpolation=cv2.INTER_AREA) if f > 1 else x

    sigma_bg = max(8.0, p.background_sigma_frac * max(h, w) / f)
    channels = {"grey": image if image.ndim == 2 else image @ np.array([0.299, 0.587, 0.114], np.float32)}
    if image.ndim == 3:
        channels.update({"red": image[..., 0], "green": image[..., 1], "blue": image[..., 2]})
    best = None
    for name, ch in channels.items():
        ch = np.ascontiguousarray(ch, np.float32)
        g = cv2.GaussianBlur(work(ch), (0, 0), max(0.5, p.smooth_sigma_px / f))
        pol = _polarity(g, sigma_bg) if p.polarity == "auto" else p.polarity
        o = g if pol == "dark" else 1.0 - g
        bg = _background(o, sigma_bg, p.closing_frac)
        s = np.clip(1.0 - o / bg, 0.0, 1.0)
        if s.max() - s.min() < 1e-6:
            continue
        sep = _separation(s)
        if best is None or sep > best[0]:
            best = (sep, name, pol, bg, ch)
    if best is None:
        raise GwtoolError("no vessel found (no contrast after illumination correction)", path)
    _, channel, polarity, bg, ch = best
    g = cv2.GaussianBlur(ch, (0, 0), p.smooth_sigma_px)
    o = g if polarity == "dark" else 1.0 - g
    if f > 1:
        bg = cv2.resize(bg, (w, h), interpolation=cv2.INTER_LINEAR)
    s = np.clip(1.0 - o / bg, 0.0, 1.0)
    # Half-way between the background and vessel levels (Otsu classes): an unbiased edge for blurred walls.
    t0 = _otsu(s)
    lo_level, hi_level = float(np.median(s[s < t0])), float(np.median(s[s >= t0]))
    t = 0.5 * (lo_level + hi_level)
    mask = apply_hysteresis_threshold(s, lo_level + p.hysteresis_low * (t - lo_level), t)
    mask = ndi.binary_opening(mask, structure=np.ones((3, 3), bool))
    mask = remove_small_objects(mask, max_size=p.min_object_px)
    mask = remove_small_holes(mask, max_size=max(64, int(p.max_hole_frac * h * w)))
    mask = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), 1.0) > 0.5
    return keep_entry_tree(mask, entry_px, p, path, polarity=polarity, channel=channel)
