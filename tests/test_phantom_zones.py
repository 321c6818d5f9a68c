"""Phantom.zone_of (the mixed fill of Table 1, M3/D1/D2, and stats per zone) against lad2d's zone intervals."""

from __future__ import annotations

import numpy as np
import pytest

from gwtool.train.envs import tip_zone


@pytest.fixture(scope="module")
def lad2d():
    from gwtool.phantom import Phantom

    return Phantom.load("lad2d")


def test_targets_lie_in_their_own_zone(lad2d):
    for name, target in lad2d.targets.items():
        assert lad2d.zone_of(target.position_px) == target.zone, name
    positions = np.stack([t.position_px for t in lad2d.targets.values()])
    assert lad2d.zone_of(positions).tolist() == [t.zone for t in lad2d.targets.values()]  # (n, 2) at once


def test_main_vessel_split_at_the_zone_boundaries(lad2d):
    """Points on the main vessel change zone exactly where their path distance crosses the intervals."""
    g = lad2d.graph
    checked = 0
    for u, v, data in g.edges(data=True):
        if data["vessel"] != 0:
            continue
        poly = np.asarray(data["polyline"], float)
        s = g.nodes[u]["dist_px"] + np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])
        for p, d in zip(poly[::3], s[::3]):
            expected = next((z for z in ("proximal", "medial", "distal") if d < lad2d.zones[z][1]), "distal")
            lo, hi = lad2d.zones[expected]
            if min(d - lo, hi - d) < 2.0:  # a pixel from a boundary either side is fine
                continue
            assert lad2d.zone_of(p) == expected
            checked += 1
    assert checked > 50


def test_side_branch_takes_the_zone_of_its_origin(lad2d):
    side = lad2d.targets["prox-side"]
    # every point of the prox-side branch beyond the main vessel is proximal, however far it goes
    assert set(lad2d.zone_of(side.path_px[-len(side.path_px) // 3:]).tolist()) == {"proximal"}


def test_tip_zone_info_zone_wins_and_missing_tip_gives_none(lad2d):
    """The training loop's zone of an env info: the env's own info["zone"] first, else the phantom's."""
    zone = tip_zone(lad2d)
    assert zone({"zone": "distal", "tip_px": lad2d.targets["prox-main"].position_px}) == "distal"
    assert zone({"tip_px": lad2d.targets["med-main"].position_px}) == "medial"
    assert zone({}) is None
    assert tip_zone(None)({"tip_px": np.zeros(2)}) is None


def test_mixed_fill_policy_region_ends_at_the_transferred_models_targets(lad2d):
    """M3's fill: P2's policy only where P2 acted (until its episodes ended in the proximal targets' goal
    discs), WRA beyond, even inside the proximal zone (lad2d: prox-main at 109 px, the zone ends at 144 px)."""
    from gwtool.train.fill import FillConfig, ZoneMixedActor, fill_actor, policy_reach_px

    prox_main = lad2d.main_distance_px(lad2d.targets["prox-main"].position_px)
    assert prox_main == pytest.approx(109.2, abs=1.0) and lad2d.zones["proximal"][1] == pytest.approx(144.0)
    assert policy_reach_px(lad2d, ["proximal"]) == pytest.approx(prox_main - 6.0)  # the edge of prox-main's goal disc
    med_main = lad2d.main_distance_px(lad2d.targets["med-main"].position_px)
    assert policy_reach_px(lad2d, ["proximal", "medial"]) == pytest.approx(med_main - 6.0)
    assert policy_reach_px(lad2d, ["proximal", "medial"]) < lad2d.zones["medial"][1]
    assert policy_reach_px(lad2d, ["distal"]) > lad2d.zones["distal"][0] and policy_reach_px(None, ["proximal"]) is None

    cfg = FillConfig(method="mixed", policy_zones=["proximal"])
    actor = fill_actor(cfg, lambda o, i: 0, np.random.default_rng(0), tip_zone(lad2d), lad2d)
    assert isinstance(actor, ZoneMixedActor)
    actor.wra = lambda o, i: 2
    path = np.asarray(lad2d.targets["med-main"].path_px, float)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    chosen = {d: actor(None, {"tip_px": path[np.argmin(np.abs(arc - d))]}) for d in (60, 100, 108, 140, 160)}
    assert chosen == {60: 0, 100: 0, 108: 2, 140: 2, 160: 2}  # 0: policy, 2: WRA
    assert actor.counts == {"policy": 2, "wra": 3}
    whole_zone = ZoneMixedActor(lambda o, i: 0, lambda o, i: 2, ["proximal"], tip_zone(lad2d))  # no reach: the zone
    assert whole_zone(None, {"tip_px": path[np.argmin(np.abs(arc - 140))]}) == 0
