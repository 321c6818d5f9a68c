"""Run configs a user edits: YAML parsed safely, errors on one line naming the file and the field.

`parse_yaml` is the one call of the YAML parser for run configs and run folders' config.yaml, and
`validation_message` turns a pydantic error into the "invalid field a.b: problem" text of a GwtoolError
(the phrasing of gwtool.yamlio, which phantom.yaml and demonstration files go through).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from gwtool.errors import GwtoolError

# yaml.safe_load's loader, with the C parser where PyYAML has it (phantom.yaml holds ~10^4 numbers: ~5x faster)
_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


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


def validation_message(exc: ValidationError) -> str:
    """The first pydantic error on one line, "invalid field a.b: problem (3 errors)" (a check of the whole
    model, with no field, gives its problem alone)."""
    err = exc.errors()[0]
    loc = ".".join(str(p) for p in err["loc"])
    msg = err["msg"].removeprefix("Value error, ").removeprefix("Assertion failed, ")
    more = f" ({exc.error_count()} errors)" if exc.error_count() > 1 else ""
    return (f"invalid field {loc}: {msg}" if loc else msg) + more
