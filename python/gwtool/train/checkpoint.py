"""checkpoints/last.pt: the resumable state of a training run, written atomically and read with torch's
weights_only loader (run folders are files people exchange: loading one must never run code).

It holds plain types and tensors only: the config and the counters as dicts, the agent's state
(networks, optimiser, replay arrays as tensors, RNG states as dicts of ints), the WRA generator's
state, torch's RNG state and the loss statistics not yet written to TensorBoard.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from gwtool.agent.checkpoint_checks import check_keys
from gwtool.errors import GwtoolError
from gwtool.fileio import atomic_open

FORMAT = "gwtool-train-state"
VERSION = 1
PHASES = ("pretrain", "fill", "train", "done")
_RETIRED_COUNTERS = ("interrupted_episodes",)  # in checkpoints of older versions; no longer counted


@dataclass
class Counters:
    """Progress of a run, saved in every checkpoint."""

    phase: str = "pretrain"  # pretrain -> fill -> train -> done (demonstrations load at construction)
    demo_episodes: int = 0
    demo_transitions: int = 0
    pretrain_updates: int = 0
    fill_steps: int = 0
    fill_episodes: int = 0
    fill_policy_steps: int = 0
    fill_wra_steps: int = 0
    episode: int = 0  # completed training episodes (episodes.csv rows)
    train_steps: int = 0  # environment steps after the fill (updates every update_every of them)
    updates: int = 0  # gradient updates after the fill

    @classmethod
    def from_dict(cls, data: dict[str, Any], path: object) -> "Counters":
        """Counters of a checkpoint: every field present with its type; GwtoolError naming the file else."""
        values = {}
        for f in dataclasses.fields(cls):
            v = data.get(f.name)
            ok = v in PHASES if f.name == "phase" else isinstance(v, int) and not isinstance(v, bool) and v >= 0
            if not ok:
                raise GwtoolError(f"checkpoint counter {f.name!r} is {v!r}", path)
            values[f.name] = v
        unknown = sorted(set(data) - set(values) - set(_RETIRED_COUNTERS))
        if unknown:
            raise GwtoolError(f"checkpoint has an unknown counter {unknown[0]!r}", path)
        return cls(**values)


def write_state(path: Path, state: dict[str, Any]) -> None:
    """Write the training state atomically; temp files a killed earlier write left behind are removed first."""
    with atomic_open(path, "wb", clean_stale=True) as fh:
        torch.save({"format": FORMAT, "format_version": VERSION, **state}, fh)


def read_state(path: Path) -> dict[str, Any]:
    """The training state of a checkpoint, checked: GwtoolError naming the file for anything else."""
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # truncated, foreign, or holding Python objects (refused: unpickling them runs code)
        raise GwtoolError(f"unreadable checkpoint ({type(exc).__name__}): not a gwtool training state of plain "
                          "values and tensors", path) from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise GwtoolError("not a gwtool training checkpoint", path)
    version = state.get("format_version")
    if not isinstance(version, int) or isinstance(version, bool) or version != VERSION:
        raise GwtoolError(f"checkpoint format version {version!r} is not supported (this gwtool reads {VERSION})", path)
    check_keys(state, {"config": dict, "counters": dict, "agent": dict, "wra_rng": dict, "torch_rng": torch.Tensor},
               path)
    stats = state.get("pending_stats", {})
    if not isinstance(stats, dict) or not all(isinstance(k, str) and isinstance(v, list)
                                              and all(isinstance(x, float) for x in v) for k, v in stats.items()):
        raise GwtoolError("checkpoint entry 'pending_stats' is not a mapping of name: [float, ...]", path)
    return state
