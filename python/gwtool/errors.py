"""User-facing errors: one line naming the file and the problem, exit code 2, no traceback."""

from __future__ import annotations


class GwtoolError(Exception):
    """An error caused by the user's input (a file, an option); the CLI prints it on one line and exits 2."""

    exit_code = 2

    def __init__(self, message: str, path: object | None = None) -> None:
        self.path = path
        super().__init__(f"{path}: {message}" if path is not None else message)
