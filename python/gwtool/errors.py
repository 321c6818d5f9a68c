"""User-facing errors: one line naming the file and the problem, exit code 2, no traceback."""

from __future__ import annotations


class GwtoolError(Exception):
    """An error caused by the user's input (a file, an option); the CLI prints it on one line and exits 2."""

    exit_code = 2

    def __init__(self, message: str, path: object | None = None) -> None:
        self.path = path
        super().__init__(f"{path}: {message}" if path is not None else message)


def validation_message(exc) -> str:
    """A pydantic ValidationError as one line: "field a.b: message" per error, joined by "; "."""
    parts = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"])
        msg = err["msg"].removeprefix("Value error, ")
        parts.append(f"field {loc}: {msg}" if loc else msg)
    return "; ".join(parts)
