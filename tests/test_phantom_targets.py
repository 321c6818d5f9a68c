"""Zoning, default targets and stages, subgoal spacing, terminal placement and path distance on a
synthetic tree of known geometry (straight main vessel, three side branches at known positions)."""

from __future__ import annotations

import numpy as np
import pytest

from gwtool.phantom import Phantom
from gwtool.phantom import schema as S
from gwtool.phantom.generate import VesselSpec, rasterise, sample_tree

ORIGINS = (80.0, 200.0, 320.0)


@pytest.fixture(scope="module")
def comb():
    specs = [VesselSpec(name="main", points_mm=[(0.0, 150.0), (200.0, 150.0), (420.0, 150.0)], length_mm=400.0,
                        diameter_mm=(14.0, 10.0))]
    for k, (s, a) in enumerate(zip(ORIGINS, (50.0, -50.0, 45.0))):
        specs.append(VesselSpec(name=f"s{k}", parent="main", origin_mm=s, angle_deg=a, length_mm=110.0,
                                diameter_mm=(9.0, 7.0)))
    tree = sample_tree(specs, step_mm=0.05)
    mask = rasterise(tree, (300, 440), 1.0).astype(bool)
    return tree, mask


def build(mask, **kw) -> Phantom:
    return Phantom.from_mask(mask, S.PhantomDoc(name="comb", mm_per_px=1.0, **kw))


def arc(poly):
    return np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])


def arc_of(path, pts):
    """Arc positions of points lying on `path`."""
    s = arc(path)
    return np.array([s[np.argmin(np.linalg.norm(path - p, axis=1))] for p in pts])


def test_zones_targets_and_stages(comb):
    _, mask = comb
    ph = build(mask)
    L = ph.main_length_px
    assert L == pytest.approx(400.0, rel=0.03)
    assert ph.zones["proximal"] == pytest.approx([0.0, 0.3 * L])
    assert ph.zones["medial"] == pytest.approx([0.3 * L, 0.7 * L])
    assert ph.zones["distal"] == pytest.approx([0.7 * L, L])
    assert set(ph.targets) == {"prox-main", "prox-side", "med-main", "med-side", "dist-main", "dist-side"}
    for name, frac in (("prox-main", 0.24), ("med-main", 0.62), ("dist-main", 0.94)):
        assert ph.targets[name].path_length_px == pytest.approx(frac * L, abs=3.0)
        assert ph.targets[name].vessel == 0
    for name, origin in zip(("prox-side", "med-side", "dist-side"), ORIGINS):
        t = ph.targets[name]
        assert t.vessel != 0 and t.zone == {"prox": "proximal", "med": "medial", "dist": "distal"}[name.split("-")[0]]
        assert origin < t.path_length_px < origin + 110.0
    assert ph.stages == {"proximal": ["prox-main", "prox-side"], "medial": ["med-main", "med-side"],
                         "distal": ["dist-main", "dist-side", "med-side", "prox-side"]}
    # custom fractions move the boundaries and the zone of the first side branch's target
    ph2 = build(mask, params=S.ParamsDoc(zone_fractions=(0.15, 0.6)))
    assert ph2.zones["proximal"][1] == pytest.approx(0.15 * ph2.main_length_px)
    assert ph2.targets["prox-main"].path_length_px == pytest.approx(0.12 * ph2.main_length_px, abs=3.0)


@pytest.mark.parametrize("spacing", [20.0, 12.0])
def test_subgoals_at_bifurcations_then_every_spacing(comb, spacing):
    _, mask = comb
    ph = build(mask, params=S.ParamsDoc(subgoal_spacing_px=spacing))
    t = ph.targets["dist-main"]
    g = ph.graph
    bifs = np.array([g.nodes[n]["xy"] for n in g if g.out_degree(n) >= 2])
    assert len(bifs) == 3
    for b in bifs:  # a subgoal exactly at every bifurcation on the path
        assert np.linalg.norm(t.subgoals_px - b, axis=1).min() < 0.6
    s_sub = np.sort(arc_of(t.path_px, t.subgoals_px))
    s_bif = np.sort(arc_of(t.path_px, bifs))
    anchors = np.concatenate([[0.0], s_bif])
    for s in s_sub:  # every other subgoal sits a whole number of spacings after the previous anchor
        a = anchors[anchors <= s + 0.6].max()
        k = (s - a) / spacing
        assert abs(k - round(k)) * spacing < 1.0
    gaps = np.diff(np.concatenate([[0.0], s_sub, [t.path_length_px]]))
    assert gaps.max() <= 1.5 * spacing + 1.0  # the 84 px window always holds a subgoal or the goal
    assert gaps.min() > 0.5 * spacing - 1.0 or gaps.min() > t.goal_radius_px
    assert t.path_length_px - s_sub.max() >= t.goal_radius_px


def test_terminals_inside_each_off_path_branch_entrance(comb):
    tree, mask = comb
    ph = build(mask)
    t = ph.targets["dist-main"]
    assert len(t.terminals_px) == 3
    main_pts = tree["main"].points_mm
    for term, origin, side in zip(sorted(t.terminals_px, key=lambda p: p[0]), ORIGINS, ("s0", "s1", "s2")):
        # on the side branch centreline, just past the main vessel wall plus the terminal radius
        assert np.linalg.norm(tree[side].points_mm - term, axis=1).min() < 2.0
        d_main = np.linalg.norm(main_pts - term, axis=1).min()
        r_main = tree["main"].diameter_mm[int(origin / 0.05)] / 2
        assert r_main + t.terminal_radius_px - 1.5 <= d_main <= r_main + t.terminal_radius_px + 3.0
        assert mask[int(round(term[1])), int(round(term[0]))]
    # a tip anywhere on the path's centreline never touches a terminal
    d = np.linalg.norm(t.path_px[:, None] - t.terminals_px[None], axis=2)
    assert d.min() > t.terminal_radius_px
    # a side target: the main continuation beyond its bifurcation is the only terminal
    ps = ph.targets["prox-side"]
    assert len(ps.terminals_px) == 1
    assert abs(ps.terminals_px[0][1] - 150.0) < 2.0 and ps.terminals_px[0][0] > ORIGINS[0]


def test_distance_to_goal_along_centreline(comb):
    _, mask = comb
    ph = build(mask)
    t = ph.targets["med-main"]
    assert ph.distance_to_goal_px(ph.entry_px, "med-main") == pytest.approx(t.path_length_px, abs=0.5)
    assert ph.distance_to_goal_px(t.position_px, t) == pytest.approx(0.0, abs=1e-6)
    d = ph.distance_to_goal_px(t.path_px[::10], "med-main")
    assert np.all(np.diff(d) < 0)  # decreasing towards the goal along the path
    # deep in the first side branch: back to its bifurcation, then along the main vessel
    side = ph.targets["prox-side"].position_px
    d_side = ph.distance_to_goal_px(side + np.array([0.3, 0.2]), "med-main")
    bif = min((n for n in ph.graph if ph.graph.out_degree(n) >= 2), key=lambda n: ph.graph.nodes[n]["dist_px"])
    s_bif = ph.graph.nodes[bif]["dist_px"]
    expect = (ph.targets["prox-side"].path_length_px - s_bif) + (t.path_length_px - s_bif)
    assert d_side == pytest.approx(expect, abs=1.5)
    # beyond the goal, distances grow again
    beyond = ph.targets["dist-main"].position_px
    assert ph.distance_to_goal_px(beyond, "med-main") == pytest.approx(
        ph.targets["dist-main"].path_length_px - t.path_length_px, abs=1.5)
