"""A closed surface of a branching tube tree of known centrelines and radii (for the mesh import tests).

The tree is a union of spheres swept along each centreline, voxelised at `pitch_mm`, smoothed and
turned into a surface by marching cubes (scikit-image), so the surface lies at the swept radius.
"""

from __future__ import annotations

import numpy as np


def tree_centrelines(step_mm: float = 0.1) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """name -> (points (k, 3) mm, radii (k,) mm): a curved main vessel (r 2.0 -> 1.6) and two side branches."""
    s = np.arange(0.0, 60.0 + 1e-9, step_mm)
    main = np.column_stack([s, 8.0 * np.sin(s / 60.0 * np.pi), 3.0 * (s / 60.0) ** 2])
    out = {"main": (main, 2.0 - 0.4 * s / 60.0)}
    for name, at, d, length, r in (("a", 20.0, (0.55, -0.75, 0.35), 24.0, 1.4), ("b", 40.0, (0.6, 0.7, -0.4), 18.0, 1.2)):
        i = int(round(at / step_mm))
        u = np.asarray(d) / np.linalg.norm(d)
        t = np.arange(0.0, length + 1e-9, step_mm)
        bend = np.column_stack([np.zeros_like(t), np.zeros_like(t), 0.02 * t ** 2 / length])
        out[name] = (main[i] + t[:, None] * u + bend, np.full(len(t), r))
    return out


def write_tree_mesh(path, pitch_mm: float = 0.25, open_end: bool = False) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Write the tree's surface (STL/OBJ/PLY by suffix); `open_end` cuts the main vessel's inlet open."""
    import trimesh
    from scipy import ndimage as ndi
    from skimage.measure import marching_cubes

    tree = tree_centrelines()
    pts = np.vstack([p for p, _ in tree.values()])
    lo = pts.min(axis=0) - 4.0
    shape = np.ceil((pts.max(axis=0) + 4.0 - lo) / pitch_mm).astype(int)
    vol = np.zeros(shape, bool)
    for p, r in tree.values():
        for q, rq in zip(p[::2], r[::2]):
            c = (q - lo) / pitch_mm
            rr = rq / pitch_mm
            a, b = np.maximum(np.floor(c - rr - 1).astype(int), 0), np.minimum(np.ceil(c + rr + 2).astype(int), shape)
            g = np.stack(np.meshgrid(*[np.arange(a[k], b[k]) for k in range(3)], indexing="ij"), axis=-1)
            vol[a[0]:b[0], a[1]:b[1], a[2]:b[2]] |= np.sum((g - c) ** 2, axis=-1) <= rr ** 2
    smooth = ndi.gaussian_filter(vol.astype(np.float32), 1.0)
    verts, faces, _, _ = marching_cubes(smooth, 0.5)
    mesh = trimesh.Trimesh(verts * pitch_mm + lo, faces, process=True)
    if open_end:  # remove the inlet cap: the triangles behind the main vessel's first point
        keep = mesh.triangles_center[:, 0] > tree["main"][0][0, 0] + 0.5
        mesh.update_faces(keep)
        mesh.remove_unreferenced_vertices()
    mesh.export(path)
    return tree
