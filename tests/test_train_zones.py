"""Tip zones for the mixed fill (Table 1, M3/D1/D2), against the bundled lad2d phantom's zone intervals."""

from __future__ import annotations

import numpy as np
import pytest

from gwtool.train.envs import ZoneLocator


@pytest.fixture(scope="module")
def lad2d():
    from gwtool.phantom import Phantom

    return Phantom.load("lad2d")


def test_targets_lie_in_their_own_zone(lad2d):
    locate = ZoneLocator(lad2d)
    for name, target in lad2d.targets.items():
        assert locate({"tip_px": target.position_px}) == target.zone, name


def test_main_vessel_split_at_the_zone_boundaries(lad2d):
    """Points on the main vessel change zone exactly where their path distance crosses the intervals."""
    locate = ZoneLocator(lad2d)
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
            assert locate({"tip_px": p}) == expected
            checked += 1
    assert checked > 50


def test_side_branch_takes_the_zone_of_its_origin(lad2d):
    locate = ZoneLocator(lad2d)
    side = lad2d.targets["prox-side"]
    # every point of the prox-side branch beyond the main vessel is proximal, however far it goes
    assert {locate({"tip_px": p}) for p in side.path_px[-len(side.path_px) // 3:]} == {"proximal"}


def test_info_zone_wins_and_missing_tip_gives_none(lad2d):
    locate = ZoneLocator(lad2d)
    assert locate({"zone": "distal", "tip_px": lad2d.targets["prox-main"].position_px}) == "distal"
    assert locate({}) is None
    assert ZoneLocator(None)({"tip_px": np.zeros(2)}) is None


def test_mixed_fill_policy_region_ends_at_the_transferred_models_targets(lad2d):
    """M3's fill: P2's policy only where P2 acted (until its episodes ended in the proximal targets' goal
    discs), WRA beyond, even inside the proximal zone (lad2d: prox-main at 109 px, the zone ends at 144 px)."""
    from gwtool.train.fill import ZoneMixedActor

    locate = ZoneLocator(lad2d)
    prox_main = locate.main_distance({"tip_px": lad2d.targets["prox-main"].position_px})
    assert prox_main == pytest.approx(109.2, abs=1.0) and lad2d.zones["proximal"][1] == pytest.approx(144.0)
    assert locate.reach_px(["proximal"]) == pytest.approx(prox_main - 6.0)  # the edge of prox-main's goal disc
    med_main = locate.main_distance({"tip_px": lad2d.targets["med-main"].position_px})
    assert locate.reach_px(["proximal", "medial"]) == pytest.approx(med_main - 6.0)
    assert locate.reach_px(["proximal", "medial"]) < lad2d.zones["medial"][1]
    assert locate.reach_px(["distal"]) > lad2d.zones["distal"][0] and ZoneLocator(None).reach_px(["proximal"]) is None

    actor = ZoneMixedActor(lambda o, i: 0, lambda o, i: 2, ["proximal"], locate, locate.reach_px(["proximal"]))
    path = np.asarray(lad2d.targets["med-main"].path_px, float)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    chosen = {d: actor(None, {"tip_px": path[np.argmin(np.abs(arc - d))]}) for d in (60, 100, 108, 140, 160)}
    assert chosen == {60: 0, 100: 0, 108: 2, 140: 2, 160: 2}  # 0: policy, 2: WRA
    assert actor.counts == {"policy": 2, "wra": 3}
    whole_zone = ZoneMixedActor(lambda o, i: 0, lambda o, i: 2, ["proximal"], locate)  # no reach: the zone decides
    assert whole_zone(None, {"tip_px": path[np.argmin(np.abs(arc - 140))]}) == 0
