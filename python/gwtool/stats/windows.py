"""Episode windows of Table 2 (first 100, last 100, last 500 episodes, or all) as slices of a run."""

from __future__ import annotations

from gwtool.errors import GwtoolError

# name -> (from the start?, size); None size = the whole run.
WINDOWS: dict[str, tuple[bool, int | None]] = {
    "first100": (True, 100),
    "last100": (False, 100),
    "last500": (False, 500),
    "all": (True, None),
}


def window_slice(n_episodes: int, window: str, *, strict: bool = False, what: object = None) -> slice:
    """Slice of episode ordinals for `window`; a run shorter than the window gives the whole run
    (the caller reports the count) unless `strict`, where it is an error naming `what`."""
    if window not in WINDOWS:
        raise GwtoolError(f"unknown window {window!r}; choose one of {', '.join(WINDOWS)}")
    from_start, size = WINDOWS[window]
    if size is None:
        return slice(0, n_episodes)
    if n_episodes < size:
        if strict:
            raise GwtoolError(f"window {window} needs {size} episodes but the run has {n_episodes}", what)
        return slice(0, n_episodes)
    return slice(0, size) if from_start else slice(n_episodes - size, n_episodes)
