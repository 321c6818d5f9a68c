"""The paper's experiments as presets (Table 1): stage, initial replay composition, transfer and demos.

Targets are the phantom's targets of the stage (lad2d follows Table 1: prox-main/prox-side,
med-main/med-side, and dist-main/med-side/prox-side for the distal stage).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from gwtool.errors import GwtoolError
from gwtool.train.config import WRA_DEFAULT, WRA_DISTAL, RunConfig, merge, validate_config


@dataclass(frozen=True)
class Preset:
    """One row of Table 1."""

    name: str
    stage: str
    description: str
    fill_method: str  # wra | policy | mixed
    fill_steps: int
    wra: tuple[float, float, float] = WRA_DEFAULT
    policy_zones: tuple[str, ...] = ()  # mixed fill: zones where the transferred policy acts
    init_from: str | None = None  # the preset whose model.pt must be passed as --init (TR)
    reset_head: bool = False  # WI: re-initialise the final layer after transfer
    demos: bool = False  # HD: demonstrations in replay + DQfD pre-training
    pretrain_updates: int = 0

    def overrides(self) -> dict[str, Any]:
        """The RunConfig fields this preset sets."""
        out: dict[str, Any] = {
            "model": self.name,
            "preset": self.name,
            "stage": self.stage,
            "reset_head": self.reset_head,
            "fill": {
                "method": self.fill_method,
                "steps": self.fill_steps,
                "wra": list(self.wra),
                "policy_zones": list(self.policy_zones),
            },
        }
        if self.demos:
            out["agent"] = {"pretrain_steps": self.pretrain_updates}
        return out


PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset("P1", "proximal", "demonstrations (DQfD) + WRA fill", "wra", 10_000, demos=True, pretrain_updates=1000),
        Preset("P2", "proximal", "WRA fill only", "wra", 10_000),
        Preset("M1", "medial", "demonstrations (DQfD) + WRA fill in prox and med", "wra", 10_000, demos=True,
               pretrain_updates=1000),
        Preset("M2", "medial", "transfer from P1, fill by P1's policy", "policy", 10_000, init_from="P1"),
        Preset("M3", "medial", "transfer from P2, fill by P2's policy in prox then WRA in med", "mixed", 10_000,
               policy_zones=("proximal",), init_from="P2"),
        Preset("D1", "distal", "transfer from M3, fill by M3's policy in prox+med then WRA 0.6/0.2/0.2 in dist",
               "mixed", 20_000, wra=WRA_DISTAL, policy_zones=("proximal", "medial"), init_from="M3"),
        Preset("D2", "distal", "as D1 with the final layer re-initialised", "mixed", 20_000, wra=WRA_DISTAL,
               policy_zones=("proximal", "medial"), init_from="M3", reset_head=True),
    )
}


def get_preset(name: str) -> Preset:
    """A preset by name (case-insensitive); an unknown name raises GwtoolError listing the valid ones."""
    preset = PRESETS.get(name.upper())
    if preset is None:
        raise GwtoolError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}")
    return preset


def check_requirements(preset: Preset, init: str | None, demos: str | None) -> None:
    """A preset that transfers needs --init, one with demonstrations needs --demos."""
    if preset.init_from and not init:
        raise GwtoolError(
            f"preset {preset.name} initialises from {preset.init_from}'s model: pass --init RUN_{preset.init_from}/model.pt"
        )
    if preset.demos and not demos:
        raise GwtoolError(
            f"preset {preset.name} uses demonstrations: pass --demos DIR "
            "(e.g. written by `gwtool demo script` or `gwtool demo record`)"
        )


def _zones_before(stage: str) -> list[str]:
    """Zones proximal to a stage's own zone (where a transferred policy already knows the way)."""
    order = ["proximal", "medial", "distal"]
    return order[: order.index(stage)]


def compose_config(preset: str | None = None, yaml_data: dict[str, Any] | None = None,
                   yaml_source: object | None = None, **options: Any) -> RunConfig:
    """Build a RunConfig: preset < YAML < explicit options (None options are not given).

    `options` are RunConfig fields plus the shorthands fill_method, fill_steps and wra.
    """
    data: dict[str, Any] = {}
    yaml_data = dict(yaml_data or {})
    name = preset or yaml_data.get("preset")
    chosen = get_preset(name) if name else None
    if chosen is not None:
        data = chosen.overrides()
    data = merge(data, yaml_data)
    given = {k: v for k, v in options.items() if v is not None}
    fill = {k2: given.pop(k1) for k1, k2 in (("fill_method", "method"), ("fill_steps", "steps"), ("wra", "wra"))
            if k1 in given}
    if chosen is not None and "stage" in given and given["stage"] != chosen.stage:
        raise GwtoolError(f"preset {chosen.name} trains the {chosen.stage} stage, not --stage {given['stage']}")
    data = merge(data, given)
    if fill:
        data = merge(data, {"fill": fill})
    fill_data = data.get("fill", {})
    if fill_data.get("method") == "mixed" and not fill_data.get("policy_zones"):
        data = merge(data, {"fill": {"policy_zones": _zones_before(data.get("stage", "proximal"))}})
    if chosen is not None:
        check_requirements(chosen, data.get("init"), data.get("demos"))
    return validate_config(data, yaml_source)
