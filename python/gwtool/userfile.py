"""Files a user edits (run configs, phantom.yaml): parsed safely, errors on one line naming file and field.

`parse_yaml` is the one place gwtool parses YAML; `validation_message` the one place a pydantic
error becomes the "field 'a.b': problem" text of a GwtoolError.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from gwtool.errors import GwtoolError

# yaml.safe_load's loader, with the C parser where PyYAML has it (phantom.yaml holds ~10^4 numbers: ~5x faster)
_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_SHOWN_ERRORS = 3  # a file with many bad fields: name the first few, count the rest


def parse_yaml(text: str) -> Any:
    """YAML text -> plain Python data (safe: no Python objects are constructed)."""
    return yaml.load(text, Loader=_SAFE_LOADER)


def parse_yaml_mapping(text: str, path: object, what: str = "file") -> dict[str, Any]:
    """YAML text that must be a mapping (an empty file is an empty mapping); errors name `path`."""
    try:
        data = parse_yaml(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None)
        raise GwtoolError(f"malformed YAML{where}" + (f": {problem}" if problem else ""), path) from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise GwtoolError(f"{what} is not a mapping of field: value", path)
    return data


def read_yaml_mapping(path: str | Path, what: str = "file") -> dict[str, Any]:
    """Read a YAML mapping from `path`; a missing, unreadable or malformed file raises GwtoolError naming it."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise GwtoolError(f"{what} not found", path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise GwtoolError(f"unreadable {what} ({type(exc).__name__})", path) from None
    return parse_yaml_mapping(text, path, what)


def validation_message(exc: ValidationError, within: str | None = None) -> str:
    """A pydantic error on one line: "field 'a.b': problem; field 'c': problem (and 2 more)"; field names
    are prefixed with `within` ("agent" -> 'agent.hidden') when the validated data was part of a larger file."""
    errors = exc.errors()
    parts = []
    for err in errors[:_SHOWN_ERRORS]:
        loc = ".".join(str(p) for p in ((within,) if within else ()) + tuple(err["loc"]))
        msg = err["msg"].removeprefix("Value error, ").removeprefix("Assertion failed, ")
        parts.append(f"field '{loc}': {msg}" if loc else msg)
    more = f" (and {len(errors) - _SHOWN_ERRORS} more)" if len(errors) > _SHOWN_ERRORS else ""
    return "; ".join(parts) + more
