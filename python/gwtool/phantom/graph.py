"""Centreline graph of a lumen mask: skeleton (scikit-image) -> paths (skan) -> networkx graph.

Nodes are vessel ends and bifurcations (`xy` (2,) px, `radius` px); edges carry a smoothed
centreline `polyline` (k, 2) px resampled at 1 px, its `radii` (k,) px and `length_px`. Clusters
of junction pixels are merged and spurs shorter than the local radius are pruned, so the graph
has one node per real bifurcation.
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np
import skan
from scipy import ndimage as ndi
from scipy.ndimage import gaussian_filter1d
from skimage.morphology import skeletonize

from gwtool.phantom.vessels import oriented_polyline
from gwtool.polyline import resample_even


@dataclass
class GraphParams:
    """Skeleton clean-up knobs."""

    spur_factor: float = 1.6  # prune end branches shorter than spur_factor * junction radius + spur_extra_px
    spur_extra_px: float = 3.0
    merge_factor: float = 0.8  # merge junctions closer than merge_factor * radius (min 2.5 px)
    smooth_sigma_px: float = 2.0  # Gaussian smoothing of skeleton polylines (removes pixel staircase)


def radius_field(mask: np.ndarray) -> np.ndarray:
    """Inscribed radius (px) at every lumen pixel: Euclidean distance to the wall minus half a pixel."""
    return np.maximum(ndi.distance_transform_edt(mask) - 0.5, 0.0)


def _sample(field: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Field values at points given as (x, y[, z]) (the reverse of the array's index order)."""
    return ndi.map_coordinates(field, xy[:, ::-1].T, order=1, mode="nearest")


def _add_edge(g: nx.Graph, u, v, poly: np.ndarray) -> None:
    if u == v:
        return  # a loop without a junction: not a tree edge
    if g.has_edge(u, v):
        if len(poly) >= len(g.edges[u, v]["polyline"]):
            return  # two paths between the same nodes (a cycle): keep the shorter
    g.add_edge(u, v, polyline=poly, start=u)


def _merge_nodes(g: nx.Graph, a, b) -> None:
    """Merge node b into a (a and b adjacent junctions), reconnecting b's other edges to a."""
    pa, pb = g.nodes[a]["xy"], g.nodes[b]["xy"]
    g.nodes[a]["xy"] = (pa + pb) / 2
    for n in list(g.neighbors(b)):
        if n == a:
            continue
        poly = oriented_polyline(g, b, n)
        _add_edge(g, a, n, poly)
    g.remove_node(b)


def _contract_degree2(g: nx.Graph, protect: set) -> None:
    for n in [n for n in g.nodes if g.degree(n) == 2 and n not in protect]:
        if n not in g or g.degree(n) != 2:
            continue
        a, b = list(g.neighbors(n))
        if a == b:
            continue
        poly = np.vstack([oriented_polyline(g, a, n), oriented_polyline(g, n, b)[1:]])
        g.remove_node(n)
        _add_edge(g, a, b, poly)


def _length(poly: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(poly, axis=0), axis=1).sum()) if len(poly) > 1 else 0.0


def centreline_graph(mask: np.ndarray, radius: np.ndarray | None = None, params: GraphParams | None = None,
                     protect_xy: np.ndarray | None = None) -> nx.Graph:
    """Undirected centreline graph of `mask`; an end node near `protect_xy` (the entry) is never pruned."""
    p = params or GraphParams()
    radius = radius_field(mask) if radius is None else radius
    skel = skeletonize(mask)
    g = nx.Graph()
    if skel.sum() < 2:
        return g
    sk = skan.Skeleton(skel)
    for i in range(sk.n_paths):
        idx = sk.path(i)
        rc = sk.path_coordinates(i)
        poly = rc[:, ::-1].astype(float)  # (x, y[, z]): a 3D volume works the same way
        for node in (idx[0], idx[-1]):
            if node not in g:
                g.add_node(int(node), xy=poly[0] if node == idx[0] else poly[-1])
        _add_edge(g, int(idx[0]), int(idx[-1]), poly)
    protect = set()
    if protect_xy is not None and len(g):
        ends = [n for n in g if g.degree(n) == 1]
        if ends:
            protect.add(min(ends, key=lambda n: np.linalg.norm(g.nodes[n]["xy"] - protect_xy)))

    def r_at(n) -> float:
        return float(_sample(radius, g.nodes[n]["xy"][None])[0])

    changed = True
    while changed:
        changed = False
        for u, v in list(g.edges):
            if u in g and v in g and g.has_edge(u, v) and g.degree(u) >= 3 and g.degree(v) >= 3:
                if _length(g.edges[u, v]["polyline"]) < max(2.5, p.merge_factor * max(r_at(u), r_at(v))):
                    _merge_nodes(g, u, v)
                    changed = True
        for u, v in list(g.edges):
            if not g.has_edge(u, v):
                continue
            end, junc = (u, v) if g.degree(u) == 1 else (v, u)
            if g.degree(end) != 1 or g.degree(junc) < 3 or end in protect:
                continue
            if _length(g.edges[u, v]["polyline"]) < p.spur_factor * r_at(junc) + p.spur_extra_px:
                g.remove_node(end)
                changed = True
        _contract_degree2(g, protect)
    g.remove_nodes_from([n for n in list(g) if g.degree(n) == 0 and len(g) > 1])
    for u, v, d in g.edges(data=True):
        poly = oriented_polyline(g, u, v).copy()
        poly[0], poly[-1] = g.nodes[u]["xy"], g.nodes[v]["xy"]
        if len(poly) > 4:
            sig = min(p.smooth_sigma_px, len(poly) / 6)
            sm = np.column_stack([gaussian_filter1d(poly[:, k], sig, mode="nearest") for k in range(poly.shape[1])])
            # keep the ends on their nodes, blending the smoothing in over a few px
            wgt = np.clip(np.minimum(np.arange(len(poly)), np.arange(len(poly))[::-1]) / (2 * sig), 0, 1)[:, None]
            poly = poly * (1 - wgt) + sm * wgt
        poly = resample_even(poly, 1.0)
        radii = _sample(radius, poly)
        if len(radii) > 4 and p.smooth_sigma_px > 0:  # the wall noise is pixel-scale, the lumen varies slowly
            radii = gaussian_filter1d(radii, min(p.smooth_sigma_px, len(radii) / 6), mode="nearest")
        d.update(polyline=poly, start=u, length_px=_length(poly), radii=radii)
    for n in g:
        g.nodes[n]["radius"] = r_at(n)
    mapping = {n: i for i, n in enumerate(sorted(g))}
    out = nx.relabel_nodes(g, mapping)
    for _, _, d in out.edges(data=True):
        d["start"] = mapping[d["start"]]
    return out


def split_at(g: nx.Graph, xy: np.ndarray) -> int:
    """The node at the centreline point nearest `xy`, splitting its edge there if it is not an end."""
    best = None
    for u, v, d in g.edges(data=True):
        dd = np.linalg.norm(d["polyline"] - xy, axis=1)
        i = int(np.argmin(dd))
        if best is None or dd[i] < best[0]:
            best = (dd[i], u, v, i)
    _, u, v, i = best
    d = g.edges[u, v]
    poly, radii, a = d["polyline"], d["radii"], d["start"]
    b = v if a == u else u
    if i == 0:
        return a
    if i == len(poly) - 1:
        return b
    n = max(g.nodes) + 1
    g.add_node(n, xy=poly[i].copy(), radius=float(radii[i]))
    g.remove_edge(u, v)
    for (p, q), sl in (((a, n), slice(0, i + 1)), ((n, b), slice(i, None))):
        g.add_edge(p, q, polyline=poly[sl].copy(), radii=radii[sl].copy(), start=p, length_px=_length(poly[sl]))
    return n
