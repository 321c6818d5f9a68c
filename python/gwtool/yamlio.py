"""The one YAML reader for files people edit or exchange (phantom.yaml, run configs, device presets).

YAML's aliases let a 1 kB file expand to gigabytes ("billion laughs") and deep nesting crashes the C
composer, so before anything is built the event stream is checked: no anchors or aliases, at most
`max_depth` nested collections, at most `max_bytes` of text. Errors are GwtoolErrors naming the
file and the line; `validation_error` turns a pydantic error into the same one-line form, with the
line of the offending field.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from gwtool.errors import GwtoolError, validation_message

_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml: phantom.yaml holds ~10^4 numbers

MAX_BYTES = 16 * 1024 * 1024  # a bundled phantom.yaml is ~80 kB
MAX_DEPTH = 32  # phantom.yaml nests 6 deep


def read_yaml(path: str | Path, *, max_bytes: int = MAX_BYTES, max_depth: int = MAX_DEPTH) -> Any:
    """Read and parse a user's YAML file (bounded, no aliases); GwtoolError naming the file otherwise."""
    return parse_yaml(read_text(path, max_bytes=max_bytes), path, max_depth=max_depth)


def read_text(path: str | Path, *, max_bytes: int = MAX_BYTES) -> str:
    """The UTF-8 text of a user's file of at most `max_bytes`."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            raw = fh.read(max_bytes + 1)
    except FileNotFoundError:
        raise GwtoolError("file not found", path) from None
    except OSError as exc:
        raise GwtoolError(f"cannot read the file ({exc.strerror or exc})", path) from None
    if len(raw) > max_bytes:
        raise GwtoolError(f"file is larger than {max_bytes // (1024 * 1024)} MiB; not a gwtool YAML file", path)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise GwtoolError(f"not UTF-8 text (byte {exc.start})", path) from None


def parse_yaml(text: str | bytes, path: object = None, *, max_depth: int = MAX_DEPTH) -> Any:
    """Parse YAML text from `path` after checking its events: no anchors/aliases, nesting <= max_depth."""
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise GwtoolError(f"not UTF-8 text (byte {exc.start})", path) from None
    try:
        depth = 0
        for ev in yaml.parse(text, Loader=_Loader):
            if isinstance(ev, yaml.AliasEvent) or getattr(ev, "anchor", None) is not None:
                raise GwtoolError(f"line {ev.start_mark.line + 1}: YAML anchors and aliases (&, *) are not "
                                  "allowed in gwtool files; write the values out", path)
            if isinstance(ev, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                depth += 1
                if depth > max_depth:
                    raise GwtoolError(f"line {ev.start_mark.line + 1}: nested more than {max_depth} levels deep", path)
            elif isinstance(ev, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                depth -= 1
        return yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        where = f"line {mark.line + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise GwtoolError(f"{where}not valid YAML ({problem})", path) from None


def read_mapping(path: str | Path, what: str = "file", **bounds: int) -> dict[str, Any]:
    """A YAML file that must hold a mapping (an empty file is {})."""
    data = read_yaml(path, **bounds)
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise GwtoolError(f"{what} must be a mapping of field: value, not a {type(data).__name__}", path)
    return data


def validate(model: type[BaseModel], data: Any, path: object = None, text: str | None = None) -> Any:
    """`model.model_validate(data)`; a ValidationError becomes one GwtoolError line (see `validation_error`)."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise validation_error(exc, path, text) from None


def validation_error(exc: ValidationError, path: object = None, text: str | None = None) -> GwtoolError:
    """'<file>: line N: invalid field a.b.0: <message> (k errors)' for the first error (the line when `text`
    is given)."""
    line = line_of(text, list(exc.errors()[0]["loc"])) if text is not None else None
    where = f"line {line}: " if line is not None else ""
    return GwtoolError(where + validation_message(exc), path)


def line_of(text: str, loc: list) -> int | None:
    """1-based line of the deepest node of `loc` (mapping keys and list indices) found in the YAML text."""
    try:
        node = yaml.compose(text, Loader=_Loader)
    except yaml.YAMLError:
        return None
    if node is None:
        return None
    line = node.start_mark.line + 1
    for key in loc:
        child = None
        if isinstance(node, yaml.MappingNode):
            child = next((v for k, v in node.value if isinstance(k, yaml.ScalarNode) and k.value == str(key)), None)
        elif isinstance(node, yaml.SequenceNode) and isinstance(key, int) and 0 <= key < len(node.value):
            child = node.value[key]
        if child is None:
            break
        node, line = child, child.start_mark.line + 1
    return line
