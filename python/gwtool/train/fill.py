"""Initial replay fill (Table 1): transitions made before learning, with no network updates.

Actions come from weighted random action (WRA, probabilities forward/backward/rotate), from the
transferred policy (noisy acting, as in training), or mixed by zone: the policy while the tip is in
the part of `policy_zones` the transferred model was trained to navigate, WRA elsewhere (M3: P2's
policy up to the proximal targets, WRA from there through the medial zone). Table 1's "Prox" segment
is the navigation area of the proximal experiment, which ends at its targets; a phantom's proximal
zone may reach beyond them (lad2d: prox-main lies 109 px along the main vessel, the zone ends at
144 px). P2's episodes ended on entering prox-main's goal disc, so P2 has never acted beyond it: it
dithers there (measured: 3,000 of 3,000 fill steps by the policy, every episode timed out at 109-112
px) and the fill would hold no medial transition at all. The region therefore ends at the edge of the
goal disc of the farthest target of `policy_zones`, when the phantom has a centreline graph.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from gwtool.train.config import FillConfig

Actor = Callable[[np.ndarray, dict[str, Any]], int]


class WeightedRandomAction:
    """Draws forward/backward/rotate with fixed probabilities from the run's seeded generator."""

    def __init__(self, probabilities: tuple[float, float, float], rng: np.random.Generator) -> None:
        self.p = np.asarray(probabilities, dtype=float)
        self.rng = rng

    def __call__(self, obs: np.ndarray, info: dict[str, Any]) -> int:
        return int(self.rng.choice(3, p=self.p))


class ZoneMixedActor:
    """The policy inside `policy_zones` (up to `reach_px` along the main vessel when given, measured on the
    tip by `distance_of(info)`), WRA elsewhere; counts how many actions each source chose."""

    def __init__(self, policy: Actor, wra: Actor, policy_zones: list[str], zone_of: Callable[[dict], str | None],
                 reach_px: float | None = None, distance_of: Callable[[dict], float | None] | None = None) -> None:
        self.policy, self.wra, self.zones, self.zone_of = policy, wra, set(policy_zones), zone_of
        self.reach_px, self.distance_of = reach_px, distance_of
        self.counts = {"policy": 0, "wra": 0}

    def in_policy_region(self, info: dict[str, Any]) -> bool:
        if self.zone_of(info) not in self.zones:
            return False
        distance = self.distance_of(info) if self.reach_px is not None and self.distance_of is not None else None
        return distance is None or distance <= self.reach_px

    def __call__(self, obs: np.ndarray, info: dict[str, Any]) -> int:
        if self.in_policy_region(info):
            self.counts["policy"] += 1
            return self.policy(obs, info)
        self.counts["wra"] += 1
        return self.wra(obs, info)


def policy_reach_px(phantom: Any | None, zones: list[str]) -> float | None:
    """Where along the main vessel the episodes of a model trained on the targets of `zones` ended: the edge
    of the farthest such target's goal disc (its main-vessel distance minus the goal radius); None without a
    phantom or such targets. Beyond it that model has never acted."""
    if phantom is None:
        return None
    reach = [phantom.main_distance_px(t.position_px) - float(t.goal_radius_px)
             for t in phantom.targets.values() if str(t.zone) in zones]
    return max(reach) if reach else None


def fill_actor(cfg: FillConfig, policy: Actor | None, rng: np.random.Generator,
               zone_of: Callable[[dict], str | None], phantom: Any | None = None) -> Actor:
    """The action source of a fill method (`phantom` bounds a mixed fill's policy region, see the docstring)."""
    wra = WeightedRandomAction(cfg.wra, rng)
    if cfg.method == "wra":
        return wra
    if policy is None:
        raise ValueError(f"fill method {cfg.method!r} needs a policy")
    if cfg.method == "policy":
        return policy
    distance_of = (lambda info: phantom.main_distance_px(info["tip_px"]) if "tip_px" in info else None) \
        if phantom is not None else None
    return ZoneMixedActor(policy, wra, cfg.policy_zones, zone_of, policy_reach_px(phantom, cfg.policy_zones),
                          distance_of)
