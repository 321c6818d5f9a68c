"""Lumen segmentation of a phantom photo, angiogram-like image or mask.

Pipeline: pick the colour channel with the best vessel/background separation, decide the
polarity (vessels darker or brighter than the background), divide out the uneven illumination
with a background estimated by normalised convolution over non-vessel pixels, hysteresis
threshold at Otsu's level (an adaptive threshold, since the background is flattened), clean up
(opening, small objects, hole filling for reflections, smoothing) and keep the connected tree
containing the entry.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy import ndimage as ndi
from scipy.stats import skew
from skimage.filters import apply_hysteresis_threshold, threshold_otsu
from skimage.morphology import remove_small_holes, remove_small_objects, skeletonize

from gwtool.errors import GwtoolError


WORK_SIDE = 1024  # illumination is smooth: estimate it on at most this many px a side


@dataclass
class SegmentParams:
    """Segmentation knobs; defaults suit phone/camera photos of acrylic trainers and clean masks."""

    polarity: str = "auto"  # auto | dark (vessels darker than background) | bright
    smooth_sigma_px: float = 1.0
    background_sigma_frac: float = 1 / 12  # illumination scale as a fraction of the larger side
    closing_frac: float = 1 / 30  # closing radius for the first background, as a fraction of the larger side
    hysteresis_low: float = 0.6  # low threshold, as a fraction of the way from background to the edge level
    min_object_px: int = 30
    max_hole_frac: float = 0.001  # holes (reflections) up to this fraction of the image are filled
    min_component_frac: float = 0.02  # other components above this fraction of the kept one are warned about


@dataclass
class Segmentation:
    """A lumen mask and how it was obtained."""

    mask: np.ndarray  # (H, W) bool
    polarity: str
    channel: str
    warnings: list[str] = field(default_factory=list)


def _otsu(x: np.ndarray) -> float:
    return float(threshold_otsu(x))


def _polarity(g: np.ndarray, sigma: float) -> str:
    """Vessels are the minority, thin structures: the residual from a large blur is skewed toward them."""
    d = g - _wide_blur(g, sigma)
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


def _wide_blur(x: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blur with a large sigma, computed on a copy shrunk by ~sigma/4 (the result is that smooth)."""
    q = max(1, int(sigma // 4))
    if q == 1:
        return cv2.GaussianBlur(x, (0, 0), sigma)
    h, w = x.shape
    small = cv2.resize(x, (max(1, w // q), max(1, h // q)), interpolation=cv2.INTER_AREA)
    return cv2.resize(cv2.GaussianBlur(small, (0, 0), sigma / q), (w, h), interpolation=cv2.INTER_LINEAR)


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
        num, den = _wide_blur(g * w, sigma), _wide_blur(w, sigma)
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


def segment_lumen(image: np.ndarray, entry_px: tuple[float, float] | None = None,
                  params: SegmentParams | None = None, path: object = None) -> Segmentation:
    """Binary lumen of the vessel tree containing `entry_px` (or the largest tree) in `image` (float [0,1])."""
    p = params or SegmentParams()
    if p.polarity not in ("auto", "dark", "bright"):
        raise GwtoolError(f"polarity must be auto, dark or bright, not {p.polarity!r}", path)
    if float(np.nanmax(image) - np.nanmin(image)) < 0.02:
        raise GwtoolError("image is empty or uniform (no contrast)", path)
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


def _most_vessel_like(mask: np.ndarray, labels: np.ndarray, sizes: np.ndarray) -> int:
    """Label of the component with the longest centreline, discounted unless it is elongated.

    A vessel tree of length L and width w has L skeleton px for L*w area (L^2/area = L/w >> 10);
    a blob (shadow, sticker) has about one skeleton px per sqrt(area).
    """
    skel = np.bincount(labels[skeletonize(mask)], minlength=len(sizes) + 1)[1:].astype(float)
    tubular = np.clip(skel ** 2 / np.maximum(sizes, 1) / 10.0, 0.0, 1.0)
    return int(np.argmax(skel * tubular)) + 1


def keep_entry_tree(mask: np.ndarray, entry_px, p: SegmentParams, path: object,
                    polarity: str = "bright", channel: str = "mask") -> Segmentation:
    """Keep the 8-connected component containing the entry (or the largest), warn about other big ones."""
    labels, n = ndi.label(mask, structure=np.ones((3, 3), bool))
    if n == 0:
        raise GwtoolError("no vessel found (empty lumen mask)", path)
    sizes = np.bincount(labels.ravel())[1:]
    if entry_px is not None:
        x, y = int(round(entry_px[0])), int(round(entry_px[1]))
        if not (0 <= y < mask.shape[0] and 0 <= x < mask.shape[1]):
            raise GwtoolError(f"entry ({entry_px[0]:g}, {entry_px[1]:g}) is outside the image", path)
        keep = labels[y, x]
        if keep == 0:
            raise GwtoolError(f"entry ({entry_px[0]:g}, {entry_px[1]:g}) is outside the lumen", path)
    else:
        keep = _most_vessel_like(mask, labels, sizes)
    warnings = []
    others = [i + 1 for i, sz in enumerate(sizes)
              if i + 1 != keep and sz >= max(p.min_object_px, p.min_component_frac * sizes[keep - 1])]
    if others:
        warnings.append(f"{len(others)} other disconnected structure(s) ignored "
                        f"(largest {int(max(sizes[i - 1] for i in others))} px); kept the tree with the entry "
                        f"({int(sizes[keep - 1])} px)")
    return Segmentation(labels == keep, polarity, channel, warnings)
