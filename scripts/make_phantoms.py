"""Generate the bundled phantoms: render lad2d as a camera-like photo, import it through the same
pipeline as a user's photo, place the parametric targets/zones, and check the imported topology.

    PYTHONPATH=python python scripts/make_phantoms.py [--out phantoms] [--only lad2d|rca3d]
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent.parent / "phantoms")
    ap.add_argument("--only", choices=["lad2d", "rca3d"])
    a = ap.parse_args()
    if a.only in (None, "lad2d"):
        make_lad2d(a.out)


if __name__ == "__main__":
    main()
