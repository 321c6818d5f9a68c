"""Snap-through inside a robot command: a pre-curved wire rotated in a curved channel whips, and the
command converges without a rollback (issue 12).

Reference: the torsional bifurcation of a pre-curved rod in a curved rigid tube (concentric-tube
robots: Dupont et al., "Design and Control of Concentric-Tube Robots", IEEE T-RO 26(2), 2010;
Webster et al., IEEE T-RO 25(1), 2009). With the wire's curvature plane at angle psi to the
channel's, the energy per length is GJ/2 psi'^2 - EI kc kw cos psi, so about psi = pi the twist obeys
phi'' + k^2 phi = 0 with k^2 = (EI/GJ) kc kw over the curved length L, a free distal end and the
straight length Ls before the bend as a torsional spring. The opposed configuration is unstable, and
the tip snaps, iff k Ls tan(k L) > 1 (for L/Ls = 1.5: kL > 0.988).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq
from test_rodsim_validation import make_desc, section

from gwtool.rodsim.lumen import TubeTree
from gwtool.rodsim.simulator import SimParams, Simulator

LS, L, RC, P, RTIP = 20.0, 30.0, 20.0, 6.0, 6.0  # mm: straight, curved (radius RC), protruding tip
STEP_DEG = 33.0  # the paper's robot rotation step


def critical_kL(ls: float = LS, length: float = L) -> float:
    """x with x tan x = L / Ls: the snap threshold of k L."""
    return brentq(lambda x: x * math.tan(x) - length / ls, 1e-6, math.pi / 2 - 1e-9)


def kL(kw_per_m: float) -> float:
    sec = section(0.445e-3)
    return math.sqrt(sec["EI"] / sec["GJ"] * (1e3 / RC) * kw_per_m) * L * 1e-3


def channel_wire(kw_per_m: float) -> tuple[Simulator, np.ndarray, np.ndarray, np.ndarray]:
    """Wire (straight LS, curvature kw over L, tip of radius RTIP over P) along a channel (straight, an
    arc of radius RC, then a smooth bell mouth the tip protrudes into); frictionless, no gravity."""
    t = np.linspace(0, L / RC, 121)
    arc = np.c_[RC * np.sin(t), RC * (1 - np.cos(t)), 0 * t]
    path = np.vstack([np.c_[np.linspace(-LS - 20, 0, 41)[:-1], np.zeros((40, 2))], arc])
    end, tan = arc[-1], np.array([np.cos(t[-1]), np.sin(t[-1]), 0.0])
    s = np.arange(0, LS + L + P + 1e-9, 1.0)
    kap = np.where(s < LS, 0.0, np.where(s < LS + L, kw_per_m * 1e-3, 1.0 / RTIP))
    ang = np.r_[0.0, np.cumsum(kap[:-1])]
    rest = np.c_[np.r_[0.0, np.cumsum(np.cos(ang[:-1]))], np.r_[0.0, np.cumsum(np.sin(ang[:-1]))], 0 * s]
    pl = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]
    sp = s + 20.0
    pos = np.stack([np.interp(sp, pl, path[:, k]) for k in range(3)], axis=1)
    out = sp > pl[-1]
    pos[out] = end + np.outer(sp[out] - pl[-1], tan)
    sim = Simulator(make_desc(rest, positions_mm=pos), SimParams())
    u = np.linspace(0, 1, 61)[1:]
    bell = end + np.outer(12.0 * u, tan)
    radii = np.r_[np.full(len(path), 0.6), 0.6 + 5.4 * (1 - np.cos(np.pi * u)) / 2]
    sim.set_lumen(TubeTree([np.vstack([path, bell])], [radii]))
    sim.set_drive(path, 20.0, 2)
    for _ in range(3):
        assert sim.command(0.0, 0.0, 1, 0.1).ok
    nrm = np.array([-tan[1], tan[0], 0.0])
    return sim, end, nrm, np.cross(tan, nrm)


def tip_angles(kw_per_m: float, commands: int = 12) -> tuple[np.ndarray, list]:
    """Tip direction about the channel's end tangent [deg] after each 33 deg rotation command."""
    sim, end, nrm, bi = channel_wire(kw_per_m)
    angle = lambda: math.degrees(math.atan2((sim.positions[-1] - end) @ bi, (sim.positions[-1] - end) @ nrm))  # noqa: E731
    out, results = [angle()], []
    for _ in range(commands):
        results.append(sim.command(0.0, STEP_DEG, 1, 0.1))
        out.append(angle())
    return np.asarray(out), results


def test_snap_threshold_reference():
    assert critical_kL() == pytest.approx(0.988, abs=1e-3)


@pytest.mark.parametrize("kw_per_m, snaps", [(66.0, True), (4.0, False)])
def test_precurved_tip_whips_in_a_curved_channel_without_rollback(kw_per_m, snaps):
    assert (kL(kw_per_m) > critical_kL()) == snaps  # 1.99 and 0.49 against 0.988
    angles, results = tip_angles(kw_per_m)
    # every command converges (a failed command rolls back and leaves the tip where it was)
    assert all(r.ok for r in results), [(r.iterations, r.halvings) for r in results]
    jumps = np.abs((np.diff(angles) + 180.0) % 360.0 - 180.0)
    print(f"kw {kw_per_m}/m: tip moves per command {np.round(jumps, 1)} deg, "
          f"Newton iterations {[r.iterations for r in results]}")
    if snaps:
        # the tip lags the roller (opposed curvatures store twist), then whips: one command moves
        # it by more than twice the roller's step, after which it follows again
        assert np.median(jumps) < 0.5 * STEP_DEG
        assert jumps.max() > 2.0 * STEP_DEG
    else:
        assert jumps.max() < 2.0 * STEP_DEG and np.median(jumps) > 0.5 * STEP_DEG
