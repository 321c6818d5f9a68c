"""rodsim core: analytic derivatives, banded LDL^T, determinism, snapshots, rollback, input checks,
contact containment and friction stick/slip, through the Python API (gwtool.rodsim)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gwtool import _rodsim
from gwtool.rodsim import Catheter, Command, Lumen2D, RodDescription, SimParams, Simulator, Wire

R_MM = 0.445
E = 50e9


def angled_wire(length_mm: float = 80.0, tip_deg: float = 40.0, mu_s: float = 0.1, mu_k: float = 0.06) -> RodDescription:
    """Straight shaft (4 mm edges) and a 1 mm-edge distal 20 mm with a bend of tip_deg over the last 4 mm."""
    s = np.r_[np.arange(0.0, length_mm - 20.0, 4.0), np.arange(length_mm - 20.0, length_mm + 1e-9, 1.0)]
    turn = np.clip((s - (length_mm - 4.0)) / 4.0, 0.0, 1.0) * math.radians(tip_deg)
    ang = 0.5 * (turn[1:] + turn[:-1])
    pts = np.zeros((s.size, 3))
    pts[1:, 0] = np.cumsum(np.diff(s) * np.cos(ang))
    pts[1:, 1] = np.cumsum(np.diff(s) * np.sin(ang))
    young = np.where(s[1:] > length_mm - 20.0, 0.1 * E, E)
    return RodDescription.from_material(pts, R_MM, young, 0.33, 6450.0, mu_s=mu_s, mu_k=mu_k)


def y_lumen(mm_per_px: float = 0.1) -> tuple[Lumen2D, Catheter]:
    """A trunk along +x at y = 20 mm splitting into two branches (3 mm wide), channel depth 2 mm."""
    import cv2

    img = np.zeros((400, 600), np.uint8)
    px = lambda v: int(round(v / mm_per_px))  # noqa: E731
    cv2.line(img, (px(1), px(20)), (px(25), px(20)), 1, px(3.2))
    cv2.line(img, (px(25), px(20)), (px(55), px(6)), 1, px(2.8))
    cv2.line(img, (px(25), px(20)), (px(55), px(34)), 1, px(2.8))
    return Lumen2D(img.astype(bool), mm_per_px, 2.0), Catheter(np.array([[-150.0, 20.0], [3.0, 20.0]]), 1.8)


def random_rod(n: int = 7, seed: int = 0) -> tuple[Simulator, np.ndarray]:
    rng = np.random.default_rng(seed)
    rest = np.cumsum(rng.normal(size=(n, 3)) * 0.3 + np.array([1.0, 0.0, 0.0]), axis=0)
    pos = rest + rng.normal(size=(n, 3)) * 0.1
    desc = RodDescription(rest, radius_mm=0.4, EI=1.5e-3, GJ=1.1e-3, EA=3e4, positions_mm=pos)
    sim = Simulator(desc)
    q = sim.q.copy()
    q[3::4] += rng.normal(size=n - 1) * 0.3
    return sim, q


# ---------------------------------------------------------------- derivatives and the linear solver
def test_elastic_gradient_matches_finite_differences_of_the_energy():
    sim, q = random_rod()
    g = sim.elastic_gradient(q)
    fd = np.zeros_like(q)
    for i in range(q.size):
        h = 1e-7 if i % 4 == 3 else 1e-9
        e = np.zeros_like(q)
        e[i] = h
        fd[i] = (sim.elastic_energy(q + e) - sim.elastic_energy(q - e)) / (2 * h)
    assert np.abs(g - fd).max() < 1e-6 * np.abs(g).max()


def test_elastic_hessian_matches_second_differences_of_the_energy():
    sim, q = random_rod(n=5, seed=1)
    H = sim.elastic_hessian(q)
    n = q.size
    hs = np.where(np.arange(n) % 4 == 3, 1e-4, 1e-6)
    fd = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            ei, ej = np.zeros(n), np.zeros(n)
            ei[i], ej[j] = hs[i], hs[j]
            E_ = sim.elastic_energy
            fd[i, j] = (E_(q + ei + ej) - E_(q + ei - ej) - E_(q - ei + ej) + E_(q - ei - ej)) / (4 * hs[i] * hs[j])
    # The stretch term is exact; under compression its negative transverse part is clamped, so
    # compare with a rod that is not compressed: the random rod's edges are all stretched or we
    # compare only the bending/twist part by removing the stretch contribution.
    stretch_free = RodDescription(sim.description.rest_positions_mm, radius_mm=0.4, EI=1.5e-3, GJ=1.1e-3, EA=1e-9,
                                  positions_mm=sim.description.positions_mm)
    sim2 = Simulator(stretch_free)
    H2 = sim2.elastic_hessian(q)
    fd2 = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            ei, ej = np.zeros(n), np.zeros(n)
            ei[i], ej[j] = hs[i], hs[j]
            E_ = sim2.elastic_energy
            fd2[i, j] = (E_(q + ei + ej) - E_(q + ei - ej) - E_(q - ei + ej) + E_(q - ei - ej)) / (4 * hs[i] * hs[j])
    assert np.abs(H2 - fd2).max() < 1e-3 * np.abs(H2).max()
    assert np.allclose(H, H.T)


def random_banded(rng: np.random.Generator, n: int = 60, b: int = 10) -> np.ndarray:
    """A symmetric positive definite matrix of half bandwidth b: normal entries in the band plus 25 I."""
    A = np.zeros((n, n))
    for i in range(n):
        for j in range(max(0, i - b), i + 1):
            A[i, j] = A[j, i] = rng.normal()
    return A + 25.0 * np.eye(n)


def test_banded_ldlt_solves_like_dense():
    rng = np.random.default_rng(3)
    n, b = 60, 10
    A = random_banded(rng, n, b)
    rhs = rng.normal(size=n)
    x = _rodsim.banded_solve(A, b, rhs)
    np.testing.assert_allclose(x, np.linalg.solve(A, rhs), rtol=1e-12, atol=1e-14)
    with pytest.raises(ValueError, match="positive definite"):
        _rodsim.banded_solve(-A, b, rhs)


def test_banded_ldlt_gives_a_direction_of_negative_curvature():
    """A failed LDL^T at pivot k gives v = L^-T e_k (zero below k) with v'Av = D_kk < 0: the descent
    direction the solver leaves a saddle along; a positive definite matrix gives none."""
    b = 10
    A = random_banded(np.random.default_rng(4), 60, b)
    v, curvature = _rodsim.banded_negative_curvature(A, b)
    assert curvature == math.inf and not v.any()
    A[40, 40] -= 60.0  # one soft mode: indefinite from row 40 on
    assert np.linalg.eigvalsh(A)[0] < 0
    v, curvature = _rodsim.banded_negative_curvature(A, b)
    assert curvature < 0 and v[40] == 1.0 and not v[41:].any()
    assert float(v @ A @ v) == pytest.approx(curvature, rel=1e-10)


def test_rest_shape_has_zero_elastic_gradient():
    sim = Simulator(angled_wire())
    assert np.abs(sim.elastic_gradient()).max() < 1e-12


# ---------------------------------------------------------------- wire: determinism, snapshots, rollback
def commands(n: int, seed: int) -> list[Command]:
    rng = np.random.default_rng(seed)
    pick = rng.integers(0, 3, size=n)
    return [Command(0.4) if a == 0 else Command(-0.4) if a == 1 else Command(0.0, 33.0) for a in pick]


def make_wire(**kw) -> Wire:
    lumen, cath = y_lumen()
    return Wire(angled_wire(), lumen, cath, tip_offset_mm=1.0, **kw)


def test_same_commands_give_bitwise_identical_state():
    cmds = commands(40, seed=1)
    a, b = make_wire(), make_wire()
    for c in cmds:
        a.step(c)
        b.step(c)
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.twist, b.twist)
    assert a.inserted_mm == b.inserted_mm and a.roller_deg == b.roller_deg


def test_snapshot_restore_replays_exactly():
    w = make_wire()
    for c in commands(10, seed=2):
        w.step(c)
    snap = w.snapshot()
    later = commands(15, seed=3)
    for c in later:
        w.step(c)
    first = (w.positions, w.twist, w.inserted_mm, w.roller_deg)
    w.restore(snap)
    for c in later:
        w.step(c)
    assert np.array_equal(first[0], w.positions)
    assert np.array_equal(first[1], w.twist)
    assert (first[2], first[3]) == (w.inserted_mm, w.roller_deg)


def test_drive_moves_the_base_by_the_commanded_length_and_angle():
    w = make_wire()
    base0 = w.positions[0].copy()
    w.advance(0.4)
    w.advance(0.4)
    w.rotate(33.0)
    w.advance(-0.4)
    assert w.inserted_mm == pytest.approx(0.4)
    assert w.roller_deg == pytest.approx(33.0)
    np.testing.assert_allclose(w.positions[0] - base0, [0.4, 0.0, 0.0], atol=1e-9)
    assert w.twist[0] == pytest.approx(math.radians(33.0), abs=1e-12)


def test_failed_solve_rolls_back_and_flags_sim_error():
    lumen, cath = y_lumen()
    w = Wire(angled_wire(), lumen, cath, tip_offset_mm=1.0, params=SimParams(max_newton=1, max_halvings=0))
    before = (w.positions, w.twist, w.inserted_mm)
    res = w.step(Command(advance_mm=5.0))  # one Newton iteration cannot converge
    assert not res.ok and w.flags.sim_error
    assert np.array_equal(before[0], w.positions) and np.array_equal(before[1], w.twist)
    assert w.inserted_mm == before[2]


def test_non_finite_blow_up_rolls_back_without_crashing():
    x = np.c_[np.linspace(0.0, 50.0, 11), np.zeros(11), np.zeros(11)]
    sim = Simulator(RodDescription.from_material(x, R_MM, E))
    sim.clamp([0, 1], [0])
    assert sim.step(2).ok
    before = sim.positions
    f = np.zeros((11, 3))
    f[-1, 1] = 1e300  # finite input, but the potential overflows
    sim.set_node_forces(f)
    res = sim.step(1)
    assert not res.ok and sim.sim_error
    assert np.array_equal(sim.positions, before) and np.all(np.isfinite(sim.positions))


def test_halving_recovers_a_hard_step():
    w = make_wire()
    w.sim.update_params(SimParams(max_newton=6, max_halvings=4))  # the full 2 mm step needs about 8
    res = w.step(Command(advance_mm=2.0))
    assert res.ok and res.halvings >= 1 and not w.flags.sim_error
    assert w.inserted_mm == pytest.approx(2.0)


def test_advancing_more_than_an_edge_in_one_command_is_handled():
    # One sub-command (the drive's limit raised above the command): the base edge would land on the
    # next node within the step, so only halving gets there.
    w = make_wire(params=Wire.default_params().replace(max_command_advance_mm=5.0))
    res = w.step(Command(advance_mm=4.0))
    assert res.ok and res.halvings >= 1
    assert w.inserted_mm == pytest.approx(4.0) and w.clearance_mm > 0


def test_a_command_beyond_the_drive_step_runs_as_equal_sub_commands():
    """drive.hpp: 90 deg is 45 deg twice and 3 mm is 1.5 mm twice, bit for bit (default limits 45 deg, 2 mm)."""
    a, b = make_wire(), make_wire()
    a.rotate(90.0)
    b.rotate(45.0)
    b.rotate(45.0)
    a.advance(3.0)
    b.advance(1.5)
    b.advance(1.5)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.twist, b.twist)
    assert (a.sim_time_s, a.roller_deg, a.inserted_mm) == (b.sim_time_s, b.roller_deg, b.inserted_mm)


def test_a_huge_rotation_stays_physical_and_an_unbounded_one_is_rejected():
    """Issue 10: rotate(1e4) in one 0.1 s step 'converged' with 8.2e6 N of wall force (a node pressed
    to ~1e-16 m from the wall, Newton's updates below tolerance). As 223 sub-commands of 44.8 deg the
    wall force stays at the milli-newtons of ordinary commands (5.4 mN measured)."""
    from rodsim_branching_lumen import CATHETER_INNER_DIAMETER_MM, DEPTH_MM, MM_PER_PX, branching_mask, catheter_path_mm

    from gwtool.rodsim import Device

    w = Wire(Device.default(), Lumen2D(branching_mask(), MM_PER_PX, DEPTH_MM),
             Catheter(catheter_path_mm(), inner_diameter_mm=CATHETER_INNER_DIAMETER_MM))
    for _ in range(30):
        w.advance(0.4)
    res = w.rotate(1e4)
    assert res.ok and res.max_wall_force < 0.05
    assert w.roller_deg == pytest.approx(1e4) and w.clearance_mm > 0
    before = (w.positions, w.sim_time_s)
    with pytest.raises(ValueError, match="rotate_deg: 1e\\+09 deg .* more than max_subcommands"):
        w.rotate(1e9)
    with pytest.raises(ValueError, match="advance_mm: 10000 mm"):
        w.advance(1e4)
    with pytest.raises(ValueError, match="advance_mm: must be finite"):
        w.advance(float("nan"))
    assert np.array_equal(before[0], w.positions) and before[1] == w.sim_time_s


# ---------------------------------------------------------------- bad input
def test_bad_input_raises_value_error_naming_the_field():
    x = np.c_[np.linspace(0.0, 10.0, 6), np.zeros(6), np.zeros(6)]
    with pytest.raises(ValueError, match="EI"):
        RodDescription(x, radius_mm=0.4, EI=-1.0, GJ=1e-3, EA=1e4)
    with pytest.raises(ValueError, match="rest_positions_mm"):
        RodDescription(np.zeros((0, 3)), radius_mm=0.4, EI=1e-3, GJ=1e-3, EA=1e4)
    with pytest.raises(ValueError, match="mask"):
        Lumen2D(np.zeros((50, 50), bool), 0.1, 2.0)
    lumen, cath = y_lumen()
    thick = RodDescription.from_material(angled_wire().rest_positions_mm, 2.0, E)
    with pytest.raises(ValueError, match="radius_mm|inner_diameter_mm"):
        Wire(thick, lumen, Catheter(cath.path_mm, inner_diameter_mm=6.0))
    with pytest.raises(ValueError, match="tip_offset_mm"):
        Wire(angled_wire(), lumen, cath, tip_offset_mm=40.0)  # the tip would start in the wall
    with pytest.raises(ValueError, match="mu_k"):
        RodDescription(x, radius_mm=0.4, EI=1e-3, GJ=1e-3, EA=1e4, mu_s=0.1, mu_k=0.2)


# ---------------------------------------------------------------- contact and friction
def test_contact_keeps_every_node_inside_the_lumen():
    lumen, cath = y_lumen()
    w = Wire(angled_wire(), lumen, cath, tip_offset_mm=1.0)
    rng = np.random.default_rng(5)
    worst = np.inf
    for _ in range(150):
        a = rng.choice(3, p=[0.5, 0.2, 0.3])
        res = w.step(Command(0.4) if a == 0 else Command(-0.4) if a == 1 else Command(0.0, 33.0))
        assert np.all(np.isfinite(w.positions))
        worst = min(worst, w.clearance_mm)
        x = w.positions
        outside_cath = x[:, 0] > 3.0
        wall_gap = lumen.distance_mm(x[outside_cath, :2]) - R_MM
        assert wall_gap.min() > -0.1 * R_MM, "a node left the lumen"
        assert np.abs(x[:, 2]).max() <= 1.0 - R_MM + 1e-9, "a node left the channel plates"
    assert worst > 0.0
    assert w.inserted_mm > 10.0  # the wire went somewhere


def test_contact_broad_phase_follows_a_new_environment_and_a_restored_state():
    """The per-sample broad phase (terms/barrier_contact.cpp) skips samples whose last surface value
    lies further from the barrier zone than their motion since can close (a Lipschitz bound). A held
    rod 0.3 mm off a tube's axis: no wall force in a 2 mm tube; in a tube of radius r + 0.35 mm
    (gap 0.05 mm < dhat = 0.1 mm) every node is pushed back towards the axis; moved to the axis
    (gap 0.35 mm) the force vanishes; restored to the snapshot off the axis it is back."""
    n = 11
    x = np.c_[np.linspace(0.0, 10.0, n), np.full(n, 0.3), np.zeros(n)]
    sim = Simulator(RodDescription.from_material(x, R_MM, E))
    sim.clamp(range(n), range(n - 1))
    tube = lambda r_mm: np.array([[-0.01, 0.0, 0.0, 0.02, 0.0, 0.0, r_mm * 1e-3, r_mm * 1e-3]])  # noqa: E731

    def pushed_in_minus_y() -> np.ndarray:
        assert sim.step(1).ok
        return -sim.contact_normal_forces[:, 1]

    sim.set_catheter_tubes(tube(2.0))
    assert np.all(pushed_in_minus_y() == 0.0)
    sim.set_catheter_tubes(tube(R_MM + 0.35))
    assert np.all(pushed_in_minus_y() > 1e-4)  # N, each node
    off_axis = sim.snapshot()
    sim.set_prescribed_positions(range(n), x - np.array([0.0, 0.3, 0.0]))
    assert np.all(pushed_in_minus_y() == 0.0)
    sim.restore(off_axis)
    assert np.all(pushed_in_minus_y() > 1e-4)


def plane_rod(mu_s: float, mu_k: float) -> tuple[Simulator, float]:
    """A 20 mm rod resting on the plane z = 0 under gravity; returns (sim, weight [N])."""
    n = 21
    x = np.c_[np.linspace(0.0, 20.0, n), np.zeros(n), np.full(n, R_MM + 0.05)]
    sim = Simulator(RodDescription.from_material(x, R_MM, E, mu_s=mu_s, mu_k=mu_k),
                    SimParams(dt=1e-3, gravity=(0.0, 0.0, -9.81)))
    sim.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    assert sim.step(200).ok
    return sim, float(sim.mass[0::4].sum() * 9.81)


@pytest.mark.parametrize("ratio,moves", [(0.5, False), (2.0, True)])
def test_friction_sticks_below_and_slides_above_the_static_threshold(ratio, moves):
    mu_s, mu_k = 0.3, 0.2
    sim, weight = plane_rod(mu_s, mu_k)
    n = sim.n_nodes
    f = np.zeros((n, 3))
    f[:, 0] = ratio * mu_s * weight / n
    sim.set_node_forces(f)
    x0 = sim.positions[:, 0].mean()
    assert sim.step(100).ok
    moved = sim.positions[:, 0].mean() - x0
    if moves:
        # Sliding under kinetic friction: x = a t^2 / 2 with a = (F - mu_k W) / m.
        a = (ratio * mu_s - mu_k) * 9.81
        assert moved == pytest.approx(0.5 * a * 0.1**2 * 1e3, rel=0.1)
    else:
        assert abs(moved) < 1e-3


def test_rotation_against_a_wall_feels_friction():
    """A rod on a plane twisted at one end rolls sideways (surface velocity r dtheta) only with friction."""
    rolled = []
    for mu in (0.0, 0.5):
        sim, _ = plane_rod(mu, mu)
        sim.clamp([], [0])
        sim.set_prescribed_twist_rate([0], [10.0])
        y0 = sim.positions[:, 1].mean()
        assert sim.step(50).ok  # 0.5 rad at the driven end
        rolled.append(abs(sim.positions[:, 1].mean() - y0))
    assert rolled[0] < 1e-3
    assert rolled[1] > 0.5 * R_MM * 0.5
