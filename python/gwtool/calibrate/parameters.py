"""The calibration file: which set-up fields are free (dotted paths, bounds), the rest fixed by a base set-up.

```yaml
setup: bench_jl35                 # the base set-up (preset name or YAML file beside this one): every fixed value
phantom: lad2d                    # the phantom the robot ran on (default: the robot log's, else lad2d)
parameters:                       # free fields: dotted paths into the set-up, bounds inside the field's own range
  catheter.mu_k: {low: 0.02, high: 0.3}
  drive.rollers.normal_force_n: {low: 0.5, high: 5.0, log: true, start: 2.0}
script: {episodes: 20, steps: 200, seed: 0}   # commands drawn for a motion-statistics target
loss: {waits_weight: 1.0, steps_weight: 0.0, end_radius_px: 6.0}
search: {trials: 60, seed: 0, sigma0: 0.25, popsize: null}
```
Paths and bounds are checked against the set-up model itself (pydantic field constraints such as
`ge=0, le=2`), so a bound outside the physical range is refused with the file and the field; a
candidate that breaks a cross-field rule of the model (mu_k > mu_s) is not evaluated.
"""

from __future__ import annotations

import math
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from gwtool.errors import GwtoolError, validation_message
from gwtool.rodsim.setup import Setup, load_setup, named_file
from gwtool.yamlio import read_mapping, read_text, validate

MAX_PARAMETERS = 32


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class FreeSpec(_Strict):
    """One free field: bounds, log scale, the search's starting value (default: the base set-up's)."""

    low: float = Field(allow_inf_nan=False)
    high: float = Field(allow_inf_nan=False)
    log: bool = False
    start: float | None = Field(None, allow_inf_nan=False)

    @model_validator(mode="after")
    def _check(self) -> "FreeSpec":
        if not self.low < self.high:
            raise ValueError(f"low ({self.low}) must be below high ({self.high})")
        if self.log and self.low <= 0:
            raise ValueError(f"a log-scale parameter needs low > 0, got {self.low}")
        if self.start is not None and not self.low <= self.start <= self.high:
            raise ValueError(f"start ({self.start}) must lie within [{self.low}, {self.high}]")
        return self


class ScriptSpec(_Strict):
    """The command script drawn for a motion-statistics target (a robot log replays its own)."""

    episodes: int = Field(20, ge=1, le=10_000)
    steps: int = Field(200, ge=1, le=10_000)
    seed: int = Field(0, ge=0)


class LossSpec(_Strict):
    waits_weight: float = Field(1.0, ge=0.0, le=100.0, allow_inf_nan=False)
    steps_weight: float = Field(0.0, ge=0.0, le=100.0, allow_inf_nan=False)
    end_radius_px: float = Field(6.0, gt=0.0, le=1000.0, allow_inf_nan=False)


class SearchSpec(_Strict):
    trials: int = Field(60, ge=1, le=100_000)
    seed: int = Field(0, ge=0)
    sigma0: float = Field(0.25, gt=0.0, le=1.0, description="initial step, as a fraction of each range")
    popsize: int | None = Field(None, ge=2, le=1000)


class CalibrationFile(_Strict):
    format: typing.Literal["gwtool-calibration"] = "gwtool-calibration"
    version: typing.Literal[1] = 1
    setup: str | None = None
    phantom: str | None = None
    parameters: dict[str, FreeSpec] = Field(min_length=1, max_length=MAX_PARAMETERS)
    script: ScriptSpec = ScriptSpec()
    loss: LossSpec = LossSpec()
    search: SearchSpec = SearchSpec()


@dataclass(frozen=True)
class Parameter:
    """A checked free field: its dotted path, bounds, scale and start."""

    path: str
    low: float
    high: float
    log: bool
    start: float

    def to_unit(self, v: float) -> float:
        """Position in [0, 1] of a value (log scale: of its logarithm)."""
        if self.log:
            return (math.log(v) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        return (v - self.low) / (self.high - self.low)


class InvalidCandidate(ValueError):
    """Values the set-up model refuses (a cross-field rule such as mu_k <= mu_s)."""


@dataclass(frozen=True)
class Calibration:
    """The calibration file resolved: the base set-up, the free parameters and the settings."""

    base: Setup
    parameters: tuple[Parameter, ...]
    spec: CalibrationFile
    path: Path | None

    @property
    def start(self) -> dict[str, float]:
        return {p.path: p.start for p in self.parameters}

    def candidate(self, values: Mapping[str, float]) -> Setup:
        """The base set-up with the free fields set to `values` (validated by the model)."""
        return apply_values(self.base, values)


def load_base_setup(name: str | None, folder: Path | None) -> Setup:
    """The base set-up of a calibration file: a bundled preset, or a YAML file (relative to the file's folder)."""
    path = named_file(name, folder)
    return load_setup(name if path is None else path)


def read_calibration(path: str | Path) -> Calibration:
    """Read and check a calibration file and its base set-up."""
    path = Path(path)
    data = read_mapping(path, what="calibration file")
    spec = validate(CalibrationFile, data, path, read_text(path))
    try:
        base = load_base_setup(spec.setup, path.parent)
    except GwtoolError as exc:
        raise GwtoolError(f"invalid field setup: {exc}", path) from None
    return resolve(spec, base, path)


def resolve(spec: CalibrationFile, base: Setup, path: Path | None = None) -> Calibration:
    """Check every free path and bound against the base set-up's model; GwtoolError naming the field."""
    params = []
    for name, free in spec.parameters.items():
        where = f"invalid field parameters.{name}"
        try:
            current, constraints = field_at(base, name)
            check_bounds(free, constraints)
        except ValueError as exc:
            raise GwtoolError(f"{where}: {exc}", path) from None
        start = free.start if free.start is not None else current
        if start is None:
            raise GwtoolError(f"{where}: the base set-up leaves it unset (null); give start", path)
        if not free.low <= start <= free.high:
            raise GwtoolError(f"{where}: the base set-up's value {start:g} lies outside [{free.low:g}, {free.high:g}]; "
                              "give start", path)
        params.append(Parameter(name, free.low, free.high, free.log, float(start)))
    cal = Calibration(base, tuple(params), spec, path)
    try:
        cal.candidate(cal.start)
    except InvalidCandidate as exc:
        raise GwtoolError(f"invalid field parameters: the starting values are not a valid set-up ({exc})", path) from None
    return cal


def field_at(root: BaseModel, path: str) -> tuple[float | None, dict[str, float]]:
    """The current value at a dotted path (list items by index) and the field's bounds {ge, gt, le, lt}.

    ValueError when the path names no numeric field of the model."""
    obj: Any = root
    info = None
    parts = path.split(".")
    for i, part in enumerate(parts):
        here = ".".join(parts[:i]) or "the set-up"
        if isinstance(obj, BaseModel):
            fields = type(obj).model_fields
            if part not in fields:
                raise ValueError(f"{here} has no field {part!r} (fields: {', '.join(fields)})")
            info = fields[part]
            obj = getattr(obj, part)
        elif isinstance(obj, (list, tuple)) and part.isdigit():
            if int(part) >= len(obj):
                raise ValueError(f"{here} has {len(obj)} item(s), no item {part}")
            obj, info = obj[int(part)], None
        elif obj is None:
            raise ValueError(f"{here} is not set (null) in the base set-up; set it there first")
        else:
            raise ValueError(f"{here} is a value, not a group of fields")
    if info is None or not _is_float(info.annotation):
        raise ValueError("not a number field of the set-up")
    return (None if obj is None else float(obj)), _constraints(info)


def _is_float(annotation: Any) -> bool:
    if annotation in (float, int):
        return True
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        return any(_is_float(a) for a in typing.get_args(annotation) if a is not type(None))
    return False


def _constraints(info: Any) -> dict[str, float]:
    out = {}
    for m in info.metadata:
        for key in ("ge", "gt", "le", "lt"):
            v = getattr(m, key, None)
            if v is not None:
                out[key] = float(v)
    return out


def check_bounds(free: FreeSpec, c: Mapping[str, float]) -> None:
    """The bounds lie inside the field's own range (ValueError saying which side and the range)."""
    rng = " and ".join(f"{'>=' if k == 'ge' else '>' if k == 'gt' else '<=' if k == 'le' else '<'} {v:g}"
                       for k, v in c.items()) or "any"
    if ("ge" in c and free.low < c["ge"]) or ("gt" in c and free.low <= c["gt"]):
        raise ValueError(f"low {free.low:g} is outside the physical range of the field ({rng})")
    if ("le" in c and free.high > c["le"]) or ("lt" in c and free.high >= c["lt"]):
        raise ValueError(f"high {free.high:g} is outside the physical range of the field ({rng})")


def apply_values(base: Setup, values: Mapping[str, float]) -> Setup:
    """A validated copy of `base` with dotted fields set (Setup.replace); InvalidCandidate if the model refuses it."""
    try:
        return base.replace(**{path: float(v) for path, v in values.items()})
    except ValidationError as exc:
        raise InvalidCandidate(validation_message(exc)) from None
