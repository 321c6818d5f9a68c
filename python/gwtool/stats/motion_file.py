"""The motion-statistics file: what `gwtool stats motion --json` prints and `gwtool calibrate` reads.

One JSON object (format "gwtool-motion", version 1), documented in docs/calibration.md:
    deadband_px        the tracker deadband the counts were made with (px of the counted positions)
    camera_mm_per_px   the camera resolution the tracker saw the tip through (null: the phantom's pixels)
    mm_per_px          the scale of the counted pixels (the camera's, else the run's phantom image;
                       null when unknown)
    displacement       rows: model, zone, command (F/B/R), n, n_<bin> counts per DISPLACEMENT_BINS bin
                       (and p_<bin> shares, informative only); "all" pools the zones
    commands_before_move   rows: model, command, moves, n_<bin> counts per WAIT_BINS bin
    censored           {model: commands at episode ends that never moved the tip}
    episodes           {model: trajectories counted}
    steps              {model: commands counted (over all its trajectories)}
    summary            {model: the issue-12 shares (p_visible_F, ...)}, informative only
Counts are integers >= 0; every model has a row for each of its zones x F, B, R (a missing cell is an
error naming the model, zone and command) and one commands-before-move row per command.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from gwtool.errors import GwtoolError
from gwtool.stats.motion import COMMANDS, DISPLACEMENT_BINS, WAIT_BINS, MotionStats
from gwtool.yamlio import read_text, validate

FORMAT = "gwtool-motion"
VERSION = 1
MAX_BYTES = 16 << 20  # a motion file is a few kB per model
MAX_ROWS = 10_000


class _Row(BaseModel):
    model_config = ConfigDict(extra="allow")  # p_<bin> shares ride along; the counts are what is read

    model: str = ""
    command: Literal["F", "B", "R"]

    def counts(self, bins: tuple[str, ...], where: str) -> np.ndarray:
        extra = self.model_extra or {}
        missing = [b for b in bins if f"n_{b}" not in extra]
        if missing:
            raise ValueError(f"{where}: missing count(s) {', '.join('n_' + b for b in missing)}")
        out = []
        for b in bins:
            v = extra[f"n_{b}"]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 or v != int(v):
                raise ValueError(f"{where}: n_{b} must be a whole number >= 0, got {v!r}")
            out.append(int(v))
        return np.array(out, dtype=np.int64)


class DisplacementRow(_Row):
    zone: str = Field(min_length=1, max_length=64)
    n: int = Field(ge=0)


class WaitRow(_Row):
    moves: int = Field(ge=0)


class MotionFile(BaseModel):
    """The validated file; `stats()` gives each model's MotionStats."""

    model_config = ConfigDict(extra="forbid")

    format: Literal["gwtool-motion"] = FORMAT
    version: Literal[1] = VERSION
    deadband_px: float = Field(ge=0, allow_inf_nan=False)
    camera_mm_per_px: float | None = Field(None, gt=0, allow_inf_nan=False)
    mm_per_px: float | None = Field(None, gt=0, allow_inf_nan=False)
    displacement: list[DisplacementRow] = Field(min_length=1, max_length=MAX_ROWS)
    commands_before_move: list[WaitRow] = Field(max_length=MAX_ROWS)
    censored: dict[str, int] = {}
    episodes: dict[str, int] = {}
    steps: dict[str, int] = {}
    summary: dict[str, dict[str, float]] = {}

    @model_validator(mode="after")
    def _cells(self) -> "MotionFile":
        for i, row in enumerate(self.displacement):
            counts = row.counts(DISPLACEMENT_BINS, f"displacement.{i}")
            if int(counts.sum()) != row.n:
                raise ValueError(f"displacement.{i}: n = {row.n} but the bin counts add up to {int(counts.sum())}")
        for i, row in enumerate(self.commands_before_move):
            counts = row.counts(WAIT_BINS, f"commands_before_move.{i}")
            if int(counts.sum()) != row.moves:
                raise ValueError(f"commands_before_move.{i}: moves = {row.moves} but the bin counts add up to "
                                 f"{int(counts.sum())}")
        for model in self.models():
            zones = {r.zone for r in self.displacement if r.model == model}
            have = {(r.zone, r.command) for r in self.displacement if r.model == model}
            missing = [f"{z}/{c}" for z in sorted(zones) for c in COMMANDS if (z, c) not in have]
            if missing:
                raise ValueError(f"displacement: model {model!r} lacks the cell(s) {', '.join(missing)} "
                                 "(every zone needs rows for F, B and R)")
            waits = {r.command for r in self.commands_before_move if r.model == model}
            if waits and waits != set(COMMANDS):
                raise ValueError(f"commands_before_move: model {model!r} lacks the row(s) "
                                 f"{', '.join(c for c in COMMANDS if c not in waits)}")
        return self

    def models(self) -> list[str]:
        return list(dict.fromkeys(r.model for r in self.displacement))

    def stats(self, model: str) -> MotionStats:
        st = MotionStats(deadband=self.deadband_px, mm_per_px=self.mm_per_px)
        for r in self.displacement:
            if r.model == model:
                st.displacement.setdefault(r.zone, {})[r.command] = r.counts(DISPLACEMENT_BINS, "")
        for r in self.commands_before_move:
            if r.model == model:
                st.waits[r.command] = r.counts(WAIT_BINS, "")
        st.censored = int(self.censored.get(model, 0))
        st.episodes = int(self.episodes.get(model, 0))
        st.steps = int(self.steps.get(model, 0))
        return st


def to_json(stats: dict[str, MotionStats], deadband: float, camera_mm_per_px: float | None = None) -> dict:
    """The file's object for the models' MotionStats (what `gwtool stats motion --json` prints)."""
    scales = {s.mm_per_px for s in stats.values()}
    return {
        "format": FORMAT, "version": VERSION, "deadband_px": float(deadband), "camera_mm_per_px": camera_mm_per_px,
        "mm_per_px": scales.pop() if len(scales) == 1 else None,
        "displacement": [r for m, s in stats.items() for r in s.rows(m)],
        "commands_before_move": [r for m, s in stats.items() for r in s.wait_rows(m)],
        "censored": {m: s.censored for m, s in stats.items()},
        "episodes": {m: s.episodes for m, s in stats.items()},
        "steps": {m: s.steps for m, s in stats.items()},
        "summary": {m: s.summary() for m, s in stats.items()},
    }


def read_motion_file(path: str | Path) -> MotionFile:
    """Read and validate a motion-statistics JSON; GwtoolError naming the file and the field otherwise."""
    path = Path(path)
    text = read_text(path, max_bytes=MAX_BYTES)  # bounded, UTF-8; errors name the file
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise GwtoolError(f"not a JSON motion-statistics file (malformed at line {exc.lineno})", path) from None
    if not isinstance(data, dict):
        raise GwtoolError("a motion-statistics file holds one JSON object", path)
    return validate(MotionFile, data, path)
