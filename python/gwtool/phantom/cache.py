"""Phantoms loaded once per process: environments and statistics share one Phantom per folder version.

Loading builds the centreline graph and takes seconds; vector envs, tests and `stats` over many
runs open the same phantom many times. A folder is keyed by its path and its files' times and
sizes, so an edited phantom is loaded afresh.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from gwtool.phantom.bundled import resolve
from gwtool.phantom.phantom import Phantom

_LOADED: dict[tuple, Phantom] = {}


def load_cached(phantom: Any) -> Phantom:
    """A Phantom from a bundled name or a folder (loaded once per folder version), or a loaded one as is."""
    if hasattr(phantom, "mask") and hasattr(phantom, "targets"):
        return phantom
    name = str(phantom) if isinstance(phantom, Path) else phantom
    folder = resolve(name)
    try:
        stamp = tuple((f.name, f.stat().st_mtime_ns, f.stat().st_size) for f in sorted(Path(folder).iterdir())
                      if f.is_file())
    except OSError:  # not a readable folder: Phantom.load reports why
        return Phantom.load(name)
    key = (str(Path(folder).resolve()), stamp)
    if key not in _LOADED:
        _LOADED[key] = Phantom.load(name)
    return _LOADED[key]
