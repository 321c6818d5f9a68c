"""rodsim drive mechanisms against analytic results: roller slip threshold (Coulomb, F = mu N), the
rotation stage's compliance in series with a free shaft's torsion (T = phi / (1/k + L/GJ)), capstan
friction on a catheter bend (Euler-Eytelwein, T1/T0 = exp(mu Theta)) and the clearance backlash of a
wire in a curved catheter (path length between inner and outer wall, 2 c Theta)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gwtool.polyline import arc_length, points_at
from gwtool.rodsim import Catheter, RodDescription, Simulator, Wire
from gwtool.rodsim import catheter_path as cp

R_WIRE = 0.445  # mm
E_NITINOL = 50e9


def rod_along(path_mm: np.ndarray, spacing_mm: float, young: float = E_NITINOL, mu: float = 0.0) -> RodDescription:
    """A naturally straight round wire laid along a polyline with nodes every ~spacing_mm; bending and
    torsion from `young`, axial stiffness always the nitinol wire's (3.1e4 N, so stretch stays < 1e-4)."""
    s = arc_length(path_mm)
    n = max(2, int(round(s[-1] / spacing_mm)) + 1)
    x = points_at(path_mm, np.linspace(0.0, s[-1], n))
    d = RodDescription.from_material(x, R_WIRE, young, 0.33, 6450.0, mu_s=mu, mu_k=mu, straight_rest=True)
    d.EA = np.full(d.n_edges, E_NITINOL * math.pi * (R_WIRE * 1e-3) ** 2)
    return d


def in_tube(desc: RodDescription, path_mm: np.ndarray, mu_s: float = 0.0, mu_k: float = 0.0,
            inner_diameter_mm: float = 1.8, **params) -> Simulator:
    sim = Simulator(desc, Wire.default_params().replace(**params))
    sim.set_lumen(None, Catheter(path_mm, inner_diameter_mm, mu_s=mu_s, mu_k=mu_k))
    return sim


def straight(length_mm: float = 100.0) -> np.ndarray:
    return np.array([[0.0, 0.0, 0.0], [length_mm, 0.0, 0.0]])


# ---------------------------------------------------------------- roller grip: Coulomb slip threshold
N_ROLLER, MU_S, MU_K = 2.0, 0.3, 0.2  # total normal force [N]; F_s = 0.6 N, F_k = 0.4 N


def roller_rod(axial_stiffness: float) -> Simulator:
    sim = in_tube(rod_along(straight(100.0), 5.0), np.array([[-60.0, 0, 0], [160.0, 0, 0]]))
    sim.add_grip((10.0, 0.0, 0.0), (1.0, 0.0, 0.0), N_ROLLER, MU_S, MU_K, axial_stiffness, 1e-2, driven=True)
    sim.set_roller_drive()
    return sim


def test_a_grip_too_stiff_for_its_friction_is_refused_not_capped():
    """A slip tolerance 2 mu_s N / k so small that one 2 mm sub-command would take more than
    MAX_ROLLER_SUBSTEPS roller steps: refused naming the grip's fields (it used to run capped at 10,000
    steps, each far beyond the stick range). Limits that change later are refused at the command."""
    from gwtool import _rodsim

    sim = in_tube(rod_along(straight(100.0), 5.0), np.array([[-60.0, 0, 0], [160.0, 0, 0]]))
    k = 2.0 * MU_S * N_ROLLER / (2e-3 / (_rodsim.MAX_ROLLER_SUBSTEPS * 1.5))  # 15,000 steps for 2 mm
    sim.add_grip((10.0, 0.0, 0.0), (1.0, 0.0, 0.0), N_ROLLER, MU_S, MU_K, k, 1e-2, driven=True)
    with pytest.raises(ValueError, match=r"drive.rollers: the grip's slip tolerance .* would take 1500[01] roller "
                                         r"steps for one sub-command, more than 10000: raise normal_force_n or mu_s"):
        sim.set_roller_drive()
    ok = roller_rod(2e3)  # 0.6 mm: 4 steps per 2 mm
    assert ok.command(2.0, 0.0, 1, 0.1).ok
    ok.update_params(Wire.default_params().replace(max_command_advance_mm=10_000.0))
    with pytest.raises(ValueError, match="drive.rollers: the grip's slip tolerance"):
        ok.command(8000.0, 0.0, 1, 0.1)  # 13,334 steps of 0.6 mm
    assert ok.inserted_mm == pytest.approx(2.0)  # refused before any step


def test_rollers_hold_a_load_below_mu_s_n_and_move_the_wire_with_them():
    sim = roller_rod(1e5)
    load = 0.8 * MU_S * N_ROLLER
    f = np.zeros((sim.n_nodes, 3))
    f[-1, 0] = -load
    sim.set_node_forces(f)
    assert sim.static_solve(4).ok
    tip0 = sim.positions[-1, 0]
    for _ in range(5):
        assert sim.command(0.4, 0.0, 1, 0.1).ok
    g = sim.grips[0]
    # Stuck: the wire follows the rollers exactly; the rollers carry the load (a stick deflection of
    # a few um of the 12 um slip tolerance stays the same, so the advance is the rollers').
    assert sim.positions[-1, 0] - tip0 == pytest.approx(2.0, abs=2e-3)
    assert abs(g["slipped_mm"]) < 1e-6
    assert g["force_n"] == pytest.approx(load, rel=1e-2)


def test_rollers_slip_against_a_stop_at_mu_s_n_then_mu_k_n():
    sim = roller_rod(2e3)  # slip tolerance 2 F_s / k = 0.6 mm, so the force rises over several commands
    sim.add_plane((100.0 + R_WIRE + 0.2, 0.0, 0.0), (-1.0, 0.0, 0.0))  # a stop 0.2 mm ahead of the tip
    forces = []
    for _ in range(40):
        assert sim.command(0.05, 0.0, 1, 0.02).ok
        forces.append(sim.grips[0]["force_n"])
    forces = np.asarray(forces)
    # Coulomb with static above kinetic: the grip holds up to mu_s N, then slides at mu_k N.
    assert forces.max() == pytest.approx(MU_S * N_ROLLER, rel=0.02)
    assert forces[-1] == pytest.approx(MU_K * N_ROLLER, rel=0.01)
    assert sim.grips[0]["slipped_mm"] == pytest.approx(-(2.0 - 0.2 - 0.6), abs=0.15)  # all but the gap and eps
    assert sim.positions[-1, 0] < 100.2 + 1e-3


# ---------------------------------------------------------------- rotation stage and shaft torsion
@pytest.mark.parametrize("stage_stiffness", [1e-1, 2e-4])
def test_torsional_windup_of_a_free_shaft_in_series_with_the_stage(stage_stiffness):
    """Rotate the rollers by phi with the distal edge's twist held: T = phi / (1/k_stage + L/GJ)."""
    L_mm = 200.0
    desc = rod_along(straight(L_mm), 5.0)
    sim = in_tube(desc, np.array([[-60.0, 0, 0], [260.0, 0, 0]]))
    x_grip = 10.0
    # A grip far from slipping (f1's stick law is linear to within T / (2 T_cap) < 0.1 %).
    sim.add_grip((x_grip, 0.0, 0.0), (1.0, 0.0, 0.0), 2000.0, 0.3, 0.3, 1e6, stage_stiffness, driven=True)
    sim.set_roller_drive()
    sim.clamp([], [sim.n_edges - 1])
    phi = math.radians(10.0)
    assert sim.command(0.0, 10.0, 4, 0.4).ok and sim.static_solve(1).ok
    gj = float(desc.GJ[0])
    # The grip holds the twist of the edge starting at x_grip (its middle at x_grip + 2.5 mm); the
    # held edge's middle is at L - 2.5 mm.
    length = (L_mm - 2.5 - (x_grip + 2.5)) * 1e-3
    expected = phi / (1.0 / stage_stiffness + length / gj)
    assert sim.grips[0]["torque_nm"] == pytest.approx(expected, rel=0.01)
    # The wire at the grip turned by the command less the stage's deflection.
    assert sim.grips[0]["slipped_rad"] == 0.0


# ---------------------------------------------------------------- capstan on a catheter bend
def bend_path(radius_mm: float, angle_deg: float, straight_mm: float) -> np.ndarray:
    """Hub to tip: straight, a bend, straight (walking back from the tip), in the x-y plane."""
    return cp.build_local([cp.Straight(straight_mm), cp.Arc(radius_mm, angle_deg, (0.0, 1.0, 0.0)),
                           cp.Straight(straight_mm)])


def extended(path: np.ndarray, back_mm: float = 60.0, ahead_mm: float = 20.0) -> np.ndarray:
    """The path continued straight behind its hub and beyond its tip (the catheter tube around the rod)."""
    a = (path[1] - path[0]) / np.linalg.norm(path[1] - path[0])
    b = (path[-1] - path[-2]) / np.linalg.norm(path[-1] - path[-2])
    return np.vstack([path[0] - back_mm * a, path, path[-1] + ahead_mm * b])


@pytest.mark.parametrize("mu", [0.1, 0.3])
def test_capstan_pull_through_a_catheter_bend(mu):
    """A flexible wire pulled back through a 180 deg bend against a distal load T0: the rollers pull
    T0 exp(mu_k Theta) while it slides (1.3691 for mu 0.1, 2.5663 for 0.3)."""
    path = bend_path(20.0, 180.0, 30.0)
    desc = rod_along(path, 1.0, young=1e8)  # EI = 3e-6 N m^2: EI / R^2 ~ 1 % of the tension
    sim = in_tube(desc, extended(path), mu_s=mu, mu_k=mu)
    hub = path[0]
    axis = (path[1] - path[0]) / np.linalg.norm(path[1] - path[0])
    sim.add_grip(hub + 10.0 * axis, axis, 100.0, 0.5, 0.5, 1e5, 1e-2, driven=True)
    sim.set_roller_drive()
    t0 = 0.5
    f = np.zeros((sim.n_nodes, 3))
    f[-1] = t0 * (sim.positions[-1] - sim.positions[-2]) / np.linalg.norm(sim.positions[-1] - sim.positions[-2])
    sim.set_node_forces(f)
    assert sim.static_solve(4).ok
    for _ in range(6):
        assert sim.command(-0.4, 0.0, 1, 0.1).ok
    ratio = -sim.grips[0]["force_n"] / t0
    assert ratio == pytest.approx(math.exp(mu * math.pi), rel=0.03)


# ---------------------------------------------------------------- clearance backlash in a bend
def backlash(angle_deg: float) -> float:
    """Tip travel [mm] when a tip load flips from 1 N of tension to 1 N of compression, rollers held."""
    path = bend_path(30.0, angle_deg, 6.0)
    desc = rod_along(path, 1.0, young=5e8)  # EI = 1.5e-5 N m^2: it leaves a wall over sqrt(EI / F) = 4 mm
    # A tight barrier (activation gap 10 um instead of 0.1 mm): the wire sits on the walls, not ~25 um off.
    sim = in_tube(desc, extended(path), dhat_mm=0.01)
    axis = (path[1] - path[0]) / np.linalg.norm(path[1] - path[0])
    sim.add_grip(path[0] + 3.0 * axis, axis, 100.0, 0.5, 0.5, 1e6, 1e-2, driven=True)
    sim.set_roller_drive()
    out = np.array([1.0, 0.0, 0.0])  # the exit straight points along +x (the path's tip direction)
    tips = []
    for sign in (+1.0, -1.0):
        f = np.zeros((sim.n_nodes, 3))
        f[-1] = sign * out
        sim.set_node_forces(f)
        assert sim.static_solve(8).ok
        tips.append(sim.positions[-1] @ out)
    return tips[0] - tips[1]


def test_clearance_backlash_grows_by_2c_per_radian_of_bend():
    """No friction, a bend of radius 30 mm in a 1.8 mm lumen (c = 0.455 mm): flipping the tip load
    from tension to compression moves the tip back by the path length between the bend's inner and
    outer wall, 2 c Theta, less what the wire's stiffness keeps off the walls at the bend's ends (the
    same for every angle): a 270 deg bend's backlash exceeds a 90 deg one's by 2 c pi = 2.859 mm (2 %),
    and the 90 deg bend's is 2 c pi / 2 within 5 % (measured 0.997 and 0.979 of them)."""
    c = 0.9 - R_WIRE
    b90, b270 = backlash(90.0), backlash(270.0)
    assert b270 - b90 == pytest.approx(2.0 * c * math.pi, rel=0.02)
    assert b90 == pytest.approx(2.0 * c * math.pi / 2.0, rel=0.05)
