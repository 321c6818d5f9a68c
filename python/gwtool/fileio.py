"""Atomic file writing (temp file in the same folder + rename) so nothing is ever half-written."""

from __future__ import annotations

import contextlib
import glob
import os
import tempfile
from pathlib import Path
from typing import IO, Iterator

from gwtool.errors import GwtoolError


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", clean_stale: bool = False, **kwargs) -> Iterator[IO]:
    """Open a temporary file beside `path`; on success it replaces `path` in one rename, on error it vanishes.

    `clean_stale` first removes temp files of `path` that a killed process left (for large files written
    again and again, such as training checkpoints)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if clean_stale:
        remove_stale_temps(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the mode open() would
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def remove_stale_temps(path: str | os.PathLike) -> list[Path]:
    """Delete the temp files atomic_open makes for `path` (.NAME.XXXXXXXX.tmp) that are still there: a
    process killed during a write leaves its temp file behind. Returns what was removed."""
    path = Path(path)
    removed = []
    for tmp in path.parent.glob(f".{glob.escape(path.name)}.*.tmp"):
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
            removed.append(tmp)
    return removed


def check_output_folder(folder: str | os.PathLike) -> None:
    """Refuse an output folder path that is an existing file (before any work is done)."""
    if Path(folder).exists() and not Path(folder).is_dir():
        raise GwtoolError("output path exists and is not a folder", folder)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write bytes to `path` atomically."""
    with atomic_open(path, "wb") as fh:
        fh.write(data)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write text to `path` atomically."""
    with atomic_open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
