"""The centreline pipeline from a lumen mask and the editable settings to a complete Phantom."""

from __future__ import annotations

import numpy as np

from gwtool.errors import GwtoolError
from gwtool.phantom import schema as S
from gwtool.phantom.checks import check_in_lumen, check_mask, check_on_tree, check_phantom
from gwtool.phantom.graph import GraphParams, centreline_graph, radius_field, split_at
from gwtool.phantom.persist import sync_doc
from gwtool.phantom.targets import TargetParams, default_stages, default_target_positions, make_target
from gwtool.phantom.vessels import direction_along, find_entry, nearest_end, orient_tree, vessel_polyline
from gwtool.phantom.zones import default_zones


MIN_CENTRELINE_PX = 16.0  # a vessel tree must be longer than this and than 4 of its widest radii


def catheter_path(entry: np.ndarray, direction: np.ndarray, length_px: float, step_px: float = 20.0) -> np.ndarray:
    """Straight catheter laid back from the ostium against the entry direction; last point = entry."""
    s = np.linspace(length_px, 0.0, max(2, int(np.ceil(length_px / step_px)) + 1))
    return entry[None, :] - s[:, None] * direction[None, :]


def build_phantom(cls: type, mask: np.ndarray, doc: S.PhantomDoc, image: np.ndarray | None = None,
                  path: object = None):
    """Graph, entry, vessels, catheter, zones, targets (kept names/positions from `doc`), stages: a phantom of
    class `cls` (gwtool.phantom.Phantom)."""
    mask = np.asarray(mask, bool)
    check_mask(mask, path)
    for n, td in (doc.targets or {}).items():  # a target is kept where it is, never moved to another vessel
        check_in_lumen(f"targets.{n}.position_px", td.position_px, mask, path)
    gp = GraphParams(**doc.params.graph.model_dump())
    radius = radius_field(mask)
    entry_xy = None if doc.entry_px is None else np.asarray(doc.entry_px, float)
    if entry_xy is not None:
        x, y = np.round(entry_xy).astype(int)
        if not (0 <= y < mask.shape[0] and 0 <= x < mask.shape[1]) or not mask[y, x]:
            raise GwtoolError(f"entry ({entry_xy[0]:g}, {entry_xy[1]:g}) is outside the lumen", path)
    g = centreline_graph(mask, radius, gp, protect_xy=entry_xy)
    total = sum(d["length_px"] for _, _, d in g.edges(data=True))
    if g.number_of_edges() == 0 or total < max(MIN_CENTRELINE_PX, 4.0 * float(radius.max())):
        raise GwtoolError(f"no vessel found (the lumen is a speck or blob: {total:.0f} px of centreline for "
                          f"{float(radius.max()):.0f} px radius)", path)
    notes = []
    if entry_xy is None:
        entry = find_entry(g, mask.shape)
        notes.append(f"entry found automatically at ({g.nodes[entry]['xy'][0]:.0f}, {g.nodes[entry]['xy'][1]:.0f}) "
                     f"(widest vessel end near the image border); pass --entry X,Y to choose another")
    else:
        entry = nearest_end(g, entry_xy)
        if np.linalg.norm(g.nodes[entry]["xy"] - entry_xy) > 2.0 * g.nodes[entry]["radius"] + 6.0:
            entry = split_at(g, entry_xy)  # an ostium in mid-vessel: the upstream part becomes a side branch
            notes.append("entry is in mid-vessel: the vessel continues on both sides of the catheter tip")
    t, vessels, warnings = orient_tree(g, entry)
    if not vessels[0].edges:
        raise GwtoolError("the entry has no vessel attached", path)
    first = t.edges[vessels[0].edges[0]]
    e_xy = t.nodes[entry]["xy"]
    direction = direction_along(first["polyline"], max(10.0, 3.0 * t.nodes[entry]["radius"]))
    cath = catheter_path(e_xy, direction, doc.catheter.length_mm / doc.mm_per_px)
    main_len = vessels[0].length_px
    zones = ({k: list(v) for k, v in doc.zones.items()} if doc.zones
             else default_zones(main_len, tuple(doc.params.zone_fractions)))
    zones["distal"][1] = min(zones["distal"][1], main_len)
    tp = TargetParams(subgoal_spacing_px=doc.params.subgoal_spacing_px, goal_radius_px=doc.params.goal_radius_px,
                      subgoal_radius_px=doc.params.subgoal_radius_px, terminal_radius_px=doc.params.terminal_radius_px)
    positions = ({n: np.asarray(td.position_px, float) for n, td in doc.targets.items()} if doc.targets
                 else default_target_positions(t, vessels, zones))
    for n, pos in positions.items():
        check_on_tree(f"targets.{n}.position_px", pos, t, path)
    targets = {n: make_target(t, vessels, entry, n, pos, zones, tp) for n, pos in positions.items()}
    stages = {k: list(v) for k, v in doc.stages.items()} if doc.stages else default_stages(targets)
    for stage, names in stages.items():
        missing = [n for n in names if n not in targets]
        if missing:
            raise GwtoolError(f"stage {stage!r} names unknown target(s) {', '.join(missing)}", path)
    new_doc = doc.model_copy(deep=True)
    new_doc.entry_px = (float(e_xy[0]), float(e_xy[1]))
    ph = cls(id=doc.name, mask=mask, mm_per_px=doc.mm_per_px, depth_mm=doc.depth_mm, entry_px=e_xy.copy(),
                 entry_direction=direction, catheter_path_px=cath,
                 catheter_inner_diameter_mm=doc.catheter.inner_diameter_mm, graph=t, vessels=vessels,
                 zones=zones, targets=targets, stages=stages, doc=new_doc, image=image, warnings=warnings, notes=notes)
    sync_doc(ph)
    check_phantom(ph, path)
    return ph


def main_polyline(ph) -> np.ndarray:
    """Centreline of the main vessel (k, 2) px from the entry."""
    return vessel_polyline(ph.graph, ph.vessels[0])
