"""Generate the bundled phantoms: render lad2d as a camera-like photo, import it through the same
pipeline as a user's photo, place the parametric targets/zones, and check the imported topology.

    PYTHONPATH=python python scripts/make_phantoms.py [--out phantoms] [--only lad2d|rca3d]
    # a lad2d variant with a tighter stenosis and another photo noise draw, written elsewhere:
    PYTHONPATH=python python scripts/make_phantoms.py --only lad2d --out /tmp/variants \
        --stenosis-mm 1.2 --obstruction-mm 1.1 --seed 3
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from gwtool.phantom.generate import rasterise, sample_tree, tree_truth
from gwtool.phantom.lad2d import Lad2dParams, lad2d_specs
from gwtool.phantom.persist import encode_png
from gwtool.phantom.render import coverage_from_supersampled, render_photo
from gwtool.phantom.topology import compare_topology


def make_lad2d(out: Path, p: Lad2dParams | None = None, seed: int = 0) -> None:
    from gwtool.phantom import import_image

    p = p or Lad2dParams()
    specs = lad2d_specs(p)
    tree = sample_tree(specs)
    truth = tree_truth(specs, tree, p.mm_per_px)
    ss = 4
    photo = render_photo(coverage_from_supersampled(rasterise(tree, p.size_px, p.mm_per_px, ss), ss), seed=seed)
    folder = out / "lad2d"
    folder.mkdir(parents=True, exist_ok=True)
    img_path = folder / "image.png"
    img_path.write_bytes(encode_png(photo[..., ::-1]))
    zones = {"proximal": (0.0, p.zones_mm[0] / p.mm_per_px), "medial": (p.zones_mm[0] / p.mm_per_px, p.zones_mm[1] / p.mm_per_px),
             "distal": (p.zones_mm[1] / p.mm_per_px, 1e6)}
    ph = import_image(img_path, folder, mm_per_px=p.mm_per_px, name="lad2d", depth_mm=p.depth_mm,
                      targets={k: tuple(v) for k, v in truth.targets_px.items()}, zones=zones,
                      description="2D LAD phantom like the paper's PCI trainer (rendered photo, scripts/make_phantoms.py)")
    report = compare_topology(ph, truth)
    print(report.text())
    for w in ph.warnings:
        print("warning:", w)
    for row in ph.summary_rows():
        print("  ".join(row))
    print("stages:", ph.stages)
    if not report.ok:
        sys.exit("lad2d: imported topology differs from the parametric one")


def make_rca3d(out: Path, p=None, seed: int = 1) -> None:
    from gwtool.phantom import import_image
    from gwtool.phantom import schema as S
    from gwtool.phantom.build import catheter_path
    from gwtool.phantom.generate import TreeTruth
    from gwtool.phantom.rca3d import (Rca3dParams, project_coverage, rca3d_camera, rca3d_tubes, target_points_mm,
                                      zones_px)

    p = p or Rca3dParams()
    tubes, cam = rca3d_tubes(p), rca3d_camera(p)
    photo = render_photo(project_coverage(tubes, cam), seed=seed)
    folder = out / "rca3d"
    folder.mkdir(parents=True, exist_ok=True)
    img_path = folder / "image.png"
    img_path.write_bytes(encode_png(photo[..., ::-1]))
    rca = tubes["RCA"]
    entry_mm = rca.points_mm[0]
    direction = rca.points_mm[40] - entry_mm
    direction /= np.linalg.norm(direction)
    cath_mm = catheter_path(entry_mm, direction, 300.0, step_px=5.0)
    sub = 10  # 0.5 mm spacing in the file
    three_d = S.ThreeDDoc(
        tubes=[S.TubeDoc(name=t.name, points_mm=[tuple(round(float(v), 3) for v in q) for q in t.points_mm[::sub]],
                         radii_mm=[round(float(r), 4) for r in t.radii_mm[::sub]]) for t in tubes.values()],
        camera=cam.to_doc(), entry_mm=tuple(round(float(v), 3) for v in entry_mm),
        catheter_path_mm=[tuple(round(float(v), 3) for v in q) for q in cath_mm])
    centre = np.vstack([t.points_mm for t in tubes.values()]).mean(axis=0)
    mm_per_px = round(float(cam.mm_per_px_at(centre)), 4)
    targets = {k: tuple(cam.project(v)) for k, v in target_points_mm(tubes, p).items()}
    ph = import_image(img_path, folder, entry_px=tuple(cam.project(entry_mm)), mm_per_px=mm_per_px, name="rca3d",
                      targets=targets, three_d=three_d, zones=zones_px(tubes, cam, p),
                      description="3D RCA tree with wavy walls seen by a perspective camera (scripts/make_phantoms.py)")
    truth = TreeTruth(entry_px=cam.project(entry_mm),
                      bifurcations_px=np.array([cam.project(t.points_mm[0]) for t in tubes.values() if t.parent]),
                      ends_px=np.array([cam.project(t.points_mm[-1]) for t in tubes.values()]),
                      lengths_px={"RCA": float(np.linalg.norm(np.diff(cam.project(rca.points_mm), axis=0), axis=1).sum())},
                      targets_px=targets)
    report = compare_topology(ph, truth)
    print(report.text())
    for row in ph.summary_rows():
        print("  ".join(row))
    print("stages:", ph.stages)
    if not report.ok:
        sys.exit("rca3d: imported topology differs from the projected parametric one")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent.parent / "phantoms")
    ap.add_argument("--only", choices=["lad2d", "rca3d"])
    ap.add_argument("--seed", type=int, default=None, help="photo noise/texture seed (default: the bundled one)")
    ap.add_argument("--stenosis-mm", type=float, default=Lad2dParams.stenosis_diameter_mm)
    ap.add_argument("--ostium-mm", type=float, default=Lad2dParams.med_side_ostium_mm, help="med-side ostium")
    ap.add_argument("--obstruction-mm", type=float, default=Lad2dParams.distal_obstruction_mm)
    ap.add_argument("--wave", type=float, default=None, help="rca3d relative wall ripple (default 0.12)")
    a = ap.parse_args()
    if a.only in (None, "lad2d"):
        p = Lad2dParams(stenosis_diameter_mm=a.stenosis_mm, med_side_ostium_mm=a.ostium_mm,
                        distal_obstruction_mm=a.obstruction_mm)
        make_lad2d(a.out, p, seed=0 if a.seed is None else a.seed)
    if a.only in (None, "rca3d"):
        from gwtool.phantom.rca3d import Rca3dParams

        rp = Rca3dParams() if a.wave is None else Rca3dParams(wave_amplitude=a.wave)
        make_rca3d(a.out, rp, seed=1 if a.seed is None else a.seed)


if __name__ == "__main__":
    main()
