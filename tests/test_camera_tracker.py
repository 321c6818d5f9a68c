"""Registration and tip tracking on photo-like rendered frames with a known tip: the simulated wire drawn
into the phantom's photograph through a tilted camera, under noise, blur, glare and with the catheter
in view; errors are in phantom pixels against the simulated tip (the wire's last node)."""

from __future__ import annotations

import numpy as np
import pytest

from gwtool.camera.registration import Registration
from gwtool.camera.synthetic import CameraPose, FrameStyle, Glare, SyntheticCamera
from gwtool.camera.tracker import TipTracker, TrackerConfig
from gwtool.errors import GwtoolError

try:
    from gwtool.rodsim import Wire  # noqa: F401
except ImportError:
    pytest.skip("rodsim is not built", allow_module_level=True)

from gwtool.env.env import GuidewireEnv  # noqa: E402


def _states(phantom: str, targets, steps: int, every: int):
    """(wire_px, radius_px) of the start and of every `every`-th state of expert episodes (the truth)."""
    env = GuidewireEnv(phantom=phantom, stage=None, seed=0)
    start = (env.wire_px(), env.backend.wire_radius_px())
    out = []
    for k, name in enumerate(targets):
        env.reset(seed=k, options={"target": name})
        for t in range(steps):
            _, _, term, trunc, _ = env.step(env.expert_action())
            if t % every == every - 1:
                out.append((env.wire_px(), env.backend.wire_radius_px()))
            if term or trunc:
                break
    return env.phantom, start, out


@pytest.fixture(scope="module")
def lad2d():
    return _states("lad2d", ["prox-side", "med-main", "med-side", "dist-main"], 140, 10)


@pytest.fixture(scope="module")
def rca3d():
    ph = GuidewireEnv(phantom="rca3d", stage=None).phantom
    return _states("rca3d", list(ph.targets)[:3], 120, 8)


def _errors(ph, start, states, style=FrameStyle(), pose=CameraPose(), registration="true", glare_at=None):
    cam = SyntheticCamera(ph, pose, style)
    background = cam.render(*start, seed=99)
    if registration == "true":
        reg = Registration(np.linalg.inv(cam.H), cam.size, cam.phantom_size, "points", 0.0, 4)
    else:
        reg = Registration.auto(background, ph)
    tracker = TipTracker(ph, reg, TrackerConfig(deadband_px=0.0))
    errs, lost = [], 0
    for i, (wire, radius) in enumerate(states):
        tracker.reset(background)
        glare = (glare_at(wire),) if glare_at is not None else ()
        t = tracker.track(cam.render(wire, radius, seed=i, glare=glare))
        if not t.ok:
            lost += 1
            continue
        errs.append(np.hypot(*(t.raw_tip_px - wire[-1])))
    return np.asarray(errs), lost


def _beside_tip(wire):
    """Glare 5 px beside the tip, across the wire's direction (a specular spot on the dye next to it)."""
    d = wire[-1] - wire[-3]
    n = np.array([-d[1], d[0]]) / (np.linalg.norm(d) + 1e-9)
    x, y = wire[-1] + 5 * n
    return Glare(x, y, radius_px=4.0, strength=0.7)


def _on_shaft(wire):
    """Glare on the wire halfway along its visible part (the tracker must bridge the gap)."""
    x, y = wire[-12]
    return Glare(x, y, radius_px=2.5, strength=0.8)


CONDITIONS = {
    "clean": dict(style=FrameStyle(noise_sigma=0.005, blur_px=0.0, flicker=0.0)),
    "default camera": dict(),
    "noise": dict(style=FrameStyle(noise_sigma=0.05)),
    "blur": dict(style=FrameStyle(blur_px=1.5)),
    "glare beside the tip": dict(glare_at=_beside_tip),
    "glare on the shaft": dict(glare_at=_on_shaft),
    "catheter in the ostium": dict(style=FrameStyle(catheter_extend_mm=2.0, catheter_rgb=(0.35, 0.35, 0.38),
                                                    catheter_alpha=0.8)),
    "orb registration, oblique": dict(pose=CameraPose(rotation_deg=-9, keystone=0.1, shift_px=(15, -10)),
                                      registration="orb"),
}
# p50 / p95 bounds (px) per condition: about 1.4x what was measured when the tracker was written (clean
# 0.66/1.63, default 0.90/2.04, noise 0.81/1.59, blur 1.30/2.51, glare beside the tip 3.88/5.13, glare on the
# shaft 0.90/2.04, catheter 0.96/2.05, ORB 0.69/1.65; rca3d 1.18/1.87 on the whole wire's states). A highlight next to the tip hides its last ~4 px
# (the sensor saturates there): that is what a camera sees, and the bound says so.
BOUNDS = {"clean": (1.1, 2.3), "default camera": (1.4, 2.9), "noise": (1.2, 2.3), "blur": (1.9, 3.6),
          "glare beside the tip": (5.6, 7.4), "glare on the shaft": (1.4, 2.9), "catheter in the ostium": (1.5, 2.9),
          "orb registration, oblique": (1.0, 2.3)}


@pytest.mark.parametrize("name", list(CONDITIONS))
def test_tip_error_lad2d(lad2d, name):
    ph, start, states = lad2d
    errs, lost = _errors(ph, start, states, **CONDITIONS[name])
    p50, p95 = np.percentile(errs, [50, 95])
    print(f"lad2d {name}: n={len(errs)} lost={lost} tip error p50 {p50:.2f} p95 {p95:.2f} max {errs.max():.2f} px")
    assert len(states) >= 40 and lost == 0
    assert p50 <= BOUNDS[name][0] and p95 <= BOUNDS[name][1]


def test_tip_error_rca3d_through_the_phantom_camera(rca3d):
    ph, start, states = rca3d
    errs, lost = _errors(ph, start, states)
    p50, p95 = np.percentile(errs, [50, 95])
    print(f"rca3d: n={len(errs)} lost={lost} tip error p50 {p50:.2f} p95 {p95:.2f} max {errs.max():.2f} px")
    assert len(states) >= 20 and lost == 0 and p50 <= 1.65 and p95 <= 2.8


def test_loss_jump_deadband_and_ostium(lad2d):
    ph, start, states = lad2d
    cam = SyntheticCamera(ph)
    reg = Registration(np.linalg.inv(cam.H), cam.size, cam.phantom_size, "points", 0.0, 4)
    tr = TipTracker(ph, reg, TrackerConfig(deadband_px=1.0))
    background = cam.render(*start, seed=1)
    tr.reset(background)
    t0 = tr.track(background)  # right after a reset: no wire in the lumen, the tip is at the ostium
    assert t0.ok and np.allclose(t0.tip_px, ph.entry_px)
    deep = states[12]
    t1 = tr.track(cam.render(*deep, seed=2))
    assert not t1.ok and "jumped" in t1.reason  # from the ostium to deep in the vessel in one frame
    tr.reset(background)
    tr._last = deep[0][-1].copy()
    t2 = tr.track(cam.render(*deep, seed=3))
    assert t2.ok and np.array_equal(t2.tip_px, deep[0][-1])  # within the deadband: the reported tip holds
    assert np.hypot(*(t2.raw_tip_px - deep[0][-1])) < 2.0
    t3 = tr.track(background)  # the wire vanished while deep in the vessel
    assert not t3.ok and t3.reason == "no wire in the lumen" and np.isnan(t3.tip_px).all()


def test_folded_from_the_polyline():
    tr = TipTracker.__new__(TipTracker)
    tr.config = TrackerConfig()
    s = np.linspace(0, 60, 31)
    straight = np.stack([s, 0.2 * s], 1)
    hairpin = np.vstack([np.stack([s, np.zeros_like(s)], 1), np.stack([60 - s[1:12], np.full(11, 6.0)], 1)])
    bend = np.stack([s, 0.004 * s**2], 1)
    assert not tr._folded(straight) and not tr._folded(bend) and tr._folded(hairpin)


def test_registration_from_points_files_and_errors(tmp_path, lad2d):
    ph = lad2d[0]
    cam = SyntheticCamera(ph)
    corners = np.array([[0, 0], [479, 0], [479, 479], [0, 479]], float)
    reg = Registration.from_points(cam.to_camera(corners), corners, cam.size, ph)
    pts = np.random.default_rng(0).uniform(0, 480, (50, 2))
    assert np.abs(reg.to_phantom(cam.to_camera(pts)) - pts).max() < 1e-3 and reg.rms_px < 1e-3
    six = np.vstack([corners, [[240, 240], [100, 300]]])
    noisy = cam.to_camera(six) + np.random.default_rng(1).normal(0, 0.3, (6, 2))
    reg6 = Registration.from_points(noisy, six, cam.size, ph)
    assert 0.05 < reg6.rms_px < 1.0
    path = reg.save(tmp_path / "registration.yaml")
    back = Registration.load(path)
    assert np.allclose(back.H, reg.H) and back.phantom_id == "lad2d" and back.method == "points"
    back.check_phantom(ph)
    with pytest.raises(GwtoolError, match="four point pairs"):
        Registration.from_points(corners[:3], corners[:3], cam.size, ph)
    with pytest.raises(GwtoolError, match="do not define a homography"):
        Registration.from_points(np.array([[0, 0], [1, 1], [2, 2], [3, 3]], float), corners, cam.size, ph)
    text = path.read_text()
    (tmp_path / "bad.yaml").write_text(text.replace("method: points", "method: magic"))
    with pytest.raises(GwtoolError, match="bad.yaml: registration: invalid field method"):
        Registration.load(tmp_path / "bad.yaml")
    (tmp_path / "singular.yaml").write_text("\n".join(
        line for line in text.splitlines()) .replace("homography:", "homography_x:"))
    with pytest.raises(GwtoolError, match="registration: invalid field homography"):
        Registration.load(tmp_path / "singular.yaml")
    other = GuidewireEnv(phantom="rca3d", stage=None).phantom
    with pytest.raises(GwtoolError, match="registration is for phantom 'lad2d'"):
        back.check_phantom(other, path)
    with pytest.raises(GwtoolError, match="automatic registration"):
        Registration.auto(np.full((480, 640, 3), 128, np.uint8), ph)
