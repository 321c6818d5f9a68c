"""The 3D phantom: pinhole camera geometry, the bundled rca3d (tubes, camera, projected mask and targets)."""

from __future__ import annotations

import numpy as np
import pytest

from gwtool.phantom import Phantom
from gwtool.phantom.camera import Camera
from gwtool.phantom.generate import TreeTruth
from gwtool.phantom.rca3d import TAKEOFF_MAX_DEG, TARGETS, rca3d_camera, rca3d_tubes, target_points_mm
from gwtool.phantom.topology import compare_topology


def test_pinhole_projection():
    cam = Camera.look_at((0, 0, -200.0), (0, 0, 0), width_px=501, height_px=401, focal_px=500.0)
    assert cam.project([0, 0, 0]) == pytest.approx([250.0, 200.0])
    assert cam.project([20.0, -10.0, 0.0]) == pytest.approx([250.0 + 500 * 20 / 200, 200.0 - 500 * 10 / 200])
    assert cam.project([20.0, 0.0, 200.0]) == pytest.approx([250.0 + 500 * 20 / 400, 200.0])  # farther = smaller
    # a 10 mm segment along the viewing direction: a dot at the centre, a short streak off-centre
    seg = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 10.0]])
    off = seg + [60.0, 0.0, 0.0]
    assert np.linalg.norm(np.diff(cam.project(seg), axis=0)) < 1e-9
    assert 6.0 < np.linalg.norm(np.diff(cam.project(off), axis=0)) < 8.0  # f*60*(1/200-1/210) = 7.1 px
    assert cam.mm_per_px_at([0, 0, 0]) == pytest.approx(0.4)
    back = Camera.from_doc(cam.to_doc())
    assert np.allclose(back.project([[5.0, 7.0, 30.0]]), cam.project([[5.0, 7.0, 30.0]]))


@pytest.fixture(scope="module")
def rca():
    return Phantom.load("rca3d")


def test_bundled_rca3d(rca):
    assert rca.is_3d and rca.camera is not None
    tubes = rca.tubes_mm
    assert len(tubes) == 5 and all(p.shape[1] == 3 and len(p) == len(r) for p, r in tubes)
    # wavy walls: the radius ripples by 12 % (a sine: relative std 0.085) about its 6 mm running mean
    for _, r in tubes:
        ripple = r[12:-12] - np.convolve(r, np.ones(12) / 12, mode="same")[12:-12]
        assert 0.06 < np.std(ripple) / r.mean() < 0.11
    assert rca.project(rca.entry_mm) == pytest.approx(rca.entry_px, abs=2.5)
    cp = rca.catheter_path_mm
    assert np.allclose(cp[-1], rca.entry_mm, atol=1e-3) and np.linalg.norm(cp[0] - cp[-1]) >= 300 - 0.01
    # targets are the projections of the 3D targets, snapped to the projected centreline
    tp = target_points_mm(rca3d_tubes())
    for name in TARGETS:
        assert np.linalg.norm(rca.targets[name].position_px - rca.project(tp[name])) < 3.0
    assert rca.stages["distal"][:2] == ["dist-main", "dist-side"]
    assert [rca.targets[n].zone for n in ("prox-main", "med-main", "dist-main")] == ["proximal", "medial", "distal"]
    # perspective: the projected main vessel is shorter than its 3D length at the nominal scale
    main3d = tubes[0][0]
    length3d = np.linalg.norm(np.diff(main3d, axis=0), axis=1).sum()
    assert rca.main_length_px * rca.mm_per_px < 0.97 * length3d


def test_rca3d_side_branches_leave_antegrade(rca):
    # Each branch's first 2 mm against its parent's tangent (+-2 mm) at the origin, read from the bundled
    # file (0.5 mm spacing). A branch leaving backwards (> 90 deg: RV 95, AM 121 before) cannot be entered
    # with the 45-deg angled tip; the conus at 78 deg could.
    (main, _), *branches = rca.tubes_mm
    angles = []
    for pts, _ in branches:
        i = int(np.argmin(np.linalg.norm(main - pts[0], axis=1)))
        assert np.linalg.norm(main[i] - pts[0]) < 0.3  # the branch starts on the RCA's centreline
        t = main[i + 4] - main[i - 4]
        d = pts[4] - pts[0]
        angles.append(float(np.degrees(np.arccos(t @ d / np.linalg.norm(t) / np.linalg.norm(d)))))
    print("take-off angles (conus, RV, AM, PLV):", np.round(angles, 1))
    assert all(20.0 <= a <= TAKEOFF_MAX_DEG for a in angles), angles


def test_rca3d_projection_imports_to_the_projected_topology(rca):
    tubes, cam = rca3d_tubes(), rca3d_camera()
    truth = TreeTruth(entry_px=cam.project(tubes["RCA"].points_mm[0]),
                      bifurcations_px=np.array([cam.project(t.points_mm[0]) for t in tubes.values() if t.parent]),
                      ends_px=np.array([cam.project(t.points_mm[-1]) for t in tubes.values()]),
                      lengths_px={"RCA": float(np.linalg.norm(np.diff(cam.project(tubes["RCA"].points_mm), axis=0),
                                                              axis=1).sum())}, targets_px={})
    rep = compare_topology(rca, truth)
    assert rep.ok, rep.text()


def test_2d_phantom_world_frame():
    ph = Phantom.load("lad2d")
    assert not ph.is_3d and ph.tubes_mm == [] and ph.camera is None
    pts_px = np.array([[10.0, 20.0], [300.5, 200.25]])
    mm = np.column_stack([pts_px * ph.mm_per_px, np.zeros(2)])
    assert np.allclose(ph.project(mm), pts_px)
    assert np.allclose(ph.entry_mm[:2], ph.entry_px * ph.mm_per_px) and ph.entry_mm[2] == 0
    assert np.allclose(ph.catheter_path_mm[:, :2], ph.catheter_path_px * ph.mm_per_px)
