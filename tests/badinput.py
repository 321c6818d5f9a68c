"""The bad-input table runner shared by tests/test_bad_inputs*.py.

A table is a list of `Bad` rows: the command line, the files it needs (written by `setup` into the
test's folder, which is also the working directory) and the message expected on the one error line.
`check_bad_input` runs the CLI in-process and asserts what the brief promises for bad input: exit
code 2, exactly one `error:` line naming the file and field (the row's message), no traceback, and
nothing written or changed under the folder. `{tmp}` in argv or message is replaced by the folder.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence


@dataclass(frozen=True)
class Bad:
    id: str
    argv: Sequence[str]
    message: str  # a substring of the error line: the file and the field or option it names, and the problem
    setup: Callable[[Path], None] | None = None

    def __str__(self) -> str:  # pytest ids
        return self.id


def snapshot(folder: Path) -> dict[str, str]:
    """Every path under `folder` with a digest of its content ("dir" for folders)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = p.relative_to(folder).as_posix()
        out[rel] = "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def check_bad_input(case: Bad, folder: Path, monkeypatch) -> str:
    """Run `gwtool *case.argv` in `folder`; assert exit 2, one error line with the message, no traceback,
    no file written or changed. Returns the error line."""
    from typer.testing import CliRunner

    from gwtool.cli.main import app

    monkeypatch.chdir(folder)
    monkeypatch.setenv("COLUMNS", "250")  # one error line stays one line
    if case.setup is not None:
        case.setup(folder)
    before = snapshot(folder)
    argv = [a.replace("{tmp}", str(folder)) for a in case.argv]
    res = CliRunner().invoke(app, argv)
    output = res.output
    assert "Traceback" not in output, output
    assert res.exit_code == 2, f"exit {res.exit_code} ({res.exception!r}):\n{output}"
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1, res.stderr
    message = case.message.replace("{tmp}", str(folder))
    assert message in errors[0], f"expected {message!r} in {errors[0]!r}"
    after = snapshot(folder)
    assert after == before, f"written or changed: {sorted(set(after.items()) ^ set(before.items()))}"
    return errors[0]
