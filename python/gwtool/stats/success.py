"""Moving-window success rate (paper Figure 4, Table 2 "95 %"/"99 %" columns).

Definition used throughout gwtool: the success rate at episode i is the fraction of successes in
the trailing window of the last W episodes up to and including i (W = 100 by default). It is only
defined once the window is full, so the first defined value is at episode W; the "episode at which
the success rate first reaches 95 %" is the first i >= W with rate >= 0.95, reported as a 1-based
ordinal of the run (the paper's "201st"). A sequence shorter than W uses a window of its whole
length, so the rate is defined only at its last episode. For one target the window runs over
that target's own episodes (its last W episodes), and the reported episode is the run ordinal.
"""

from __future__ import annotations

import numpy as np

from gwtool.errors import GwtoolError

DEFAULT_WINDOW = 100


def check_window(window: int) -> None:
    """A success-rate or moving-average window is a whole number of episodes >= 1."""
    if window < 1:
        raise GwtoolError(f"success-rate window must be >= 1 episode, got {window}")


def moving_success_rate(success: np.ndarray, window: int = DEFAULT_WINDOW,
                        mask: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Trailing-window success rate at every run episode (NaN until the window is full), and the
    window actually used (min(window, number of selected episodes)). `mask` selects one target."""
    check_window(window)
    success = np.asarray(success, dtype=bool)
    n = len(success)
    mask = np.ones(n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    picked = success[mask].astype(np.int64)
    k = len(picked)
    rate = np.full(n, np.nan)
    if k == 0:
        return rate, 0
    w = min(window, k)
    csum = np.concatenate([[0], np.cumsum(picked)])
    rate_k = np.full(k + 1, np.nan)  # rate after the k-th selected episode
    rate_k[w:] = (csum[w:] - csum[:-w]) / w
    seen = np.cumsum(mask)  # selected episodes up to and including each run episode
    rate[:] = rate_k[seen]
    return rate, w


def first_reaching(rate: np.ndarray, threshold: float) -> int | None:
    """1-based ordinal of the first episode whose rate is >= threshold, or None if never."""
    rate = np.asarray(rate, dtype=float)
    hit = np.flatnonzero(np.nan_to_num(rate, nan=-1.0) >= threshold - 1e-12)
    return int(hit[0]) + 1 if len(hit) else None


def seed_mean_rate(successes: list[np.ndarray], masks: list[np.ndarray] | None = None,
                   window: int = DEFAULT_WINDOW) -> tuple[np.ndarray, int]:
    """Episode-wise mean over seeds of the moving success rate (runs truncated to the shortest;
    one shared window: min(window, fewest selected episodes of any seed)); NaN until every seed's
    window is full."""
    n = min(len(s) for s in successes)
    if masks is None:
        masks = [np.ones(n, bool)] * len(successes)
    masks = [np.asarray(m, bool)[:n] for m in masks]
    w = min([window] + [int(m.sum()) for m in masks])
    if w == 0:
        return np.full(n, np.nan), 0
    rates = np.vstack([moving_success_rate(np.asarray(s, bool)[:n], w, m)[0] for s, m in zip(successes, masks)])
    return rates.mean(axis=0), w
