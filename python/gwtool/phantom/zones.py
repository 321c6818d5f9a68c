"""Proximal, medial and distal zones: intervals of path length along the main vessel (paper, Figure 2a)."""

from __future__ import annotations

ZONES = ("proximal", "medial", "distal")
ZONE_PREFIX = {"proximal": "prox", "medial": "med", "distal": "dist"}
DEFAULT_FRACTIONS = (0.3, 0.7)


def default_zones(main_length_px: float, fractions: tuple[float, float] = DEFAULT_FRACTIONS) -> dict[str, list[float]]:
    """Split the main vessel at the given fractions of its length: {zone: [start_px, end_px]}."""
    a, b = (f * main_length_px for f in fractions)
    return {"proximal": [0.0, a], "medial": [a, b], "distal": [b, main_length_px]}


def zone_of(dist_along_main_px: float, zones: dict[str, list[float]]) -> str:
    """The zone containing a path distance along the main vessel (beyond the ends: the first/last zone)."""
    for name in ZONES:
        lo, hi = zones[name]
        if dist_along_main_px < hi:
            return name
    return ZONES[-1]
