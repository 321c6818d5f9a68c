"""Targets on the centreline: path from the entry, subgoals and terminal signals (paper, "State").

Subgoals are placed first at the bifurcations on the path to the target and then every
`subgoal_spacing_px` (20 px, about a quarter of the 84 px focus window) between them, so the
window always holds a subgoal or the goal. Terminal signals sit just inside the entrance of every
branch that leaves the path and does not lead to the target: the first point of that branch
whose distance from the path centreline exceeds the local path radius plus the terminal radius,
so a tip still inside the path vessel cannot trigger it.
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np
from scipy.spatial import cKDTree

from gwtool.errors import GwtoolError
from gwtool.phantom.vessels import Vessel, vessel_polyline
from gwtool.phantom.zones import ZONE_PREFIX, ZONES, zone_of
from gwtool.polyline import arc_length, points_at


@dataclass
class TargetParams:
    """Reach radii (px) and spacing; defaults follow the paper's 84 px window and ~4 px goal discs."""

    subgoal_spacing_px: float = 20.0
    goal_radius_px: float = 6.0
    subgoal_radius_px: float = 6.0
    terminal_radius_px: float = 5.0


@dataclass
class Target:
    """A named goal with its path from the entry, subgoals and terminal signals (all px, (x, y))."""

    name: str
    position_px: np.ndarray
    zone: str
    vessel: int
    path_px: np.ndarray
    path_length_px: float
    subgoals_px: np.ndarray
    terminals_px: np.ndarray
    goal_radius_px: float = 6.0
    subgoal_radius_px: float = 6.0
    terminal_radius_px: float = 5.0
    edge: tuple[int, int] = (0, 0)
    index: int = 0  # polyline index of the goal on `edge`


def snap(t: nx.DiGraph, xy: np.ndarray) -> tuple[tuple[int, int], int, float]:
    """Nearest centreline point to `xy`: (edge, polyline index, distance px)."""
    best = None
    for u, v, d in t.edges(data=True):
        dd = np.linalg.norm(d["polyline"] - xy, axis=1)
        i = int(np.argmin(dd))
        if best is None or dd[i] < best[2]:
            best = ((u, v), i, float(dd[i]))
    if best is None:
        raise GwtoolError("the centreline graph has no edges")
    return best


def main_distance(t: nx.DiGraph, vessels: list[Vessel], edge: tuple[int, int], index: int) -> float:
    """Path distance along the main vessel of the point's attachment (its own, or its vessel's origin)."""
    vid = t.edges[edge]["vessel"]
    if vid == 0:
        return t.nodes[edge[0]]["dist_px"] + arc_length(t.edges[edge]["polyline"])[index]
    v = vessels[vid]
    while v.parent not in (None, 0):
        v = vessels[v.parent]
    return t.nodes[v.origin]["dist_px"]


def path_to(t: nx.DiGraph, entry: int, edge: tuple[int, int], index: int
            ) -> tuple[np.ndarray, np.ndarray, list[tuple[int, float]]]:
    """Centreline (k, 2) and radii (k,) from the entry to point `index` of `edge`, and [(node, arc position)]."""
    nodes = nx.shortest_path(t, entry, edge[0])
    pieces = [(a, b, None) for a, b in zip(nodes[:-1], nodes[1:])] + [(edge[0], edge[1], index + 1)]
    pts, rad, marks, s = [], [], [], 0.0
    for k, (a, b, stop) in enumerate(pieces):
        marks.append((a, s))
        d = t.edges[a, b]
        first = 0 if k == 0 else 1
        pts.append(d["polyline"][first:stop])
        rad.append(d["radii"][first:stop])
        s += d["length_px"]
    return np.vstack(pts), np.concatenate(rad), marks


def place_subgoals(path: np.ndarray, bif_s: list[float], spacing: float, goal_radius: float) -> np.ndarray:
    """Subgoals at the bifurcations (arc positions `bif_s`) and every `spacing` px between them."""
    s = arc_length(path)
    total = s[-1]
    anchors = sorted({0.0, *[b for b in bif_s if 0.0 < b < total - goal_radius]})
    pos = list(anchors[1:])
    for a, b in zip(anchors, anchors[1:] + [total]):
        k = 1
        while a + k * spacing < b - 0.5 * spacing:
            pos.append(a + k * spacing)
            k += 1
    pos = sorted(p for p in pos if p < total - goal_radius)
    return points_at(path, pos, s).reshape(-1, 2)


def place_terminals(t: nx.DiGraph, path: np.ndarray, path_radii: np.ndarray, off_path: list[tuple[int, int]],
                    terminal_radius: float) -> np.ndarray:
    """One terminal per branch leaving the path: first point clear of the path vessel by the terminal radius."""
    kd = cKDTree(path)
    out = []
    for e in off_path:
        poly = t.edges[e]["polyline"]
        d, i = kd.query(poly)
        clear = np.nonzero(d >= path_radii[i] + terminal_radius)[0]
        out.append(poly[clear[0]] if clear.size else poly[-1])
    return np.array(out, float).reshape(-1, 2)


def make_target(t: nx.DiGraph, vessels: list[Vessel], entry: int, name: str, position_px, zones,
                p: TargetParams) -> Target:
    """A target snapped to the centreline, with its path, zone, subgoals and terminals."""
    edge, index, _ = snap(t, np.asarray(position_px, float))
    path, radii, marks = path_to(t, entry, edge, index)
    on_path = set(nx.shortest_path(t, entry, edge[0])) | {edge[1]}
    bifs, off = [], []
    for node, s in marks:
        kids = list(t.successors(node))
        if len(kids) >= 2:
            bifs.append(s)
            nxt = [k for k in kids if k in on_path]
            off += [(node, k) for k in kids if k not in nxt]
    subgoals = place_subgoals(path, bifs, p.subgoal_spacing_px, p.goal_radius_px)
    terminals = place_terminals(t, path, radii, off, p.terminal_radius_px)
    zone = zone_of(main_distance(t, vessels, edge, index), zones)
    return Target(name=name, position_px=path[-1].copy(), zone=zone, vessel=int(t.edges[edge]["vessel"]),
                  path_px=path, path_length_px=float(arc_length(path)[-1]), subgoals_px=subgoals,
                  terminals_px=terminals, goal_radius_px=p.goal_radius_px,
                  subgoal_radius_px=p.subgoal_radius_px, terminal_radius_px=p.terminal_radius_px,
                  edge=edge, index=index)


def default_target_positions(t: nx.DiGraph, vessels: list[Vessel], zones) -> dict[str, np.ndarray]:
    """`<zone>-main` at 80 % of each zone along the main vessel; `<zone>-side` 40 % into the zone's largest side vessel."""
    main = vessel_polyline(t, vessels[0])
    s = arc_length(main)
    out = {}
    for z in ZONES:
        lo, hi = zones[z]
        at = lo + 0.8 * (hi - lo)
        out[f"{ZONE_PREFIX[z]}-main"] = points_at(main, [at], s)[0]
        sides = [v for v in vessels[1:] if v.parent == 0 and lo <= t.nodes[v.origin]["dist_px"] < hi]
        if sides:
            v = max(sides, key=lambda v: v.length_px * v.mean_radius_px)
            poly = vessel_polyline(t, v)
            sv = arc_length(poly)
            at = max(0.4 * sv[-1], min(3.0 * t.nodes[v.origin]["radius"], 0.9 * sv[-1]))
            out[f"{ZONE_PREFIX[z]}-side"] = points_at(poly, [at], sv)[0]
    return out


def default_stages(targets: dict[str, Target]) -> dict[str, list[str]]:
    """Table 1: proximal and medial stages train their zone's targets; distal adds the side targets of earlier zones."""
    by_zone = {z: [n for n, tg in targets.items() if tg.zone == z] for z in ZONES}
    distal = by_zone["distal"] + [n for z in ("medial", "proximal") for n in by_zone[z] if n.endswith("-side")]
    return {"proximal": by_zone["proximal"], "medial": by_zone["medial"], "distal": distal}
