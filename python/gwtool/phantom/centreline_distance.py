"""Path distance along the centreline: Dijkstra over the polyline points of the tree, one field per goal."""

from __future__ import annotations

import networkx as nx
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree


class CentrelineDistance:
    """Dense centreline points with a k-d tree; `field(edge, index)` = distance of every point to that point."""

    def __init__(self, t: nx.DiGraph) -> None:
        pts, rows, cols, w = [], [], [], []
        node_idx: dict[int, int] = {}
        self._ids: dict[tuple[int, int], list[int]] = {}
        for n, d in t.nodes(data=True):
            node_idx[n] = len(pts)
            pts.append(np.asarray(d["xy"], float))
        for u, v, d in t.edges(data=True):
            poly = d["polyline"]
            inner = list(range(len(pts), len(pts) + max(len(poly) - 2, 0)))
            pts.extend(poly[1:-1])
            ids = [node_idx[u]] + inner + [node_idx[v]]
            self._ids[(u, v)] = ids
            seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
            rows += ids[:-1]
            cols += ids[1:]
            w += list(np.maximum(seg, 1e-9))
        self.points = np.asarray(pts, float).reshape(-1, 2)
        n = len(self.points)
        self.csr = coo_matrix((w, (rows, cols)), shape=(n, n)).tocsr()
        self.kd = cKDTree(self.points)
        self._cache: dict[tuple, np.ndarray] = {}

    def point_id(self, edge: tuple[int, int], index: int) -> int:
        return self._ids[edge][index]

    def field(self, edge: tuple[int, int], index: int) -> np.ndarray:
        key = (edge, index)
        if key not in self._cache:
            self._cache[key] = dijkstra(self.csr, directed=False, indices=self.point_id(edge, index))
        return self._cache[key]

    def distance(self, point_px, edge: tuple[int, int], index: int) -> float | np.ndarray:
        """Path distance from the centreline point nearest to each query point to the goal point."""
        q = np.asarray(point_px, float)
        _, i = self.kd.query(q)
        return self.field(edge, index)[i]
