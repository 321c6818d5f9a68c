"""A 3D phantom from a surface model, built the way rca3d is: tubes in mm, a camera, the projected lumen.

The camera looks along the tree's direction of least extent (the third principal axis, so the
tree is seen face-on with the least foreshortening and overlap) with rca3d's focal length and
its scale at the tree (~0.33 mm/px, so goal radii and subgoal spacing mean the same in mm); the
image is as large as the tree needs (it spans ~80 % of it), at most MAX_SIDE px (a larger tree
is seen from farther away). The lumen mask, targets,
subgoals and terminals live in that image, so the 2D task code runs unchanged; the simulator
takes the tubes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gwtool.errors import GwtoolError
from gwtool.phantom import schema as S
from gwtool.phantom.build import catheter_path
from gwtool.phantom.camera import Camera
from gwtool.phantom.mesh_import import mesh_tube_tree
from gwtool.phantom.persist import check_output_folder, encode_png
from gwtool.phantom.phantom import Phantom
from gwtool.phantom.preview import render_preview
from gwtool.phantom.rca3d import Rca3dParams, Tube3D, project_coverage
from gwtool.phantom.render import render_photo
from gwtool.polyline import arc_length, points_at

CATHETER_LENGTH_MM = 300.0
FILL = 0.8  # fraction of the image the projected tree spans
STEP_MM = 0.05  # centreline sampling for the projection (as rca3d)
MIN_SIDE, MAX_SIDE = 160, 1024
NOMINAL_MM_PER_PX = (Rca3dParams.camera_distance_mm + 10.0) / Rca3dParams.focal_px  # rca3d's, at its tree centre


def view_camera(points_mm: np.ndarray, focal_px: float = Rca3dParams.focal_px) -> Camera:
    """Camera facing the tree along its least principal axis at rca3d's scale, the image fitted to the tree."""
    c = points_mm.mean(axis=0)
    _, _, vt = np.linalg.svd(points_mm - c, full_matrices=False)
    axis = vt[2] if vt[2][2] >= 0 else -vt[2]  # look along +z where possible, like rca3d
    extent = float(np.ptp((points_mm - c) @ vt[:2].T, axis=0).max())
    size = int(np.clip(np.ceil(extent / (NOMINAL_MM_PER_PX * FILL)), MIN_SIDE, MAX_SIDE))
    dist = max(focal_px * NOMINAL_MM_PER_PX, focal_px * extent / (FILL * size))
    return Camera.look_at(c - dist * axis, c, up=tuple(-vt[1]), width_px=size, height_px=size, focal_px=focal_px)


def _resample(points: np.ndarray, radii: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Centreline points and radii every `step` mm along the points (the end where it falls on the grid)."""
    arc = arc_length(points)
    sampled = points_at(np.column_stack([points, radii]), np.arange(0.0, arc[-1] + 1e-9, step), arc)
    return sampled[:, :3], sampled[:, 3]


def import_mesh(path: str | Path, out_dir=None, entry_mm=None, name: str | None = None, description: str = "",
                preview: bool = True, write: bool = True):
    """Tube tree, camera and projected 2D phantom of a surface model; written like `import_image` writes."""
    path = Path(path)
    if write and out_dir is not None:
        check_output_folder(Path(out_dir))
    if entry_mm is not None and len(entry_mm) != 3:
        raise GwtoolError("the entry of a surface model is X,Y,Z in mm", path)
    tree = mesh_tube_tree(path, entry_mm)
    tubes = {}
    for i, (n, par, pts, rad) in enumerate(zip(tree.names, tree.parents, tree.points_mm, tree.radii_mm)):
        fine, r = _resample(pts, rad, STEP_MM)
        tubes[n] = Tube3D(n, None if par is None else tree.names[par], fine, np.arange(len(fine)) * STEP_MM, r)
    cam = view_camera(np.vstack([t.points_mm for t in tubes.values()]))
    coverage = project_coverage(tubes, cam)
    main = tubes[tree.names[0]]
    entry = main.points_mm[0]
    k = min(len(main.points_mm) - 1, int(2.0 / STEP_MM))
    direction = (main.points_mm[k] - entry) / max(np.linalg.norm(main.points_mm[k] - entry), 1e-9)
    sub = int(round(0.5 / STEP_MM))  # 0.5 mm spacing in the file, as rca3d
    three_d = S.ThreeDDoc(
        tubes=[S.TubeDoc(name=t.name, points_mm=[tuple(round(float(v), 3) for v in q) for q in t.points_mm[::sub]],
                         radii_mm=[round(float(r), 4) for r in t.radii_mm[::sub]]) for t in tubes.values()],
        camera=cam.to_doc(), entry_mm=tuple(round(float(v), 3) for v in entry),
        catheter_path_mm=[tuple(round(float(v), 3) for v in q)
                          for q in catheter_path(entry, direction, CATHETER_LENGTH_MM, step_px=5.0)])
    centre = np.vstack([t.points_mm for t in tubes.values()]).mean(axis=0)
    name = name or path.stem
    doc = S.PhantomDoc(name=name, description=description or f"3D phantom from {path.name} ({len(tubes)} vessels)",
                       image="image.png", mm_per_px=round(float(cam.mm_per_px_at(centre)), 4),
                       entry_px=tuple(float(v) for v in cam.project(entry)), three_d=three_d)
    ph = Phantom.from_mask(coverage >= 0.5, doc, path=path)
    bif3d = sum(1 for par in tree.parents if par is not None)
    bif2d = sum(1 for n in ph.graph if ph.graph.out_degree(n) >= 2)
    if bif2d != bif3d:
        ph.warnings.append(f"the projection has {bif2d} branch points for the model's {bif3d} (vessels overlap in "
                           f"the camera image): check preview.png")
    ph.notes = tree.notes + [f"voxel size {tree.pitch_mm:.3g} mm; model units taken as mm"] + ph.notes
    if write:
        photo = render_photo(coverage, seed=0)
        extra = {"image.png": encode_png(photo[..., ::-1])}
        if preview:
            extra["preview.png"] = render_preview(ph, photo.astype(np.float32) / 255)
        ph.save(Path(out_dir) if out_dir is not None else Path.cwd() / name, extra_files=extra)
    return ph
