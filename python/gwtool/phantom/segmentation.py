"""What a lumen segmentation is (its settings and result) and the step every method ends with: keeping the
connected vessel tree that holds the entry (or the most vessel-like one), with a warning about the rest.
Shared by the threshold (segment.py) and vesselness (segment_vesselness.py) methods."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage as ndi
from skimage.morphology import skeletonize

from gwtool.errors import GwtoolError


@dataclass
class SegmentParams:
    """Segmentation knobs; defaults suit phone/camera photos of acrylic trainers and clean masks."""

    polarity: str = "auto"  # auto | dark (vessels darker than background) | bright
    method: str = "auto"  # auto | threshold | vesselness (see the module docstring)
    radius_px: tuple[float, float] | None = None  # expected vessel radii for vesselness (None: from the image size)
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
    notes: list[str] = field(default_factory=list)
    method: str = "threshold"
    fov: np.ndarray | None = None  # field of view (H, W) bool where one was found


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
