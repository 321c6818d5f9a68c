"""The Phantom: a lumen mask with its centreline tree, entry, catheter, zones, targets and stages.

`Phantom.load(name_or_dir)` reads a phantom folder (phantom.yaml + mask.png) as written;
`Phantom.build(dir)` recomputes everything derived from the mask and the editable fields;
`Phantom.from_mask(...)` runs the pipeline in memory; `save(dir)` writes the folder atomically.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import networkx as nx
import numpy as np
from scipy.spatial import cKDTree

from gwtool.phantom import schema as S
from gwtool.phantom.bundled import resolve
from gwtool.phantom.camera import Camera
from gwtool.phantom.centreline_distance import CentrelineDistance
from gwtool.phantom.persist import read_folder, read_source, write_folder
from gwtool.phantom.targets import Target, main_distance
from gwtool.phantom.zones import zone_of as zone_at_distance


@dataclass
class Phantom:
    """A vessel phantom in image pixels (x = column, y = row); see docs/contracts.md, gwtool.phantom."""

    id: str
    mask: np.ndarray = field(repr=False)
    mm_per_px: float
    depth_mm: float
    entry_px: np.ndarray
    entry_direction: np.ndarray
    catheter_path_px: np.ndarray = field(repr=False)
    catheter_inner_diameter_mm: float
    graph: nx.DiGraph = field(repr=False)
    vessels: list = field(repr=False)
    zones: dict[str, list[float]]
    targets: dict[str, Target] = field(repr=False)
    stages: dict[str, list[str]]
    doc: S.PhantomDoc = field(repr=False)
    folder: Path | None = None
    image: np.ndarray | None = field(default=None, repr=False)
    hash: str = ""
    warnings: list[str] = field(default_factory=list)  # what the user should check (ignored structures, loops)
    notes: list[str] = field(default_factory=list)  # what was decided for them (entry found, scale assumed)
    _distance: object = field(default=None, repr=False)
    _zone_index: tuple | None = field(default=None, repr=False)

    # ----- 3D -----------------------------------------------------------------------------
    @property
    def is_3d(self) -> bool:
        return self.doc.three_d is not None

    @property
    def tubes_mm(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """3D centreline tree: [(points (k, 3) mm, radii (k,) mm)]; empty for a 2D phantom."""
        if self.doc.three_d is None:
            return []
        return [(np.asarray(t.points_mm, float), np.asarray(t.radii_mm, float)) for t in self.doc.three_d.tubes]

    @property
    def camera(self):
        """The perspective camera of a 3D phantom (gwtool.phantom.camera.Camera), None for 2D."""
        if self.doc.three_d is None:
            return None
        return Camera.from_doc(self.doc.three_d.camera)

    @property
    def entry_mm(self) -> np.ndarray:
        """Ostium in world mm (3,): the 3D tree's ostium, or (x, y, 0) * mm_per_px in 2D."""
        if self.doc.three_d is not None:
            return np.asarray(self.doc.three_d.entry_mm, float)
        return np.array([*(self.entry_px * self.mm_per_px), 0.0])

    @property
    def catheter_path_mm(self) -> np.ndarray:
        """Catheter centreline in world mm (k, 3), last point = entry (2D: the pixel path scaled, z = 0)."""
        if self.doc.three_d is not None:
            return np.asarray(self.doc.three_d.catheter_path_mm, float)
        p = self.catheter_path_px * self.mm_per_px
        return np.column_stack([p, np.zeros(len(p))])

    def project(self, points_mm) -> np.ndarray:
        """Image pixels (k, 2) of points in mm: the camera for 3D, x/mm_per_px, y/mm_per_px for 2D."""
        p = np.asarray(points_mm, float)
        if self.is_3d:
            return self.camera.project(p)
        return p[..., :2] / self.mm_per_px

    # ----- queries ------------------------------------------------------------------------
    def distance_to_goal_px(self, point_px, target: str | Target) -> float | np.ndarray:
        """Path distance (px) along the centreline from the centreline point nearest `point_px` to the target."""
        tg = self.targets[target] if isinstance(target, str) else target
        if self._distance is None:
            self._distance = CentrelineDistance(self.graph)
        return self._distance.distance(point_px, tg.edge, tg.index)

    def main_distance_px(self, point_px) -> float | np.ndarray:
        """Path distance (px) along the main vessel of the centreline point nearest a point (2,) -> float, or
        points (n, 2) -> (n,): a side branch counts at its origin (the measure the zones are intervals of)."""
        if self._zone_index is None:
            points, dist = [], []
            for u, v, data in self.graph.edges(data=True):
                poly = np.asarray(data["polyline"], float)
                points.append(poly)
                dist += [main_distance(self.graph, self.vessels, (u, v), i) for i in range(len(poly))]
            self._zone_index = (cKDTree(np.concatenate(points)), np.asarray(dist))
        tree, dist = self._zone_index
        p = np.asarray(point_px, float)
        along = dist[tree.query(p[..., :2])[1]]
        return float(along) if p.ndim == 1 else along

    def zone_of(self, point_px) -> str | np.ndarray:
        """Zone (proximal/medial/distal) of a point (2,) -> str, or of points (n, 2) -> (n,) str: the paper's
        zones are intervals of path length along the main vessel (Figure 2a; `main_distance_px`)."""
        along = self.main_distance_px(point_px)
        if np.ndim(along) == 0:
            return zone_at_distance(float(along), self.zones)
        return np.array([zone_at_distance(float(d), self.zones) for d in along], dtype=str)

    @property
    def name(self) -> str:
        return self.id

    @property
    def main_length_px(self) -> float:
        return float(self.vessels[0].length_px)

    # ----- construction -------------------------------------------------------------------
    # The centreline pipeline (gwtool.phantom.build: skan, which compiles with numba, seconds to import) is
    # imported by from_mask and build only, so loading a phantom as written stays fast.
    @classmethod
    def from_mask(cls, mask: np.ndarray, doc: S.PhantomDoc, image: np.ndarray | None = None,
                  path: object = None) -> "Phantom":
        """Run the centreline pipeline on `mask` with the editable settings of `doc`; derive the rest."""
        from gwtool.phantom.build import build_phantom

        return build_phantom(cls, mask, doc, image=image, path=path)

    @classmethod
    def load(cls, name_or_dir: str | os.PathLike) -> "Phantom":
        """A bundled phantom by name, or a folder holding phantom.yaml (as written: no recomputation)."""
        return read_folder(cls, resolve(name_or_dir))

    @classmethod
    def build(cls, folder: str | os.PathLike) -> "Phantom":
        """Recompute the derived parts of a folder's phantom.yaml from its mask and editable fields."""
        from gwtool.phantom.build import build_phantom

        doc, mask, yml, digest = read_source(Path(folder))
        for t in (doc.targets or {}).values():
            t.path_px = t.subgoals_px = t.terminals_px = None
        ph = build_phantom(cls, mask, doc, path=yml)
        ph.folder, ph.hash = Path(folder), digest
        return ph

    def save(self, folder: str | os.PathLike, extra_files: dict[str, bytes] | None = None) -> Path:
        """Write phantom.yaml, mask.png (and `extra_files`) into `folder` via a temporary folder."""
        return write_folder(self, Path(folder), extra_files or {})

    def summary_rows(self) -> list[tuple[str, str, str, str, str, str]]:
        """(target, zone, vessel, path mm, subgoals, terminals) per target."""
        return [(n, t.zone, str(t.vessel), f"{t.path_length_px * self.mm_per_px:.1f}",
                 str(len(t.subgoals_px)), str(len(t.terminals_px))) for n, t in self.targets.items()]

