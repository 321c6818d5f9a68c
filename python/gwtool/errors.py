"""User-facing errors: one line naming the file and the problem, exit code 2, no traceback."""

from __future__ import annotations


class GwtoolError(Exception):
    """An error caused by the user's input (a file, an option); the CLI prints it on one line and exits 2."""

    exit_code = 2

    def __init__(self, message: str, path: object | None = None) -> None:
        self.path = path
        super().__init__(f"{path}: {message}" if path is not None else message)


def validation_message(exc) -> str:
    """A pydantic ValidationError on one line, "invalid field a.b: problem (3 errors)": the first error named
    (a check of the whole model, with no field, gives its problem alone). The one formatting of pydantic
    errors in gwtool (gwtool.yamlio adds the field's line)."""
    err = exc.errors()[0]
    loc = ".".join(str(p) for p in err["loc"])
    msg = err["msg"].removeprefix("Value error, ").removeprefix("Assertion failed, ")
    more = f" ({exc.error_count()} errors)" if exc.error_count() > 1 else ""
    return (f"invalid field {loc}: {msg}" if loc else msg) + more
