"""The robot log: every command a robot carried out and the tip position the camera saw after it.

This is the input format of `gwtool calibrate` (issue 13); this module owns it (writer and validated reader).

`LOG.csv`, one row per observation, columns in this order:
    episode   int >= 1, non-decreasing through the file
    step      int, 0, 1, 2, ... within an episode: 0 is the start position after RESET (empty command),
              k >= 1 the k-th command of the episode (the reset's random initial motion included)
    command   "" at step 0, else F (advance), B (retract) or R (rotate)
    tip_x_px, tip_y_px   the tracker's reported tip after the command, in phantom image px (x = column,
              y = row); empty when status is not ok
    zone      optional: proximal | medial | distal (the tip's zone after the command), may be empty
    status    ok | lost (the tracker lost the tip) | safety_stop (refused by the safety limits) |
              robot_error (the robot refused or failed it); an episode's rows after a non-ok row carry no motion
    phase     start (step 0) | init (the reset's initial motion) | agent (an env step)
    time_s    seconds since the episode's RESET
`LOG.json` (the sidecar, same stem) holds what the rows' numbers mean (LogMeta): the format and version,
the scale of the logged pixels (`mm_per_px`), the tracker's deadband (px; the reported tip moves only
when it moved more than this), the camera's own resolution on the plate, the robot's command sizes, the
phantom and the robot's address.

Rows are appended and flushed one line at a time while the robot runs, so a crash loses at most the row
being written; the reader ignores an unterminated last line and rejects every other malformed row with
the file, line and field.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from gwtool.errors import GwtoolError, validation_message
from gwtool.fileio import atomic_write_text

FORMAT = "gwtool-robot-log"
VERSION = 1
COLUMNS = ("episode", "step", "command", "tip_x_px", "tip_y_px", "zone", "status", "phase", "time_s")
REQUIRED = ("episode", "step", "command", "tip_x_px", "tip_y_px")
COMMAND_ACTIONS = {"F": 0, "B": 1, "R": 2}
MAX_LOG_BYTES = 1 << 30  # a log above this is refused rather than read into memory


class LogMeta(BaseModel):
    """The sidecar LOG.json: units and provenance of a robot log."""

    model_config = ConfigDict(extra="forbid")

    format: Literal["gwtool-robot-log"] = FORMAT
    version: Literal[1] = VERSION
    mm_per_px: float = Field(gt=0, description="scale of tip_x_px/tip_y_px (the phantom image's mm per px)")
    deadband_px: float = Field(ge=0, description="tracker deadband: the reported tip moves only beyond this")
    camera_mm_per_px: float | None = Field(None, gt=0, description="the camera's own pixel size on the plate")
    advance_mm: float = Field(0.4, gt=0, description="size of one F/B command at the roller")
    rotate_deg: float = Field(33.0, gt=0, description="size of one R command at the roller")
    phantom: str = ""
    phantom_hash: str = ""
    robot: str = ""
    created: str = ""


class LogRow(BaseModel):
    """One CSV row, validated."""

    model_config = ConfigDict(extra="forbid")

    episode: int = Field(ge=1)
    step: int = Field(ge=0)
    command: Literal["", "F", "B", "R"]
    tip_x_px: float | None = None
    tip_y_px: float | None = None
    zone: Literal["", "proximal", "medial", "distal"] = ""
    status: Literal["ok", "lost", "safety_stop", "robot_error"] = "ok"
    phase: Literal["start", "init", "agent"] | None = None
    time_s: float | None = Field(None, ge=0)

    @model_validator(mode="after")
    def _consistent(self) -> "LogRow":
        if (self.step == 0) != (self.command == ""):
            raise ValueError("step 0 (the start position) has an empty command and every later step F, B or R")
        if self.status == "ok":
            for name in ("tip_x_px", "tip_y_px"):
                v = getattr(self, name)
                if v is None or not math.isfinite(v):
                    raise ValueError(f"{name} must be a finite number on an ok row")
        return self


@dataclass(frozen=True)
class LogEpisode:
    """One episode's motion: commands (T,) F/B/R, actions (T,) 0/1/2, tip_px (T+1, 2), zone (T+1,) or None.

    It ends at the last ok row: after a lost tip or a refused command the motion is unknown.
    """

    episode: int
    commands: np.ndarray
    actions: np.ndarray
    tip_px: np.ndarray
    zone: np.ndarray | None
    ended: str  # "ok" or the status of the row that cut the episode


@dataclass(frozen=True)
class RobotLog:
    """A whole log: the sidecar's meta and the validated rows."""

    meta: LogMeta
    rows: list[LogRow]
    path: Path

    def episodes(self) -> list[LogEpisode]:
        out, by_episode = [], {}
        for r in self.rows:
            by_episode.setdefault(r.episode, []).append(r)
        for ep, rows in by_episode.items():
            ok = []
            ended = "ok"
            for r in rows:
                if r.status != "ok":
                    ended = r.status
                    break
                ok.append(r)
            if not ok:
                continue
            cmds = np.array([r.command for r in ok[1:]], dtype="<U1")
            zones = [r.zone for r in ok]
            out.append(LogEpisode(
                episode=ep, commands=cmds, actions=np.array([COMMAND_ACTIONS[c] for c in cmds], dtype=np.int64),
                tip_px=np.array([[r.tip_x_px, r.tip_y_px] for r in ok], dtype=np.float64),
                zone=np.array(zones) if all(zones) else None, ended=ended))
        return out


def meta_path(path: str | Path) -> Path:
    """The sidecar of LOG.csv: LOG.json."""
    return Path(path).with_suffix(".json")


class RobotLogWriter:
    """Appends rows to LOG.csv (header written once) after writing the sidecar atomically.

    An existing log is continued when its sidecar matches `meta` (same units, phantom and robot) and its
    episodes are numbered on from the last one; otherwise GwtoolError, so two setups never mix in one file.
    """

    def __init__(self, path: str | Path, meta: LogMeta) -> None:
        self.path = Path(path)
        self.meta = meta
        self.episode = 0
        if self.path.exists():
            old = read_log(self.path)
            if _identity(old.meta) != _identity(meta):
                raise GwtoolError("an existing log with another setup (units, phantom or robot); choose a new file",
                                  self.path)
            self.episode = max((r.episode for r in old.rows), default=0)
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(meta_path(self.path), json.dumps(meta.model_dump(mode="json"), indent=2) + "\n")
        new = not self.path.exists() or self.path.stat().st_size == 0
        self._fh = open(self.path, "a", encoding="utf-8", newline="")
        if new:
            self._write(COLUMNS)
        self._t0 = time.monotonic()

    def _write(self, values) -> None:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(values)
        self._fh.write(buf.getvalue())  # one write per row: a crash cuts at most the last line
        self._fh.flush()

    def start_episode(self) -> int:
        """Number the next episode (its step 0 row follows)."""
        self.episode += 1
        self._t0 = time.monotonic()
        return self.episode

    def row(self, step: int, command: str, tip_px, status: str = "ok", phase: str = "agent", zone: str = "") -> None:
        tip = np.asarray(tip_px, dtype=np.float64).reshape(2) if tip_px is not None else np.full(2, np.nan)
        fmt = (lambda v: "" if not math.isfinite(v) else f"{v:.3f}")
        self._write([self.episode, step, command, fmt(tip[0]), fmt(tip[1]), zone or "", status, phase,
                     f"{time.monotonic() - self._t0:.4f}"])

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()


def _identity(m: LogMeta) -> tuple:
    return (m.mm_per_px, m.deadband_px, m.advance_mm, m.rotate_deg, m.phantom, m.phantom_hash, m.robot)


def read_log(path: str | Path) -> RobotLog:
    """Read and validate LOG.csv and its LOG.json; GwtoolError naming the file, line and field for bad input."""
    path = Path(path)
    side = meta_path(path)
    meta = _read_meta(side)
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise GwtoolError("robot log not found", path) from None
    if size > MAX_LOG_BYTES:
        raise GwtoolError(f"robot log is {size} bytes, over the {MAX_LOG_BYTES} byte limit", path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise GwtoolError(f"unreadable robot log ({type(exc).__name__})", path) from None
    lines = text.split("\n")
    if lines and lines[-1] != "":
        lines = lines[:-1]  # an unterminated last line: a row cut by a crash, not data
    reader = csv.reader(lines)
    try:
        header = next(reader)
    except StopIteration:
        raise GwtoolError("empty robot log (no header)", path) from None
    missing = [c for c in REQUIRED if c not in header]
    unknown = [c for c in header if c not in COLUMNS]
    if missing or unknown:
        raise GwtoolError(f"robot log header: missing {missing or 'none'}, unknown {unknown or 'none'} "
                          f"(columns: {', '.join(COLUMNS)})", path)
    rows: list[LogRow] = []
    last: dict[int, int] = {}
    prev_episode = 0
    for values in reader:
        line = reader.line_num
        if not values:
            continue
        if len(values) != len(header):
            raise GwtoolError(f"line {line}: {len(values)} fields, the header has {len(header)}", path)
        data = {k: (v if v != "" else None) for k, v in zip(header, values)}
        for key in ("command", "zone"):
            if key in data and data[key] is None:
                data[key] = ""
        try:
            row = LogRow.model_validate(data)
        except ValidationError as exc:
            raise GwtoolError(f"line {line}: {validation_message(exc)}", path) from None
        if row.episode < prev_episode:
            raise GwtoolError(f"line {line}: episode {row.episode} after episode {prev_episode} (episodes must not decrease)", path)
        expected = last.get(row.episode, -1) + 1
        if row.step != expected:
            raise GwtoolError(f"line {line}: episode {row.episode} step {row.step}, expected step {expected} "
                              "(steps count 0, 1, 2, ... within an episode)", path)
        last[row.episode] = row.step
        prev_episode = row.episode
        rows.append(row)
    return RobotLog(meta, rows, path)


def _read_meta(path: Path) -> LogMeta:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise GwtoolError("robot log sidecar (mm per px, deadband) not found", path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise GwtoolError(f"unreadable robot log sidecar ({type(exc).__name__})", path) from None
    if len(text) > 1 << 20:
        raise GwtoolError("robot log sidecar is over 1 MiB", path)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise GwtoolError(f"malformed JSON at line {exc.lineno}", path) from None
    try:
        return LogMeta.model_validate(data)
    except ValidationError as exc:
        raise GwtoolError(validation_message(exc), path) from None
