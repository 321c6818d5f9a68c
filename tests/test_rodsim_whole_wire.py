"""The whole wire (default Wire): set-up presets and their validation, the catheter path, the wire laid
from its tail behind the rollers to the ostium, the start state after a pull-back, the lost motion
it gives, roller slip against a blocked tip, determinism, and the coarse shaft against the
full-resolution DER on the same wire and path (the justification of the shaft's discretisation)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from gwtool.polyline import arc_length
from gwtool.rodsim import Catheter, Command, Device, Lumen2D, Wire
from gwtool.rodsim import catheter_path as cp
from gwtool.rodsim.setup import Setup, SetupError, list_setups


def channel(length_mm: float = 60.0, width_mm: float = 3.0, mm_per_px: float = 0.1) -> Lumen2D:
    """A straight 2D channel along +x at y = 10 mm from x = 0 (the ostium at its start), 3 mm deep."""
    h, w = int(20 / mm_per_px), int(length_mm / mm_per_px)
    mask = np.zeros((h, w), bool)
    half = int(round(width_mm / 2 / mm_per_px))
    mask[int(10 / mm_per_px) - half: int(10 / mm_per_px) + half + 1, 1:] = True
    return Lumen2D(mask, mm_per_px, 3.0)


OSTIUM = np.array([2.0, 10.0, 0.0])


def bench_catheter(setup: Setup | None = None) -> Catheter:
    st = setup or Setup.default()
    path = st.catheter_path_mm(OSTIUM, (1.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    return Catheter(path, 1.8, mu_s=st.catheter.mu_s, mu_k=st.catheter.mu_k)


def whole_wire(setup: Setup | None = None, **config) -> Wire:
    st = setup or Setup.default()
    return Wire(Device.default(), channel(), bench_catheter(st), drive=st.drive, **config)


def tip_arc(w: Wire) -> float:
    """The tip's position along the channel (x) [mm]."""
    return float(w.tip_position[0])


# ---------------------------------------------------------------- set-ups and the catheter path
def test_presets_load_and_describe_their_catheter():
    assert {"bench_jl35", "transfemoral_jl35"} <= set(list_setups())
    for name in list_setups():
        st = Setup.preset(name)
        path = st.catheter.local_path()
        assert arc_length(path)[-1] == pytest.approx(1000.0, abs=1.0)  # a 100 cm guide
        assert np.allclose(path[-1], 0.0) and np.allclose(path[-1] - path[-2], [np.linalg.norm(path[-1] - path[-2]), 0, 0])
    assert math.degrees(cp.total_turning(Setup.default().catheter.local_path())) > 180.0


def test_arcs_have_their_radius_length_and_turning_and_placement_keeps_them():
    local = cp.build_local([cp.Straight(10.0), cp.Arc(20.0, 90.0, (0.0, 0.0, 1.0)), cp.Straight(5.0)])
    assert arc_length(local)[-1] == pytest.approx(15.0 + 20.0 * math.pi / 2, rel=1e-3)
    assert cp.total_turning(local) == pytest.approx(math.pi / 2, rel=1e-9)
    assert 1.0 / cp.curvature(local).max() == pytest.approx(20.0, rel=1e-3)
    # Walking back from the tip the path turns up (+z): the hub lies 20 mm up, 10 + 20 mm back.
    assert np.allclose(local[0], [-30.0, 0.0, 25.0], atol=1e-6)
    world = cp.place(local, (5.0, 6.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    assert np.allclose(world[-1], [5.0, 6.0, 0.0]) and np.allclose(world[0], [5.0, -24.0, 25.0], atol=1e-6)


def test_setup_files_are_validated_naming_file_and_field(tmp_path):
    good = Setup.default().model_dump(mode="json")
    path = tmp_path / "s.yaml"

    def write(data) -> None:
        path.write_text(yaml.safe_dump(data))

    write(good)
    assert Setup.from_yaml(path) == Setup.default()
    cases = [
        (("drive", "rollers", "mu_k"), 0.9, "mu_k"),  # above mu_s
        (("catheter", "mu_s"), -0.1, "catheter.mu_s"),
        (("catheter", "segments", 1, "radius_mm"), 0.5, "radius_mm"),  # tighter than the wire can follow
        (("catheter", "segments", 0, "straight_mm"), 5000.0, "straight_mm"),
        (("drive", "free_length_mm"), 0.0, "free_length_mm"),
        (("wire", "tip_stiffness_scale"), 0.0, "tip_stiffness_scale"),
        (("phantom", "depth_mm"), -3.0, "depth_mm"),
        (("catheter", "segments", 1, "toward"), [1.0, 0.0, 0.0], "toward"),  # parallel to the path
    ]
    for keys, value, field in cases:
        data = yaml.safe_load(yaml.safe_dump(good))
        node = data
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
        write(data)
        with pytest.raises(SetupError, match=field) as err:
            Setup.from_yaml(path)
        assert str(path) in str(err.value)
    data = yaml.safe_load(yaml.safe_dump(good))
    data["catheter"]["points_mm"] = [[-10.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    write(data)
    with pytest.raises(SetupError, match="either segments or points_mm"):
        Setup.from_yaml(path)
    data["catheter"].pop("segments")
    data["catheter"]["points_mm"] = [[-10.0, 5.0, 0.0], [-0.5, 0.0, 0.0], [0.0, 0.0, 0.0]]  # a kink: R < 2 mm
    write(data)
    with pytest.raises(SetupError, match="bends tighter"):
        Setup.from_yaml(path)
    path.write_text("name: [unclosed")
    with pytest.raises(SetupError, match="not valid YAML"):
        Setup.from_yaml(path)
    with pytest.raises(SetupError, match="unknown set-up preset"):
        Setup.preset("nope")


def test_setup_replace_and_wire_overrides():
    st = Setup.default().replace(**{"wire.vessel_mu_s": 0.3, "wire.vessel_mu_k": 0.2, "wire.tip_stiffness_scale": 2.0})
    dev = st.device()
    base = Device.default()
    assert all(s.mu_s == 0.3 and s.mu_k == 0.2 for s in dev.segments)
    a = base.discretise_arrays(length_mm=200.0)
    b = dev.discretise_arrays(length_mm=200.0)
    tip = np.arange(a["EI"].size) >= a["EI"].size - 20  # the distal 20 edges: the floppy tip
    assert np.allclose(b["EI"][tip], 2.0 * a["EI"][tip], rtol=1e-9)
    assert np.allclose(b["EI"][0], a["EI"][0])  # the core shaft keeps its stiffness
    # an explicit device (name, file or Device) wins over the set-up's, with the set-up's wire settings applied:
    # the one definition the simulator backend builds its wire from
    for explicit in ("radifocus_035_straight", Device.preset("radifocus_035_straight")):
        straight = st.device(explicit)
        assert straight.tip_angle_deg == Device.preset("radifocus_035_straight").tip_angle_deg
        assert all(s.mu_s == 0.3 and s.mu_k == 0.2 for s in straight.segments)
    with pytest.raises(Exception, match="vessel_mu_k"):
        Setup.default().replace(**{"wire.vessel_mu_s": 0.1, "wire.vessel_mu_k": 0.2})


# ---------------------------------------------------------------- the whole wire
@pytest.fixture(scope="module")
def wire() -> Wire:
    return whole_wire()


def test_whole_wire_runs_from_the_tail_behind_the_rollers_to_the_ostium(wire):
    line = wire.drive_line
    x = wire.positions
    # tail (travel + margin) + free length + 1000 mm catheter, and the tip within a few mm of the ostium
    assert line.s_tip == pytest.approx(220.0 + 40.0 + 1000.0, abs=1.0)
    assert line.s_tip < wire._arc[-1] < line.s_tip + 10.0
    assert abs(x[-1, 0] - OSTIUM[0]) < 0.5 and np.linalg.norm(x[-1] - OSTIUM) < 2.0
    assert np.linalg.norm(x[0] - line.point(0.0)[0]) < 10.0  # the tail end behind the rollers
    assert abs(wire.inserted_mm) < 1e-12  # the start state is insertion 0
    # Discretisation: fine at the tip and where the wire can meet a bend, coarse on straight runs.
    edges = np.diff(wire._arc)
    assert edges[-1] == pytest.approx(1.0) and edges.max() >= 15.0
    assert wire.n_nodes < 260
    assert all(g["holding"] for g in wire.sim.grips)


def test_the_start_state_is_in_tension_and_the_first_forwards_are_lost_motion():
    w = whole_wire()
    assert w.roller["force_n"] < 0.0  # pulled back: the rollers hold the wire in tension
    x0 = tip_arc(w)
    moves = []
    for _ in range(12):
        w.step(Command(0.4, 0.0))
        moves.append(tip_arc(w) - x0)
        x0 = tip_arc(w)
    moves = np.asarray(moves)
    # The wire first crosses the catheter's bends from their inner to their outer walls: the tip stays
    # (the paper's Figure 3: "four forward commands ... the guidewire tip does not advance").
    assert np.all(moves[:2] < 0.05) and moves[:4].sum() < 0.8
    lost = 6 * 0.4 - moves[:6].sum()  # roller travel the tip did not follow (measured 1.05 mm)
    assert 0.8 < lost < 2.0 * 0.455 * cp.total_turning(w.catheter.path_mm)  # below the 2 c Theta bound
    # Then it follows the rollers at ~0.4 mm per command (the wire is nearly inextensible).
    assert moves[-4:].mean() == pytest.approx(0.4, rel=0.2)
    assert 0.05 < w.roller["force_n"] < 1.0  # pushing through the catheter's bends against friction
    assert not w.flags.sim_error


def test_weak_rollers_slip_when_the_wire_resists_more_than_their_grip():
    st = Setup.default().replace(**{"drive.rollers.normal_force_n": 1.0})  # slips above 0.25 N
    w = Wire(Device.default(), channel(length_mm=12.0), bench_catheter(st), drive=st.drive)
    for _ in range(40):
        w.step(Command(0.4, 0.0))
    x = tip_arc(w)
    slipped = w.roller["slipped_mm"]
    for _ in range(5):
        w.step(Command(0.4, 0.0))
    assert w.roller["slipped_mm"] - slipped == pytest.approx(-2.0, abs=0.05)  # every command slips through
    assert abs(tip_arc(w) - x) < 0.05
    assert w.roller["force_n"] == pytest.approx(0.2 * 1.0, rel=0.02)  # kinetic mu_k N


def test_whole_wire_is_deterministic_and_snapshots_replay(wire):
    snap = wire.snapshot()
    cmds = [Command(0.4, 0.0), Command(0.0, 33.0), Command(0.4, 0.0), Command(-0.4, 0.0), Command(0.4, 0.0)]
    for c in cmds:
        wire.step(c)
    a = wire.positions.copy(), wire.twist.copy(), wire.roller["force_n"]
    wire.restore(snap)
    for c in cmds:
        wire.step(c)
    assert np.array_equal(wire.positions, a[0]) and np.array_equal(wire.twist, a[1]) and wire.roller["force_n"] == a[2]
    wire.restore(snap)


@pytest.fixture(scope="module")
def coarse_and_fine():
    """The default discretisation (1 mm at the tip, ~4 mm where the wire meets the catheter's bends,
    up to 50 mm on straight runs, sparse contact samples in the catheter) and a 1 mm DER of the whole
    wire with dense samples everywhere, each pushed by ten forwards after the pull-back:
    (nodes, lost motion [mm], tip advance of the last four forwards [mm], rollers' force [N])."""
    results = {}
    for name, cfg in (("coarse", {}), ("fine", {"max_edge_mm": 1.0, "bend_sagitta_mm": 1e-3})):
        w = whole_wire(**cfg)
        x0, moves, forces = tip_arc(w), [], []
        for _ in range(10):
            assert w.step(Command(0.4, 0.0)).ok
            moves.append(tip_arc(w) - x0)
            x0 = tip_arc(w)
            forces.append(w.roller["force_n"])
        results[name] = (w.n_nodes, 4.0 - sum(moves), float(np.mean(moves[-4:])), float(np.mean(forces[-4:])))
    return results


@pytest.mark.slow
def test_coarse_shaft_matches_the_full_resolution_der_once_the_wire_slides(coarse_and_fine):
    """Sliding through the catheter, the coarse shaft transmits the rollers' motion and needs their
    force as the full-resolution DER does: advance per forward within 5 %, force within 10 %."""
    (nc, _, adv_c, f_c), (nf, _, adv_f, f_f) = coarse_and_fine["coarse"], coarse_and_fine["fine"]
    assert nf > 4 * nc
    assert adv_c == pytest.approx(adv_f, rel=0.05) and adv_f == pytest.approx(0.4, rel=0.1)
    assert f_c == pytest.approx(f_f, rel=0.10)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="open (issue 12): the lost motion after the pull-back is not converged under "
                   "refinement (0.9-3.4 mm across discretisations from 181 to 3,500 nodes) and the coarse shaft gives "
                   "0.95 mm against the 1 mm DER's 1.6 mm")
def test_coarse_shaft_matches_the_full_resolution_der_lost_motion(coarse_and_fine):
    """The lost motion after the pull-back (the backlash of the clearance and the catheter's friction)
    within 15 % of the full-resolution DER's."""
    lost_c, lost_f = coarse_and_fine["coarse"][1], coarse_and_fine["fine"][1]
    assert lost_c == pytest.approx(lost_f, rel=0.15)
