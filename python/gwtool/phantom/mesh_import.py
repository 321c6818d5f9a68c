"""Surface models of vessel trees (.stl/.obj/.ply via trimesh, .vtk/.vtu via meshio, .vtp via vtk) -> tubes with radii.

The closed surface (open inlets and outlets are capped first) is voxelised and filled, its
skeleton (scikit-image, 3D) becomes the centreline graph of graph.py (skan paths, spur pruning,
smoothing), radii come from the Euclidean distance transform, and the tree is oriented from the
ostium: the given `--entry x,y,z`, else the widest vessel end. Model units are millimetres.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import meshio
import networkx as nx
import numpy as np
import trimesh
from scipy import ndimage as ndi
from skimage.morphology import skeletonize

from gwtool.errors import GwtoolError
from gwtool.phantom.graph import GraphParams, centreline_graph
from gwtool.phantom.vessels import orient_tree, vessel_polyline

MESH_SUFFIXES = (".stl", ".obj", ".ply", ".vtk", ".vtu", ".vtp")


@dataclass
class MeshImportParams:
    """Voxelisation: about `voxels_per_radius` voxels across the median vessel radius, within a voxel budget."""

    voxels_per_radius: float = 4.0
    max_voxels: int = 6_000_000
    max_faces: int = 2_000_000
    max_extent_mm: float = 2000.0
    min_extent_mm: float = 2.0


@dataclass
class TubeTree3D:
    """Vessels of a 3D tree: names, parent index, points (k, 3) mm from their origin, radii (k,) mm."""

    names: list[str]
    parents: list[int | None]
    points_mm: list[np.ndarray]
    radii_mm: list[np.ndarray]
    pitch_mm: float
    notes: list[str]


def load_mesh(path: Path, p: MeshImportParams):
    """The surface as a trimesh.Trimesh; GwtoolError naming the file when it is unreadable or empty."""
    if not path.is_file():
        raise GwtoolError("no such surface model file", path)
    try:
        if path.suffix.lower() == ".vtp":
            mesh = _read_vtp(path)
        elif path.suffix.lower() in (".vtk", ".vtu"):
            m = meshio.read(path)
            tri = [c.data for c in m.cells if c.type == "triangle"]
            mesh = trimesh.Trimesh(m.points[:, :3], np.vstack(tri) if tri else np.zeros((0, 3), int), process=True)
        else:
            mesh = trimesh.load(path, force="mesh", process=True)
    except GwtoolError:
        raise
    except Exception as exc:  # the readers raise many types on malformed files
        raise GwtoolError(f"cannot read the surface model ({type(exc).__name__})", path) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise GwtoolError("surface model has no triangles", path)
    if len(mesh.faces) > p.max_faces:
        raise GwtoolError(f"surface model has {len(mesh.faces)} triangles, over the {p.max_faces} limit", path)
    if not np.isfinite(mesh.vertices).all():
        raise GwtoolError("surface model has non-finite vertex coordinates", path)
    ext = float(np.ptp(mesh.vertices, axis=0).max())
    if not p.min_extent_mm <= ext <= p.max_extent_mm:
        raise GwtoolError(f"surface model spans {ext:g} mm (units are mm; {p.min_extent_mm:g} to "
                          f"{p.max_extent_mm:g} mm)", path)
    return mesh


def _read_vtp(path: Path):
    """VTK XML PolyData through the vtk package (optional: `pip install vtk`), triangulated."""
    try:
        import vtk
        from vtk.util.numpy_support import vtk_to_numpy
    except ImportError:
        raise GwtoolError("reading .vtp needs the vtk package (pip install vtk), or save the model as .stl", path) from None
    # vtk reports a malformed file on stderr and returns an empty output: its messages go to a string
    # window instead, and an ERROR there becomes this reader's one-line error.
    window, verbosity = vtk.vtkOutputWindow.GetInstance(), vtk.vtkLogger.GetCurrentVerbosityCutoff()
    captured = vtk.vtkStringOutputWindow()
    vtk.vtkOutputWindow.SetInstance(captured)
    vtk.vtkLogger.SetStderrVerbosity(vtk.vtkLogger.VERBOSITY_OFF)
    try:
        reader = vtk.vtkXMLPolyDataReader()
        reader.SetFileName(str(path))
        tri = vtk.vtkTriangleFilter()
        tri.SetInputConnection(reader.GetOutputPort())
        tri.Update()
    finally:
        vtk.vtkOutputWindow.SetInstance(window)
        vtk.vtkLogger.SetStderrVerbosity(verbosity)
    poly = tri.GetOutput()
    if "ERROR" in captured.GetOutput():
        raise GwtoolError("cannot read the surface model (malformed VTK XML PolyData)", path)
    if poly.GetNumberOfPoints() == 0:
        raise GwtoolError("surface model has no triangles", path)
    faces = vtk_to_numpy(poly.GetPolys().GetConnectivityArray()).reshape(-1, 3)
    return trimesh.Trimesh(vtk_to_numpy(poly.GetPoints().GetData()), faces, process=True)


def cap_open_ends(mesh) -> int:
    """Close each boundary loop (an open inlet or outlet) with a fan around its centroid; returns how many."""
    edges = mesh.edges_sorted
    uniq, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = uniq[counts == 1]
    if len(boundary) == 0:
        return 0
    g = nx.Graph([tuple(e) for e in boundary])
    verts, faces = [mesh.vertices], [mesh.faces]
    n, loops = len(mesh.vertices), 0
    for comp in nx.connected_components(g):
        sub = g.subgraph(comp)
        try:
            cycle = [u for u, _ in nx.find_cycle(sub)]
        except nx.NetworkXNoCycle:
            continue
        c = mesh.vertices[cycle].mean(axis=0)
        verts.append(c[None])
        faces.append(np.array([[cycle[i], cycle[(i + 1) % len(cycle)], n] for i in range(len(cycle))]))
        n, loops = n + 1, loops + 1
    capped = trimesh.Trimesh(np.vstack(verts), np.vstack(faces), process=True)
    trimesh.repair.fix_normals(capped)
    mesh.vertices, mesh.faces = capped.vertices, capped.faces
    return loops


def voxelise(mesh, pitch: float) -> tuple[np.ndarray, np.ndarray]:
    """Filled occupancy volume (i, j, k) and the world position (mm) of voxel (0, 0, 0)."""
    vox = mesh.voxelized(pitch)
    vol = ndi.binary_fill_holes(np.pad(vox.matrix, 1))
    origin = np.asarray(vox.transform)[:3, 3] - pitch
    return vol, origin


def _pitch(mesh, p: MeshImportParams, path: Path) -> float:
    """Voxel size: a coarse pass measures the median radius, then ~voxels_per_radius voxels across it."""
    ext = np.ptp(mesh.bounds, axis=0)
    coarse = float(ext.max()) / 120
    vol, _ = voxelise(mesh, coarse)
    skel = skeletonize(vol)
    if skel.sum() < 3:
        raise GwtoolError("surface model has no tube-like interior (is it closed?)", path)
    r = float(np.median(ndi.distance_transform_edt(vol)[skel > 0])) * coarse
    budget = float((np.prod(ext) / p.max_voxels) ** (1 / 3))
    return max(r / p.voxels_per_radius, budget, float(ext.max()) / 600)


def mesh_tube_tree(path: str | Path, entry_mm=None, p: MeshImportParams | None = None) -> TubeTree3D:
    """Centreline tubes (mm) of the vessel tree in a surface model, vessel 0 from the ostium."""
    p = p or MeshImportParams()
    path = Path(path)
    mesh = load_mesh(path, p)
    notes = []
    capped = cap_open_ends(mesh)
    if capped:
        notes.append(f"{capped} open end(s) of the surface capped")
    if not mesh.is_watertight:
        raise GwtoolError("surface model is not closed even after capping its open ends (holes or "
                          "self-intersections); repair it (e.g. in MeshLab) and try again", path)
    try:
        pitch = _pitch(mesh, p, path)
        vol, origin = voxelise(mesh, pitch)
    except ValueError as exc:  # trimesh's subdivision gives up on degenerate surfaces
        raise GwtoolError(f"cannot voxelise the surface model ({exc})", path) from None
    radius = np.maximum(ndi.distance_transform_edt(vol) - 0.5, 0.0)  # voxels, like graph.radius_field
    g = centreline_graph(vol, radius, GraphParams(smooth_sigma_px=2.0))
    if g.number_of_edges() == 0:
        raise GwtoolError("surface model has no centreline (the interior is a speck)", path)
    def world(a: np.ndarray) -> np.ndarray:  # graph points are (k, j, i) of the (i, j, k) = (x, y, z) volume
        return origin + np.asarray(a)[..., ::-1] * pitch

    ends = [n for n in g if g.degree(n) == 1]
    if entry_mm is not None:
        e = np.asarray(entry_mm, float)
        if e.shape != (3,) or not np.isfinite(e).all():
            raise GwtoolError("the entry of a surface model is X,Y,Z in mm", path)
        entry = min(ends, key=lambda n: float(np.linalg.norm(world(g.nodes[n]["xy"]) - e)))
        d = float(np.linalg.norm(world(g.nodes[entry]["xy"]) - e))
        if d > 3.0 * g.nodes[entry]["radius"] * pitch + 2.0:
            raise GwtoolError(f"entry ({', '.join(f'{v:g}' for v in entry_mm)}) is {d:.1f} mm from the nearest "
                              f"vessel end; give a point at an open end (the ostium)", path)
    else:
        # the widest vessel at its end: the median radius of the end's edge (the end node's own radius
        # depends on the shape of the cap)
        entry = max(ends, key=lambda n: float(np.median(g.edges[n, next(iter(g.neighbors(n)))]["radii"])))
        x = world(g.nodes[entry]["xy"])
        notes.append(f"ostium found at ({x[0]:.1f}, {x[1]:.1f}, {x[2]:.1f}) mm (the widest vessel end); "
                     f"pass --entry X,Y,Z to choose another")
    t, vessels, warnings = orient_tree(g, entry)
    notes += warnings
    pts = [world(vessel_polyline(t, v)) for v in vessels]
    rad = [np.concatenate([t.edges[e]["radii"] if i == 0 else t.edges[e]["radii"][1:] for i, e in enumerate(v.edges)])
           * pitch for v in vessels]
    return TubeTree3D([f"v{v.id}" for v in vessels], [v.parent for v in vessels], pts, rad, pitch, notes)
