"""Import quality on synthetic images of known centrelines under increasing degradation.

Each level adds noise, blur, uneven light and clutter (dark blobs, scratches, a wire-like line)
to a dark-vessel rendering of a tree with 1.5-6 px radii. Both segmentation methods run on the
same images in the same process: `threshold` (illumination correction + threshold, the method
before issue 15) and `vesselness`. Reported per level and method: centreline recall and precision
(fraction of true / imported centreline points within 1 px of the other), median radius error
(px) at matched points, and import time (segmentation + centreline graph). The last line is the
vesselness method at the default level.

    PYTHONPATH=python python benchmarks/import_quality.py [--seeds 3] [--level 2]
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
from scipy.spatial import cKDTree

from gwtool.errors import GwtoolError
from gwtool.phantom import schema as S
from gwtool.phantom.generate import VesselSpec, rasterise, sample_tree
from gwtool.phantom.phantom import Phantom
from gwtool.phantom.render import coverage_from_supersampled
from gwtool.phantom.segment import SegmentParams, segment_lumen

LEVELS = [  # noise std, blur sigma px, light falloff, clutter items
    (0.01, 0.5, 0.0, 0), (0.03, 1.0, 0.2, 3), (0.05, 1.5, 0.4, 6), (0.08, 2.0, 0.6, 10), (0.12, 2.5, 0.8, 15)]
CONTRAST = 0.35  # vessel darkening at full coverage
SIDE = 400


def specs() -> list[VesselSpec]:
    return [VesselSpec(name="main", points_mm=[(0.0, 80.0), (150.0, 140.0), (300.0, 260.0), (390.0, 380.0)],
                       length_mm=420.0, diameter_mm=(12.0, 7.0)),
            VesselSpec(name="a", parent="main", origin_mm=90.0, angle_deg=-50.0, bend_deg=30.0, length_mm=160.0,
                       diameter_mm=(7.0, 4.0)),
            VesselSpec(name="b", parent="main", origin_mm=180.0, angle_deg=55.0, bend_deg=-25.0, length_mm=150.0,
                       diameter_mm=(6.0, 3.0)),
            VesselSpec(name="a1", parent="a", origin_mm=70.0, angle_deg=45.0, length_mm=80.0, diameter_mm=(4.0, 3.0)),
            VesselSpec(name="c", parent="main", origin_mm=300.0, angle_deg=-45.0, length_mm=90.0,
                       diameter_mm=(5.0, 3.0))]


def render(cov: np.ndarray, level: int, seed: int) -> np.ndarray:
    import cv2

    noise, blur, falloff, clutter = LEVELS[level]
    rng = np.random.default_rng(seed)
    h, w = cov.shape
    yy, xx = np.mgrid[0:h, 0:w] / max(h, w)
    img = 0.8 * (1.0 - CONTRAST * cov.astype(np.float32))
    for _ in range(clutter):
        kind = rng.integers(3)
        c = tuple(int(v) for v in rng.integers(20, SIDE - 20, 2))
        if kind == 0:  # a dark blob (screw hole, shadow)
            cv2.circle(img, c, int(rng.integers(6, 18)), float(rng.uniform(0.3, 0.6)), -1, cv2.LINE_AA)
        elif kind == 1:  # a thin scratch (bright or dark)
            d = rng.normal(size=2) * 60
            cv2.line(img, c, (int(c[0] + d[0]), int(c[1] + d[1])), float(rng.choice([0.5, 0.95])), 1, cv2.LINE_AA)
        else:  # a wire-like dark curve
            pts = np.cumsum(rng.normal(size=(12, 2)) * 12, axis=0) + c
            cv2.polylines(img, [pts.astype(np.int32)], False, 0.45, 2, cv2.LINE_AA)
    light = 1.0 - falloff * np.clip(0.6 * xx + 0.8 * yy, 0, 1.4) / 1.4
    img = img * light
    if blur > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    img = img + rng.normal(0, noise, img.shape)
    return np.clip(img, 0, 1).astype(np.float32)


def score(ph, tree) -> tuple[float, float, float]:
    truth = np.vstack([v.points_mm[::20] for v in tree.values()])
    truth_r = np.concatenate([v.diameter_mm[::20] / 2 for v in tree.values()])
    got = np.vstack([d["polyline"] for _, _, d in ph.graph.edges(data=True)])
    got_r = np.concatenate([d["radii"] for _, _, d in ph.graph.edges(data=True)])
    dt, it = cKDTree(got).query(truth)
    dg, ig = cKDTree(truth).query(got)
    recall = float(np.mean(dt <= 1.0))
    precision = float(np.mean(dg <= 1.0))
    matched = dg <= 1.0
    r_err = float(np.median(np.abs(got_r[matched] - truth_r[ig[matched]]))) if matched.any() else float("nan")
    return recall, precision, r_err


def run_one(img, entry, method, tree):
    """(recall, precision, radius error, seconds, failed); a failed import scores 0 recall and precision."""
    t0 = time.perf_counter()
    try:
        seg = segment_lumen(img, entry_px=entry, params=SegmentParams(method=method))
        ph = Phantom.from_mask(seg.mask, S.PhantomDoc(name="bench", mm_per_px=1.0, entry_px=entry))
    except GwtoolError:
        return 0.0, 0.0, float("nan"), time.perf_counter() - t0, 1.0
    dt = time.perf_counter() - t0
    return (*score(ph, tree), dt, 0.0)


def cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--level", type=int, default=2, help="default level (its vesselness figures are the last line)")
    a = ap.parse_args()
    tree = sample_tree(specs(), step_mm=0.05)
    cov = coverage_from_supersampled(rasterise(tree, (SIDE, SIDE), 1.0, 4), 4)
    entry = tuple(float(v) for v in tree["main"].points_mm[0] + [2.0, 0.0])
    print(f"cpu: {cpu_model()}; {SIDE}x{SIDE} px, radii 1.5-6 px, contrast {CONTRAST}, {a.seeds} seeds per level")
    run_one(render(cov, 0, 0), entry, "threshold", tree)  # warm-up: numba compiles skan's kernels once
    print(f"{'level':>5} {'noise':>5} {'blur':>4} {'light':>5} {'clutter':>7}  {'method':<10} {'recall':>6} "
          f"{'precision':>9} {'radius_err_px':>13} {'import_s':>8} {'failed':>6}")
    results = {}
    for lev, (noise, blur, falloff, clutter) in enumerate(LEVELS):
        imgs = [render(cov, lev, 100 * lev + s) for s in range(a.seeds)]
        for method in ("threshold", "vesselness"):
            rows = np.array([run_one(img, entry, method, tree) for img in imgs])
            m = (rows[:, 0].mean(), rows[:, 1].mean(), float(np.nanmean(rows[:, 2])) if np.isfinite(rows[:, 2]).any()
                 else float("nan"), rows[:, 3].mean())
            results[(lev, method)] = m
            print(f"{lev:>5} {noise:>5.2f} {blur:>4.1f} {falloff:>5.1f} {clutter:>7}  {method:<10} {m[0]:>6.3f} "
                  f"{m[1]:>9.3f} {m[2]:>13.2f} {m[3]:>8.2f} {int(rows[:, 4].sum()):>3}/{len(rows)}")
    r, p, e, t = results[(a.level, "vesselness")]
    print(f"recall={r:.3f} precision={p:.3f} radius_err_px={e:.2f} import_s={t:.2f}")


if __name__ == "__main__":
    main()
