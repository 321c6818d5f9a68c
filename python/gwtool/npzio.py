"""Reading .npz archives people exchange (demonstrations, run trajectories) without trusting them.

An .npz is a zip of .npy members whose headers declare dtype and shape; np.load allocates what the
header declares, so a kilobyte of deflated zeros can ask for 95 GB. `read_npz` reads every member's
header first and refuses object arrays (pickles never load) and more than `max_bytes` in all.
"""

from __future__ import annotations

import math
import zipfile
from pathlib import Path

import numpy as np

from gwtool.errors import GwtoolError

MAX_ARRAY_BYTES = 256 * 1024 * 1024  # a 500-step demonstration's frames are 3.5 MB


def npz_headers(path: str | Path) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """{member name without .npy: (shape, dtype)} from the .npy headers only (nothing decompressed past them)."""
    out = {}
    with zipfile.ZipFile(path) as zf:
        for info in zf.infolist():
            if not info.filename.endswith(".npy"):
                continue
            with zf.open(info) as fh:
                version = np.lib.format.read_magic(fh)
                read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
                shape, _, dtype = read(fh)
            out[info.filename[:-4]] = (tuple(int(n) for n in shape), np.dtype(dtype))
    return out


def read_npz(path: str | Path, what: str = "file", max_bytes: int = MAX_ARRAY_BYTES) -> dict[str, np.ndarray]:
    """All arrays of an .npz whose headers pass the bounds; GwtoolError naming the file (and the array) otherwise."""
    path = Path(path)
    try:
        total = 0
        for name, (shape, dtype) in npz_headers(path).items():
            if dtype.hasobject:
                raise GwtoolError(f"array {name!r} holds Python objects; a {what} holds plain arrays only", path)
            size = dtype.itemsize * math.prod(shape)
            total += size
            if total > max_bytes:
                raise GwtoolError(f"array {name!r} declares shape {shape} of {dtype} ({size / 2**30:.3g} GiB); "
                                  f"a {what} may hold {max_bytes // 2**20} MiB in all", path)
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except GwtoolError:
        raise
    except FileNotFoundError:
        raise GwtoolError(f"no such {what}", path) from None
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError, TypeError) as exc:
        raise GwtoolError(f"truncated or corrupt {what} ({exc.__class__.__name__})", path) from None
