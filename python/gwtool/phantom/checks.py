"""A phantom's values checked against its mask when it is built and when it is loaded, so that
navigate, train and the recorder never meet a phantom the simulator cannot run (an empty or all-lumen
mask, a target off the image or outside the lumen, a goal disc that already holds the entry).
Errors are one line naming phantom.yaml's field."""

from __future__ import annotations

import networkx as nx
import numpy as np

from gwtool.errors import GwtoolError
from gwtool.phantom.targets import snap


def check_mask(mask: np.ndarray, path: object) -> None:
    """The lumen mask has lumen and wall pixels (the simulator's signed distance needs both)."""
    if not mask.any():
        raise GwtoolError("mask: no lumen pixels (the mask is empty)", path)
    if mask.all():
        raise GwtoolError("mask: every pixel is lumen (no vessel wall)", path)


def check_in_lumen(field: str, xy, mask: np.ndarray, path: object) -> None:
    """`xy` (x, y) px lies on the image and inside the lumen."""
    x, y = (float(v) for v in xy)
    h, w = mask.shape[:2]
    if not (np.isfinite(x) and np.isfinite(y)):
        raise GwtoolError(f"{field} ({x:g}, {y:g}) is not a finite pixel position", path)
    col, row = int(round(x)), int(round(y))
    if not (0 <= col < w and 0 <= row < h):
        raise GwtoolError(f"{field} ({x:g}, {y:g}) is off the {w}x{h} px image", path)
    if not mask[row, col]:
        raise GwtoolError(f"{field} ({x:g}, {y:g}) is outside the lumen", path)


def check_on_tree(field: str, xy, graph: nx.DiGraph, path: object) -> None:
    """`xy` is in a vessel of the centreline tree (within twice the local radius + 3 px of its centreline),
    not in a structure the tree left out, where snapping would move it to some other vessel."""
    edge, index, dist = snap(graph, np.asarray(xy, float))
    r = float(graph.edges[edge]["radii"][index])
    if dist > 2.0 * r + 3.0:
        raise GwtoolError(f"{field} ({xy[0]:g}, {xy[1]:g}) is {dist:.0f} px from the vessel tree's centreline "
                          "(not in a vessel reached from the entry)", path)


def check_targets(ph, path: object) -> None:
    """Every target on the image, in the lumen, on the tree, and farther from the entry than its goal radius."""
    for name, t in ph.targets.items():
        field = f"targets.{name}.position_px"
        check_in_lumen(field, t.position_px, ph.mask, path)
        check_on_tree(field, t.position_px, ph.graph, path)
        gap = float(np.linalg.norm(np.asarray(t.position_px, float) - ph.entry_px))
        if gap <= t.goal_radius_px:
            raise GwtoolError(f"{field}: the entry is within params.goal_radius_px ({t.goal_radius_px:g} px) of the "
                              f"target ({gap:.1f} px): every episode would end at reset", path)


def check_phantom(ph, path: object) -> None:
    """All of the above for a built or loaded 2D/3D phantom."""
    check_mask(ph.mask, path)
    check_in_lumen("entry_px", ph.entry_px, ph.mask, path)
    check_targets(ph, path)
