"""Initial replay fill (Table 1): transitions made before learning, with no network updates.

Actions come from weighted random action (WRA, probabilities forward/backward/rotate), from the
transferred policy (noisy acting, as in training), or mixed by zone: the policy while the tip is in
one of `policy_zones`, WRA elsewhere (M3: P2's policy in the proximal zone, WRA in the medial zone).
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
    """The policy inside `policy_zones`, WRA elsewhere; counts how many actions each source chose."""

    def __init__(self, policy: Actor, wra: Actor, policy_zones: list[str], zone_of: Callable[[dict], str | None]) -> None:
        self.policy, self.wra, self.zones, self.zone_of = policy, wra, set(policy_zones), zone_of
        self.counts = {"policy": 0, "wra": 0}

    def __call__(self, obs: np.ndarray, info: dict[str, Any]) -> int:
        if self.zone_of(info) in self.zones:
            self.counts["policy"] += 1
            return self.policy(obs, info)
        self.counts["wra"] += 1
        return self.wra(obs, info)


def fill_actor(cfg: FillConfig, policy: Actor | None, rng: np.random.Generator,
               zone_of: Callable[[dict], str | None]) -> Actor:
    """The action source of a fill method."""
    wra = WeightedRandomAction(cfg.wra, rng)
    if cfg.method == "wra":
        return wra
    if policy is None:
        raise ValueError(f"fill method {cfg.method!r} needs a policy")
    if cfg.method == "policy":
        return policy
    return ZoneMixedActor(policy, wra, cfg.policy_zones, zone_of)
