"""Paired Wilcoxon signed-rank test between two runs (the paper's "paired Wilcoxon test", p < 0.001).

Pairing: episode-aligned. Both runs must have the same number of episodes; the window (e.g. the
last 500) is cut from each, and the i-th episode of run A's window is paired with the i-th episode
of run B's window (episode k of A against episode k of B, whatever their targets), failed episodes
included. Several seeds per side pair seed k of A with seed k of B (in the order given) and pool
the pairs. Differences are d = A - B.

Zero differences and ties follow scipy.stats.wilcoxon: `zero_method="wilcox"` (default, as R's
wilcox.test and SPSS) drops zero differences before ranking, "pratt" ranks them and then drops
their ranks, "zsplit" splits their ranks between the two signs; tied |d| get average ranks. With
method "auto", scipy uses the exact null distribution for n <= 50 without ties or zeros, an
exhaustive permutation for n <= 13 with them, and the tie-corrected normal approximation otherwise.

Reported: n (pairs), n_nonzero, the statistic (two-sided: min(R+, R-)), R+ and R-, the p-value,
the median of the paired differences, and the matched-pairs rank-biserial correlation
r = (R+ - R-) / (R+ + R-) (Kerby 2014) over the ranks scipy uses (for zsplit the zero ranks count
half to each sign), in [-1, 1], positive when A tends to be larger than B; and mean +- sd (ddof=1)
of each side, as the paper quotes them ("80.1 +- 41.3 vs. 67.7 +- 28.3, p < 0.0001").
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.stats import rankdata, wilcoxon

from gwtool.errors import GwtoolError
from gwtool.runs import Run
from gwtool.stats.windows import window_slice

METRICS = {"steps": "steps", "time": "operating_time_s", "reward": "total_reward"}
ZERO_METHODS = ("wilcox", "pratt", "zsplit")
SIGNIFICANCE = 0.001
MIN_PAIRS = 6  # with fewer non-zero pairs even the exact two-sided p cannot reach 0.05


@dataclass
class WilcoxonResult:
    """Outcome of one paired comparison; `to_json()` holds the keys the CLI prints."""

    n: int
    n_nonzero: int
    statistic: float
    r_plus: float
    r_minus: float
    p_value: float
    median_difference: float
    effect_size: float
    significant: bool
    zero_method: str
    method: str
    mean_a: float
    sd_a: float
    mean_b: float
    sd_b: float

    def to_json(self) -> dict:
        return asdict(self)


def rank_biserial(diff: np.ndarray, zero_method: str = "wilcox") -> tuple[float, float, float]:
    """R+, R- and the matched-pairs rank-biserial correlation (R+ - R-) / (R+ + R-) of differences."""
    diff = np.asarray(diff, dtype=float)
    if zero_method == "wilcox":
        diff = diff[diff != 0]
    ranks = rankdata(np.abs(diff))
    r_plus = float(ranks[diff > 0].sum())
    r_minus = float(ranks[diff < 0].sum())
    if zero_method == "zsplit":
        half = float(ranks[diff == 0].sum()) / 2
        r_plus, r_minus = r_plus + half, r_minus + half
    total = r_plus + r_minus
    return r_plus, r_minus, (r_plus - r_minus) / total if total > 0 else 0.0


def paired_wilcoxon(a: np.ndarray, b: np.ndarray, *, zero_method: str = "wilcox", method: str = "auto",
                    min_pairs: int = MIN_PAIRS, alpha: float = SIGNIFICANCE) -> WilcoxonResult:
    """Two-sided paired Wilcoxon signed-rank test of a against b (d = a - b) via scipy.stats.wilcoxon."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape or a.ndim != 1:
        raise GwtoolError(f"paired samples differ in length: {a.shape} vs {b.shape}")
    if zero_method not in ZERO_METHODS:
        raise GwtoolError(f"unknown zero method {zero_method!r}; choose one of {', '.join(ZERO_METHODS)}")
    diff = a - b
    n_nonzero = int(np.count_nonzero(diff))
    if n_nonzero < min_pairs:
        raise GwtoolError(f"too few pairs for a Wilcoxon test: {n_nonzero} non-zero differences out of "
                          f"{len(diff)} pairs (need at least {min_pairs})")
    res = wilcoxon(a, b, zero_method=zero_method, method=method, alternative="two-sided")
    r_plus, r_minus, r = rank_biserial(diff, zero_method)
    p = float(res.pvalue)
    return WilcoxonResult(
        n=len(diff), n_nonzero=n_nonzero, statistic=float(res.statistic), r_plus=r_plus, r_minus=r_minus,
        p_value=p, median_difference=float(np.median(diff)), effect_size=r,
        significant=bool(p < alpha), zero_method=zero_method, method=method,
        mean_a=float(a.mean()), sd_a=float(a.std(ddof=1)), mean_b=float(b.mean()), sd_b=float(b.std(ddof=1)),
    )


def paired_values(run_a: Run, run_b: Run, metric: str, window: str) -> tuple[np.ndarray, np.ndarray]:
    """Episode-aligned values of `metric` in `window` of both runs (equal episode counts required)."""
    if metric not in METRICS:
        raise GwtoolError(f"unknown metric {metric!r}; choose one of {', '.join(METRICS)}")
    na, nb = len(run_a.episodes), len(run_b.episodes)
    if na != nb:
        raise GwtoolError(f"cannot pair episodes: {run_a.path} has {na} episodes and {run_b.path} has {nb}; "
                          "episode-aligned pairing needs equal counts")
    sl_a = window_slice(na, window, strict=True, what=run_a.path)
    sl_b = window_slice(nb, window, strict=True, what=run_b.path)
    column = METRICS[metric]
    return run_a.episodes.metric(column)[sl_a], run_b.episodes.metric(column)[sl_b]


def compare_runs(run_a: Run | list[Run], run_b: Run | list[Run], metric: str = "steps", window: str = "last500",
                 zero_method: str = "wilcox", method: str = "auto") -> WilcoxonResult:
    """Paired Wilcoxon test of `metric` between two runs over `window` (see the module docstring).
    Lists of runs (seeds) pair seed k of A with seed k of B and pool the pairs of all seeds."""
    runs_a = run_a if isinstance(run_a, list) else [run_a]
    runs_b = run_b if isinstance(run_b, list) else [run_b]
    if len(runs_a) != len(runs_b) or not runs_a:
        raise GwtoolError(f"cannot pair seeds: A has {len(runs_a)} run(s) and B has {len(runs_b)}; "
                          "give the same number of runs on each side")
    pairs = [paired_values(ra, rb, metric, window) for ra, rb in zip(runs_a, runs_b)]
    a = np.concatenate([p[0] for p in pairs])
    b = np.concatenate([p[1] for p in pairs])
    return paired_wilcoxon(a, b, zero_method=zero_method, method=method)
