"""physics.md "Public validation cases" 1-9 through the low-level rodsim API, each with its tolerance, and
case 10, Euler's buckling loads of a column pushed through its drive (clamped-pinned, clamped-clamped).

Analytic references are computed here: Euler-Bernoulli formulas, the clamped elastica by scipy's
solve_bvp (checked against physics.md's table), circles of pure bending, Michell's threshold, the
capstan equation, Coulomb sliding and the cantilever's first mode.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_bvp

from gwtool.rodsim.device import Device
from gwtool.rodsim.simulator import RodDescription, SimParams, Simulator

E, NU, RHO, G_ACC = 50e9, 0.33, 6450.0, 9.81
R_WIRE = 0.445e-3  # physics.md's 0.89 mm wire: EI = 1.540e-3, GJ = 1.158e-3 N m^2
L_CANT = 0.2
GHOST = 0.01  # ghost edge behind the clamp, as a fraction of the element length
FRICTION_EPS_MM = 1e-3  # physics.md's slip tolerance, 1e-6 m (SimParams.friction_eps_mm default)
RAMP = 20  # static load increments for large deformations (Newton from the straight rod needs continuation)


# ---------------------------------------------------------------- analytic references
def elastica_cantilever(alpha: float = 0.0, beta: float = 0.0) -> tuple[float, float]:
    """Clamped-free inextensible elastica (L = EI = 1), dead tip load alpha and uniform load beta, both -y.

    Unknowns x, y, theta, m along s with n_y(s) = -alpha - beta (1 - s), n_x = 0:
    x' = cos theta, y' = sin theta, theta' = m, m' = -(t x n)_z. Returns (tip deflection, tip angle).
    """
    s = np.linspace(0.0, 1.0, 201)
    u = np.zeros((4, s.size))
    u[0] = s

    def bc(ua, ub):
        return np.array([ua[0], ua[1], ua[2], ub[3]])

    sol = None
    for f in np.linspace(0.1, 1.0, 10):  # load continuation from the straight rod
        a, b = alpha * f, beta * f

        def rhs(s, u, a=a, b=b):
            ny = -a - b * (1.0 - s)
            return np.vstack([np.cos(u[2]), np.sin(u[2]), u[3], -np.cos(u[2]) * ny])

        sol = solve_bvp(rhs, bc, s, u, tol=1e-10, max_nodes=100_000)
        assert sol.success, sol.message
        s, u = sol.x, sol.y
    return float(-sol.y[1, -1]), float(-sol.y[2, -1])


def test_elastica_reference_reproduces_physics_md_table():
    assert elastica_cantilever(alpha=1.0) == pytest.approx((0.30172, 0.46135), abs=2e-5)
    assert elastica_cantilever(alpha=10.0) == pytest.approx((0.81061, 1.43029), abs=2e-5)
    assert elastica_cantilever(beta=5.0)[0] == pytest.approx(0.49591, abs=2e-5)


# ---------------------------------------------------------------- rod builders
def section(r: float, e: float = E, nu: float = NU) -> dict[str, float]:
    i = math.pi * r**4 / 4.0
    return {"EI": e * i, "GJ": e / (2.0 * (1.0 + nu)) * 2.0 * i, "EA": e * math.pi * r**2}


def make_desc(points_mm: np.ndarray, r: float = R_WIRE, positions_mm: np.ndarray | None = None,
              mu_s: float = 0.0, mu_k: float = 0.0, closed: bool = False, total_twist: float = 0.0,
              rho: float = RHO, straight_rest: bool = False, **overrides: float) -> RodDescription:
    """A uniform rod through `points_mm` with the wire's section, SI stiffness per edge."""
    points_mm = np.asarray(points_mm, dtype=float)
    m = points_mm.shape[0] if closed else points_mm.shape[0] - 1
    sec = section(r) | overrides
    full = lambda v: np.full(m, float(v))  # noqa: E731
    return RodDescription(
        rest_positions_mm=points_mm, radius_mm=full(r * 1e3), EI=full(sec["EI"]), GJ=full(sec["GJ"]),
        EA=full(sec["EA"]), density=full(rho), mu_s=full(mu_s), mu_k=full(mu_k),
        positions_mm=positions_mm, closed=closed, total_twist=total_twist, straight_rest=straight_rest)


def cantilever(n: int, length: float = L_CANT, r: float = R_WIRE, **kw) -> tuple[Simulator, int]:
    """Clamped cantilever of n free elements along +x from the origin plus a short ghost edge behind the clamp.

    Nodes 0 (at -h/100) and 1 (at 0) and twist edge 0 are prescribed, so the turning vertex at the
    clamp (node 1) keeps its bending energy (the clamp does not lose a vertex) while its Voronoi
    region barely extends behind the wall: a full-length ghost edge would move the effective clamp
    to -h/2 (a first-order error of 2/n in deflection). Returns (sim, tip index).
    """
    h = length / n * 1e3
    x = np.zeros((n + 2, 3))
    x[1:, 0] = np.arange(0, n + 1) * h
    x[0, 0] = -GHOST * h
    sim = Simulator(make_desc(x, r=r), SimParams(**kw))
    sim.clamp(nodes=[0, 1], twist_edges=[0])
    return sim, n + 1


def tip_load(sim: Simulator, tip: int, force: np.ndarray) -> None:
    f = np.zeros((tip + 1, 3))
    f[tip] = force
    sim.set_node_forces(f)


def equilibrium(sim: Simulator, load_steps: int = 1) -> None:
    """Static equilibrium (no inertia) under the loads set, ramped over `load_steps` (path independent)."""
    res = sim.static_solve(load_steps=load_steps)
    assert res.ok, f"static solve failed: {res}"


# ---------------------------------------------------------------- case 1
def test_case1_cantilever_small_deflection_self_weight():
    """delta = q L^4 / (8 EI) = 4.9995 mm (elastica 4.9970 mm); 0.5 % at n = 50, monotone in n."""
    r = 0.45e-3
    sec = section(r)
    q = RHO * math.pi * r**2 * G_ACC
    linear = q * L_CANT**4 / (8.0 * sec["EI"])
    assert linear * 1e3 == pytest.approx(4.9995, abs=1e-4)
    beta = q * L_CANT**3 / sec["EI"]
    exact = elastica_cantilever(beta=beta)[0] * L_CANT * 1e3
    assert exact == pytest.approx(4.9970, abs=2e-4)
    errors = []
    for n in (5, 10, 20, 50):
        sim, tip = cantilever(n, r=r, gravity=(0.0, -G_ACC, 0.0))
        equilibrium(sim, RAMP)
        x = sim.positions
        deflection = -(x[tip, 1] - x[1, 1])
        errors.append(abs(deflection - exact) / exact)
    print(f"case 1 self-weight: relative errors at n=5,10,20,50: {errors}")
    assert errors[-1] < 5e-3
    assert all(b < a for a, b in zip(errors, errors[1:])), errors


def test_case1_cantilever_small_deflection_tip_load():
    """delta = P L^3 / (3 EI) for a small tip load, within 0.5 % at n = 50."""
    sec = section(R_WIRE)
    p = 1e-3 * 3.0 * sec["EI"] / L_CANT**3  # delta = 1 mm: small against L
    exact = elastica_cantilever(alpha=p * L_CANT**2 / sec["EI"])[0] * L_CANT * 1e3
    linear = p * L_CANT**3 / (3.0 * sec["EI"]) * 1e3
    assert exact == pytest.approx(linear, rel=1e-4)
    sim, tip = cantilever(50)
    tip_load(sim, tip, np.array([0.0, -p, 0.0]))
    equilibrium(sim)
    deflection = -sim.positions[tip, 1]
    assert deflection == pytest.approx(exact, rel=5e-3)


# ---------------------------------------------------------------- case 2
@pytest.mark.parametrize("alpha, table_defl, table_angle",
                         [(1, 0.30172, 0.46135), (2, 0.49346, 0.78175), (5, 0.71379, 1.21537),
                          (10, 0.81061, 1.43029)])
def test_case2_large_deflection_tip_load(alpha, table_defl, table_angle):
    sec = section(R_WIRE)
    sim, tip = cantilever(100)
    tip_load(sim, tip, np.array([0.0, -alpha * sec["EI"] / L_CANT**2, 0.0]))
    equilibrium(sim, RAMP)
    x = sim.positions
    deflection = -(x[tip, 1] - x[1, 1]) / (L_CANT * 1e3)
    t = x[tip] - x[tip - 1]
    angle = -math.atan2(t[1], t[0])
    assert deflection == pytest.approx(table_defl, rel=5e-3)
    assert angle == pytest.approx(table_angle, rel=5e-3)


@pytest.mark.parametrize("beta, table_defl", [(1, 0.12347), (2, 0.23851), (5, 0.49591), (10, 0.70020)])
def test_case2_large_deflection_self_weight(beta, table_defl):
    sec = section(R_WIRE)
    g = beta * sec["EI"] / L_CANT**3 / (RHO * math.pi * R_WIRE**2)
    sim, tip = cantilever(100, gravity=(0.0, -g, 0.0))
    equilibrium(sim, RAMP)
    x = sim.positions
    deflection = -(x[tip, 1] - x[1, 1]) / (L_CANT * 1e3)
    assert deflection == pytest.approx(table_defl, rel=5e-3)


# ---------------------------------------------------------------- case 3
def bend_by_end_moment(n: int, moment_nm: float, ramp: int = 10) -> np.ndarray:
    """Positions of the clamped rod after an end moment about +z, applied in `ramp` static increments."""
    sim, _ = cantilever(n)
    sim.constrain_to_plane(axis=2)  # the planar problem (a dead moment buckles a 3D rod out of plane)
    sim.set_end_moment(moment_nm, (0.0, 0.0, 1.0))
    equilibrium(sim, ramp)
    return sim.positions


def fit_circle(xy: np.ndarray) -> tuple[float, float]:
    """Algebraic (Kasa) circle fit: returns (radius, rms radial residual)."""
    A = np.c_[2 * xy, np.ones(len(xy))]
    sol = np.linalg.lstsq(A, (xy**2).sum(axis=1), rcond=None)[0]
    centre = sol[:2]
    radius = math.sqrt(sol[2] + centre @ centre)
    return radius, float(np.sqrt(np.mean((np.linalg.norm(xy - centre, axis=1) - radius) ** 2)))


def test_case3_pure_bending_full_circle_gap_falls_as_n_squared():
    ei = section(R_WIRE)["EI"]
    L_mm = L_CANT * 1e3
    gaps, tangent_err, radius_err = {}, {}, {}
    for n in (25, 50):
        x = bend_by_end_moment(n, 2.0 * math.pi * ei / L_CANT)
        gaps[n] = np.linalg.norm(x[-1] - x[1]) / L_mm
        t_tip = x[-1] - x[-2]
        # Tangent restored to +x, up to the last half edge that carries no vertex (about pi / n).
        tangent_err[n] = abs(math.atan2(t_tip[1], t_tip[0]))
        assert np.abs(x[:, 2]).max() < 1e-9 * L_mm  # stays in its plane
        # The nodes lie on a circle of radius L / (2 pi) (least-squares circle fit).
        radius, resid = fit_circle(x[1:, :2])
        radius_err[n] = abs(radius / (L_mm / (2 * math.pi)) - 1.0)
        assert resid < 1e-4 * radius
    print(f"case 3 closure gap / L: n=25 {gaps[25]:.5f}, n=50 {gaps[50]:.5f}; "
          f"tip tangent error {math.degrees(tangent_err[25]):.2f}, {math.degrees(tangent_err[50]):.2f} deg")
    assert tangent_err[50] < 0.1 and tangent_err[50] < tangent_err[25]
    assert radius_err[50] < 0.01 and 3.0 < radius_err[25] / radius_err[50] < 5.0
    assert gaps[50] < 0.01  # about 0.5 % of L expected with the 2 tan(phi/2) curvature
    assert 3.0 < gaps[25] / gaps[50] < 5.0  # second order


def test_case3_pure_bending_half_circle():
    ei = section(R_WIRE)["EI"]
    L_mm = L_CANT * 1e3
    x = bend_by_end_moment(50, math.pi * ei / L_CANT)
    tip = x[-1] - x[1]
    np.testing.assert_allclose(tip[:2], [0.0, 2.0 * L_mm / math.pi], atol=0.01 * L_mm)
    t_tip = (x[-1] - x[-2]) / np.linalg.norm(x[-1] - x[-2])
    assert t_tip[0] < -0.99


# ---------------------------------------------------------------- case 4
def test_case4_rest_shape_of_pre_curved_tip():
    """Zero elastic force at the natural (angled) shape; a deformed free tip returns to it."""
    desc = Device.default().discretise(length_mm=60.0)
    rest = np.asarray(desc.rest_positions_mm, dtype=float)
    sim = Simulator(desc, SimParams())
    grad = np.asarray(sim.elastic_gradient())
    assert grad.shape == (4 * rest.shape[0] - 1,)
    # Force scale of a 1 mm bend of the stiff shaft: EI / h^2 ~ 10 N; demand machine-level zero.
    assert np.abs(grad).max() < 1e-9

    # Straighten the tip (rotate the distal 8 mm back onto the axis), release with the base clamped.
    bent = rest.copy()
    bent[-8:, 1] = 0.0
    bent[-8:, 0] = rest[-9, 0] + np.cumsum(np.linalg.norm(np.diff(rest[-9:], axis=0), axis=1))
    sim = Simulator(RodDescription(**Device.default().discretise_arrays(length_mm=60.0), positions_mm=bent),
                    SimParams())
    sim.clamp(nodes=[0, 1], twist_edges=[0])
    assert np.abs(np.asarray(sim.elastic_gradient())).max() > 1e-6  # the straightened tip is loaded
    equilibrium(sim)
    np.testing.assert_allclose(sim.positions, rest, atol=1e-6)


# ---------------------------------------------------------------- case 5
@pytest.mark.parametrize("factor, buckles", [(0.9, False), (1.1, True)])
def test_case5_michell_twisted_ring(factor, buckles):
    """Closed, naturally straight isotropic ring: unstable above total twist 2 pi sqrt(3) EI / GJ."""
    sec = section(R_WIRE)
    threshold = 2.0 * math.pi * math.sqrt(3.0) * sec["EI"] / sec["GJ"]
    assert threshold == pytest.approx(14.47, abs=0.01)
    n, length_mm = 48, 200.0
    radius = length_mm / (2 * math.pi)
    phi = np.arange(n) * 2 * math.pi / n
    ring = np.stack([radius * np.cos(phi), radius * np.sin(phi), np.zeros(n)], axis=1)
    perturbed = ring.copy()
    perturbed[:, 2] = 1e-3 * radius * (np.sin(2 * phi) + 0.5 * np.cos(3 * phi))
    desc = make_desc(ring, positions_mm=perturbed, closed=True, total_twist=factor * threshold, straight_rest=True)
    sim = Simulator(desc, SimParams(dt=1e-3))
    start = np.abs(perturbed[:, 2]).max()
    res = sim.step(3000)
    assert res.ok, f"ring step failed and rolled back: {res}"
    x = sim.positions
    assert np.all(np.isfinite(x))
    out_of_plane = np.abs(x[:, 2] - x[:, 2].mean()).max()
    print(f"case 5 twist {factor}x threshold: out-of-plane {start:.4f} -> {out_of_plane:.4f} mm")
    if buckles:
        assert out_of_plane > 0.1 * radius
    else:
        assert out_of_plane < 2.0 * start


# ---------------------------------------------------------------- case 6
def capstan_rod(mu_s: float, mu_k: float, cyl_r_mm: float = 10.0, leg_mm: float = 40.0, rho: float = 1000.0):
    """A soft, inextensible rod draped over a fixed cylinder (axis z): wrap angle pi, legs hanging in -y."""
    r = 0.2e-3
    rc = cyl_r_mm + r * 1e3 + 0.01  # centreline just off the surface
    arc = np.linspace(math.pi, 0.0, 40)
    left = np.stack([np.full(20, -rc), np.linspace(-leg_mm, 0.0, 21)[:-1], np.zeros(20)], axis=1)
    top = np.stack([rc * np.cos(arc), rc * np.sin(arc), np.zeros(arc.size)], axis=1)
    right = np.stack([np.full(20, rc), np.linspace(0.0, -leg_mm, 21)[1:], np.zeros(20)], axis=1)
    pts = np.concatenate([left, top, right])
    desc = make_desc(pts, r=r, mu_s=mu_s, mu_k=mu_k, rho=rho, EI=1e-9, GJ=1e-9, EA=2e3)
    sim = Simulator(desc, SimParams(dt=1e-3))
    sim.add_cylinder((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), cyl_r_mm, mu_s, mu_k)
    return sim, pts


@pytest.mark.parametrize("mu, mu_s, expected", [(0.1, 0.1, 1.3691), (0.3, 0.3, 2.5663), (0.1, 0.2, 1.3691)])
def test_case6_capstan_sliding(mu, mu_s, expected):
    """Pulled end at constant speed: pull / load = exp(mu_k theta) while sliding, whatever mu_s."""
    assert math.exp(mu * math.pi) == pytest.approx(expected, abs=1e-4)
    load = 0.1
    sim, pts = capstan_rod(mu_s=mu_s, mu_k=mu)
    n = pts.shape[0]
    f = np.zeros((n, 3))
    f[0, 1] = -load  # hanging load on the left end
    sim.set_node_forces(f)
    sim.clamp(nodes=[n - 1])
    # Slip per step (0.1 mm) far above the static-to-kinetic transition slip friction_ys (0.01 mm):
    # at 20 mm/s (0.02 mm per step) mu_s would still bleed in (1.4378 instead of 1.3691 for mu_s = 0.2).
    speed_mm_s, ratios = 100.0, []
    for k in range(1, 201):  # pull the right end down at constant speed for 0.2 s
        sim.set_prescribed_positions([n - 1], pts[[n - 1]] + np.array([0.0, -speed_mm_s * 1e-3 * k, 0.0]))
        assert sim.step(1).ok
        if k > 100:
            ratios.append(abs(np.asarray(sim.reaction_forces())[n - 1, 1]) / load)
    ratio = float(np.mean(ratios))
    print(f"case 6 capstan mu_k={mu} mu_s={mu_s}: pull/load = {ratio:.4f} (exp(mu_k pi) = {expected})")
    assert ratio == pytest.approx(expected, rel=0.01)


@pytest.mark.parametrize("side, factor, holds", [(1, 0.9, True), (1, 1.1, False), (-1, 1.1, True), (-1, 0.9, False)])
def test_case6_capstan_holding(side, factor, holds):
    """Both ends under dead loads W and W * factor * exp(side mu_s theta): still while the ratio lies inside
    exp(+-mu_s theta) (0.9 exp(mu_s pi) is above exp(mu_k pi): static friction, not kinetic, must hold),
    slides beyond, at once. Rod density 1e4 kg/m^3: light enough that the loads settle it onto the cylinder
    without an inertial slip, heavy enough that a slide stays slow (1e3 flies off the cylinder within
    a few steps, 1e5 slips while settling; see the report)."""
    mu_s, mu_k = 0.3, 0.2
    sim, pts = capstan_rod(mu_s=mu_s, mu_k=mu_k, rho=1e4)
    n = pts.shape[0]
    w = 0.1
    f = np.zeros((n, 3))
    f[0, 1] = -w
    f[-1, 1] = -w * factor * math.exp(side * mu_s * math.pi)
    sim.set_node_forces(f)
    if holds:  # static friction holds: less than one slip tolerance in total, no creep
        assert sim.step(50).ok  # settle onto the cylinder
        y0 = sim.positions[-1, 1]
        res = sim.step(20)
        assert res.ok, f"capstan step failed and rolled back: {res}"
        moved = abs(sim.positions[-1, 1] - y0)
        assert moved < FRICTION_EPS_MM
    else:  # slides from the start, measured while it still lies on the cylinder (it leaves it within 20 ms)
        y0 = sim.positions[-1, 1]
        res = sim.step(10)
        assert res.ok, f"capstan step failed and rolled back: {res}"
        moved = abs(sim.positions[-1, 1] - y0)
        assert moved > 1.0 and res.max_wall_force > 0.0
    print(f"case 6 holding at {factor} exp({side} mu_s pi): right end moved {moved:.5f} mm")


# ---------------------------------------------------------------- case 7
@pytest.mark.parametrize("factor", [0.9, 1.5])
def test_case7_stick_threshold(factor):
    """Rod on a plane under uniform axial force: rest while |F| <= mu_s m g, else a = (|F| - mu_k m g) / m."""
    mu_s, mu_k = 0.3, 0.2
    n, length_mm = 20, 100.0
    r = R_WIRE
    x = np.zeros((n + 1, 3))
    x[:, 0] = np.linspace(0.0, length_mm, n + 1)
    x[:, 2] = r * 1e3 + 0.05  # a barrier gap above the plane
    sim = Simulator(make_desc(x, mu_s=mu_s, mu_k=mu_k), SimParams(dt=1e-3, gravity=(0.0, 0.0, -G_ACC)))
    sim.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), mu_s, mu_k)
    sim.step(100)  # settle onto the plane
    h = length_mm * 1e-3 / n
    m_node = RHO * math.pi * r**2 * h * np.r_[0.5, np.ones(n - 1), 0.5]  # lumped masses
    m = m_node.sum()
    total = factor * mu_s * m * G_ACC
    f = np.zeros((n + 1, 3))
    f[:, 0] = total * m_node / m  # uniform acceleration demand: no internal force
    sim.set_node_forces(f)
    x0 = sim.positions[:, 0].mean()
    sim.step(50)
    v1 = np.asarray(sim.velocities_mm_s)[:, 0].mean()
    sim.step(150)
    v2 = np.asarray(sim.velocities_mm_s)[:, 0].mean()
    moved = sim.positions[:, 0].mean() - x0
    if factor <= 1.0:
        print(f"case 7 stick at {factor} mu_s m g: moved {moved:.6f} mm in 0.2 s")
        assert abs(moved) < FRICTION_EPS_MM  # holds: less than one slip tolerance in 200 steps, no creep
    else:
        accel = (v2 - v1) * 1e-3 / 0.15
        expected = (total - mu_k * m * G_ACC) / m
        print(f"case 7 slide at {factor} mu_s m g: a = {accel:.4f} m/s^2, expected {expected:.4f}")
        assert accel == pytest.approx(expected, rel=0.02)


# ---------------------------------------------------------------- case 8
@pytest.mark.parametrize("ratio", [0.01, 0.05])
def test_case8_axial_stretch(ratio):
    """End force F on an extensible rod: delta = F L / (EA - F) (physics.md)."""
    ea = 50.0
    n, length_mm = 10, 100.0
    x = np.zeros((n + 1, 3))
    x[:, 0] = np.linspace(0.0, length_mm, n + 1)
    sim = Simulator(make_desc(x, EA=ea), SimParams())
    sim.clamp(nodes=[0], twist_edges=[0])
    force = ratio * ea
    tip_load(sim, n, np.array([force, 0.0, 0.0]))
    equilibrium(sim)
    delta = sim.positions[n, 0] - length_mm
    expected = force * length_mm / (ea - force)
    print(f"case 8 F/EA={ratio}: delta = {delta:.5f} mm, F L/(EA-F) = {expected:.5f}, F L/EA = {ratio * length_mm:.5f}")
    assert delta == pytest.approx(expected, rel=5e-3)


# ---------------------------------------------------------------- case 9
@pytest.mark.parametrize("dt", [1e-3, 5e-4])
def test_case9_first_mode_frequency_and_numerical_decay(dt):
    """f1 = 1.8751^2 / (2 pi) sqrt(EI / (rho A L^4)) = 8.67 Hz; backward Euler decays at about w^2 h / 2."""
    sec = section(R_WIRE)
    f1 = 1.8751**2 / (2 * math.pi) * math.sqrt(sec["EI"] / (RHO * math.pi * R_WIRE**2 * L_CANT**4))
    assert f1 == pytest.approx(8.67, abs=0.01)
    sim, tip = cantilever(50, dt=dt)
    tip_load(sim, tip, np.array([0.0, -1e-3, 0.0]))  # small static deflection, then release
    equilibrium(sim)
    tip_load(sim, tip, np.zeros(3))
    ys = []
    for _ in range(int(round(1.0 / dt))):  # one simulated second
        sim.step(1)
        ys.append(sim.positions[tip, 1])
    y = np.asarray(ys)
    t = dt * np.arange(1, y.size + 1)
    up = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))  # upward zero crossings, linearly interpolated
    tc = t[up] - y[up] * dt / (y[up + 1] - y[up])
    freq = (len(tc) - 1) / (tc[-1] - tc[0])
    peaks = np.array([np.abs(y[a:b]).max() for a, b in zip(up[:-1], up[1:])])
    decay = -np.polyfit(tc[:-1], np.log(peaks), 1)[0]
    omega = 2 * math.pi * f1
    print(f"case 9: f = {freq:.4f} Hz (analytic {f1:.4f}); numerical decay {decay:.3f} 1/s "
          f"(backward Euler estimate w^2 h / 2 = {omega**2 * dt / 2:.3f} 1/s) at dt = {dt}")
    assert freq == pytest.approx(f1, rel=0.01)
    assert decay == pytest.approx(omega**2 * dt / 2, rel=0.3)


# ---------------------------------------------------------------- case 10
@pytest.mark.parametrize("far_end, k_l", [("pinned", 4.493409), ("clamped", 2.0 * math.pi)])
def test_case10_pushed_column_buckles_at_eulers_load(far_end, k_l):
    """A 50 mm column in a 0.9 mm tube, held by the drive at its base (its first edge on the axis: clamped),
    its far end pinned (node held) or clamped (last edge held), pushed 1 um per command (2.6 % of the clamped
    load): Euler's load is P = (kL)^2 EI / L^2 with kL = 4.4934 (the root of tan kL = kL, clamped-pinned; 12.4 N)
    or 2 pi (clamped-clamped; 24.3 N) (Timoshenko & Gere, Theory of Elastic Stability, 2.4-2.5). Straight up to
    0.95 P, bent sideways by 1.08 P, and on the post-buckling plateau (0.05-0.3 mm sideways, before the
    wall) the load stays within -3 % / +6 % of P: for small deflections the elastica's load rises only with
    (deflection / L)^2. The straight column past P is an equilibrium by symmetry, a saddle: the solver must
    leave it, not converge onto it."""
    from gwtool.rodsim.lumen import TubeTree

    length, n = 50.0, 50
    x = np.linspace(0.0, length, n + 1)
    pos = np.c_[x, 1e-3 * np.sin(np.pi * x / length), np.zeros_like(x)]
    sim = Simulator(make_desc(np.c_[x, 0 * x, 0 * x], positions_mm=pos, straight_rest=True), SimParams())
    axis = np.array([[-30.0, 0.0, 0.0], [length + 5.0, 0.0, 0.0]])
    sim.set_lumen(TubeTree([axis], [np.array([0.9, 0.9])]))
    sim.set_drive(axis, 30.0, 2)
    sim.clamp([n] if far_end == "pinned" else [n - 1, n])
    euler = k_l**2 * section(R_WIRE)["EI"] / (length * 1e-3) ** 2
    straight_max, bent_at, plateau = 0.0, None, []
    for _ in range(70):
        res = sim.command(0.001, 0.0, 1, 0.1)
        assert res.ok, res
        load = -float(sim.reaction_forces()[n - 1 :].sum(axis=0)[0])  # the far end's held nodes
        lateral = np.abs(sim.positions[:, 1:]).max()
        if lateral < 0.01 and bent_at is None:
            straight_max = load
        elif lateral > 0.05 and bent_at is None:
            bent_at = load
        if 0.05 < lateral < 0.3:
            plateau.append(load)
        if lateral >= 0.3:
            break
    assert straight_max >= 0.95 * euler, (straight_max, euler)
    assert bent_at is not None and straight_max <= 1.08 * euler, (straight_max, bent_at, euler)
    assert len(plateau) >= 2 and 0.97 * euler <= min(plateau) and max(plateau) <= 1.06 * euler, (plateau, euler)
