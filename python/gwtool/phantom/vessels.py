"""Orienting the centreline graph from the entry: a tree of directed edges, main versus side branches, vessels.

At each bifurcation the child that continues the parent best is the main one: the score adds
the cosine of the turning angle, the radius ratio (capped at 1) and the downstream length
relative to the longest child, so the main vessel is the straight, wide, long continuation.
A vessel is a chain of main continuations; vessel 0 starts at the entry, side vessels are
numbered by the path distance of their origin from the entry.
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np

from gwtool.errors import GwtoolError
from gwtool.polyline import arc_length


@dataclass
class Vessel:
    """A chain of edges following main continuations; `parent` is the vessel it branches from."""

    id: int
    edges: list[tuple[int, int]]
    parent: int | None
    origin: int  # node where it starts (the entry for vessel 0)
    length_px: float
    mean_radius_px: float


def oriented_polyline(g: nx.Graph, u, v) -> np.ndarray:
    """Polyline of edge (u, v) of the undirected skeleton graph, running from u to v."""
    d = g.edges[u, v]
    return d["polyline"] if d["start"] == u else d["polyline"][::-1]


def direction_along(poly: np.ndarray, reach: float, from_end: bool = False) -> np.ndarray:
    """Unit direction over the first (or last) `reach` px of a polyline, pointing along it."""
    pts = poly[::-1] if from_end else poly
    i = int(min(np.searchsorted(arc_length(pts), reach), len(pts) - 1))
    d = pts[i] - pts[0]
    if from_end:
        d = -d
    n = np.linalg.norm(d)
    return d / n if n > 0 else np.eye(len(d))[0]


def nearest_end(g: nx.Graph, xy: np.ndarray) -> int:
    ends = [n for n in g if g.degree(n) <= 1]
    return min(ends, key=lambda n: float(np.linalg.norm(g.nodes[n]["xy"] - xy)))


def find_entry(g: nx.Graph, shape: tuple[int, int]) -> int:
    """The ostium: among vessel ends near the image border, the widest; else the widest end."""
    h, w = shape
    ends = [n for n in g if g.degree(n) <= 1]
    if not ends:
        raise GwtoolError("no vessel end found in the centreline graph")

    def border(n) -> float:
        x, y = g.nodes[n]["xy"]
        return min(x, y, w - 1 - x, h - 1 - y)

    near = [n for n in ends if border(n) <= 2.0 * g.nodes[n]["radius"] + 10.0]
    return max(near or ends, key=lambda n: g.nodes[n]["radius"])


def orient_tree(g: nx.Graph, entry: int) -> tuple[nx.DiGraph, list[Vessel], list[str]]:
    """Directed tree from `entry` (polylines oriented away from it), node `dist_px`, vessels; warnings."""
    warnings = []
    comp = nx.node_connected_component(g, entry)
    sub = g.subgraph(comp)
    tree_edges = list(nx.bfs_edges(sub, entry))
    if len(tree_edges) < sub.number_of_edges():
        kept = set(map(frozenset, tree_edges))
        cut = [(u, v) for u, v in sub.edges if frozenset((u, v)) not in kept]
        at = ", ".join(f"({np.mean([g.nodes[u]['xy'][0], g.nodes[v]['xy'][0]]):.0f}, "
                       f"{np.mean([g.nodes[u]['xy'][1], g.nodes[v]['xy'][1]]):.0f})" for u, v in cut[:5])
        warnings.append(f"centreline has {len(cut)} loop(s) (vessels crossing or joining); kept a spanning tree "
                        f"from the entry, cut near {at}{' ...' if len(cut) > 5 else ''}")
    # A crossing in projection: a 4-way junction, or two branch points closer than the vessels are wide.
    crossings = [np.asarray(g.nodes[n]["xy"]) for n in sub if sub.degree(n) >= 4]
    crossings += [(np.asarray(g.nodes[u]["xy"]) + g.nodes[v]["xy"]) / 2 for u, v in sub.edges
                  if sub.degree(u) == 3 and sub.degree(v) == 3
                  and g.edges[u, v]["length_px"] < 2.5 * max(g.nodes[u]["radius"], g.nodes[v]["radius"])]
    if crossings:
        at = ", ".join(f"({c[0]:.0f}, {c[1]:.0f})" for c in crossings[:5])
        warnings.append(f"{len(crossings)} likely vessel crossing(s) (4-way junctions) at {at}: kept as branch points "
                        f"of the tree from the entry; check preview.png that the main vessel goes straight through")
    t = nx.DiGraph()
    for n in comp:
        t.add_node(n, xy=np.asarray(g.nodes[n]["xy"], float), radius=float(g.nodes[n]["radius"]))
    for u, v in tree_edges:
        d = g.edges[u, v]
        flip = d["start"] != u
        t.add_edge(u, v, polyline=oriented_polyline(g, u, v),
                   radii=d["radii"][::-1].copy() if flip else d["radii"], length_px=d["length_px"])
    t.nodes[entry]["dist_px"] = 0.0
    for u, v in nx.bfs_edges(t, entry):
        t.nodes[v]["dist_px"] = t.nodes[u]["dist_px"] + t.edges[u, v]["length_px"]
    down = {}
    for n in reversed(list(nx.topological_sort(t))):
        down[n] = max((t.edges[n, c]["length_px"] + down[c] for c in t.successors(n)), default=0.0)
    main_child = {}
    for n in t:
        kids = list(t.successors(n))
        if not kids:
            continue
        preds = list(t.predecessors(n))
        if not preds or len(kids) == 1:
            main_child[n] = max(kids, key=lambda c: t.edges[n, c]["length_px"] + down[c])
            continue
        p = preds[0]
        r = max(t.nodes[n]["radius"], 1.0)
        d_in = direction_along(t.edges[p, n]["polyline"], 2.5 * r, from_end=True)
        longest = max(t.edges[n, c]["length_px"] + down[c] for c in kids)

        def score(c) -> float:
            e = t.edges[n, c]
            d_out = direction_along(e["polyline"], 2.5 * r)
            k = len(e["radii"])
            r_c = float(np.median(e["radii"][min(k - 1, int(2 * r)): max(min(k, int(6 * r)), 1)]))
            r_in = float(np.median(t.edges[p, n]["radii"][-max(1, int(6 * r)):]))
            return float(d_in @ d_out) + min(r_c / max(r_in, 1e-6), 1.0) + (e["length_px"] + down[c]) / longest

        main_child[n] = max(kids, key=score)
    vessels: list[Vessel] = []
    # (origin distance, origin node, parent vessel, first child); vessel 0 is the entry's chain
    pending: list[tuple[float, int, int | None, int | None]] = [(-1.0, entry, None, None)]
    while pending:
        pending.sort(key=lambda x: x[0])
        _, origin, parent, first_child = pending.pop(0)
        vid = len(vessels)
        n, edges = origin, []
        nxt = first_child if first_child is not None else main_child.get(origin)
        if first_child is None:  # the entry itself may branch (an ostium in mid-vessel)
            pending += [(0.0, origin, vid, k) for k in t.successors(origin) if k != nxt]
        while nxt is not None:
            edges.append((n, nxt))
            n = nxt
            c = main_child.get(n)
            for k in t.successors(n):
                if k != c:
                    pending.append((t.nodes[n]["dist_px"], n, vid, k))
            nxt = c
        vessels.append(_make_vessel(t, vid, edges, parent, origin))
    for v in vessels:
        for e in v.edges:
            t.edges[e]["vessel"] = v.id
    return t, vessels, warnings


def _make_vessel(t: nx.DiGraph, vid: int, edges, parent, origin) -> Vessel:
    length = sum(t.edges[e]["length_px"] for e in edges)
    radii = np.concatenate([t.edges[e]["radii"] for e in edges]) if edges else np.zeros(1)
    return Vessel(vid, edges, parent, origin, float(length), float(radii.mean()))


def vessel_polyline(t: nx.DiGraph, v: Vessel) -> np.ndarray:
    """The vessel's centreline from its origin, (k, 2) px."""
    parts = [t.edges[e]["polyline"] for e in v.edges]
    return np.vstack([parts[0]] + [p[1:] for p in parts[1:]]) if parts else np.zeros((0, 2))
