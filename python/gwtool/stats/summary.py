"""Table 2 style summary of runs: success-rate milestones, steps / operating time / reward windows.

Per run and per target (plus "all" targets): the episodes at which the moving-window success
rate (see `gwtool.stats.success`) first reaches 95 % and 99 %; mean +- sd (sample sd, ddof=1) of
steps, operating time and total reward over the first 100, last 100 and last 500 episodes of the
run (a run shorter than a window uses all its episodes; the `*_n` columns give the count, and a
target row uses the episodes of that target inside the run's window); the maximum wall force.
Failed episodes count in every window, as in the paper. Several runs of one model (seeds) also
get a group row: windows pool the seeds' episodes; milestones are read off the seed-averaged
moving success rate (episode-aligned, truncated to the shortest run), and the per-seed
milestones are listed in `ep95_seeds` / `ep99_seeds`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gwtool.runs import Run
from gwtool.stats.groups import group_runs
from gwtool.stats.success import DEFAULT_WINDOW, check_window, first_reaching, seed_mean_rate
from gwtool.stats.tables import to_csv  # noqa: F401  (re-exported: summary rows as CSV)
from gwtool.stats.windows import window_slice

SUMMARY_WINDOWS = ("first100", "last100", "last500")
SUMMARY_METRICS = {"steps": "steps", "time": "operating_time_s", "reward": "total_reward"}
THRESHOLDS = {"ep95": 0.95, "ep99": 0.99}
ALL_TARGETS = "all"


def mean_sd(values: np.ndarray) -> tuple[float, float, int]:
    """Mean, sample standard deviation (ddof=1; NaN for fewer than 2 values) and count."""
    values = np.asarray(values, dtype=float)
    n = len(values)
    if n == 0:
        return float("nan"), float("nan"), 0
    return float(values.mean()), float(values.std(ddof=1)) if n > 1 else float("nan"), n


def _window_values(runs: list[Run], window: str, column: str, target: str) -> np.ndarray:
    parts = []
    for r in runs:
        ep = r.episodes
        sl = window_slice(len(ep), window)
        vals = (ep.success if column == "success" else ep.metric(column))[sl]
        if target != ALL_TARGETS:
            vals = vals[ep.target[sl] == target]
        parts.append(vals)
    return np.concatenate(parts) if parts else np.empty(0)


def _milestones(runs: list[Run], target: str, window: int) -> tuple[dict[str, int | None], int]:
    """Milestones of the seed-averaged moving success rate (one run: its own rate)."""
    masks = None if target == ALL_TARGETS else [r.episodes.target == target for r in runs]
    rate, w = seed_mean_rate([r.episodes.success for r in runs], masks, window)
    return {k: (first_reaching(rate, thr) if w else None) for k, thr in THRESHOLDS.items()}, w


def _row(model: str, run_label: str, runs: list[Run], target: str, window: int) -> dict[str, Any]:
    succ = np.concatenate([r.episodes.success if target == ALL_TARGETS
                           else r.episodes.success[r.episodes.target == target] for r in runs])
    last100 = _window_values(runs, "last100", "success", target)
    row: dict[str, Any] = {
        "model": model,
        "run": run_label,
        "seeds": len(runs),
        "target": target,
        "episodes": int(len(succ)),
        "success_rate": float(succ.mean()) if len(succ) else float("nan"),
        "success_rate_last100": float(last100.mean()) if len(last100) else float("nan"),
    }
    marks, w = _milestones(runs, target, window)
    row["window"] = w
    row.update(marks)
    for key in THRESHOLDS:
        if len(runs) > 1:
            row[f"{key}_seeds"] = " ".join(str(_milestones([r], target, window)[0][key] or "-") for r in runs)
        else:
            row[f"{key}_seeds"] = str(marks[key] or "-")
    for short, column in SUMMARY_METRICS.items():
        for win in SUMMARY_WINDOWS:
            m, s, k = mean_sd(_window_values(runs, win, column, target))
            row[f"{short}_{win}_mean"], row[f"{short}_{win}_sd"], row[f"{short}_{win}_n"] = m, s, k
    force = _window_values(runs, "all", "max_wall_force_n", target)
    row["max_wall_force_n"] = float(force.max()) if len(force) else float("nan")
    row["max_wall_force_last100_mean_n"] = mean_sd(_window_values(runs, "last100", "max_wall_force_n", target))[0]
    return row


def summarise(runs: list[Run], window: int = DEFAULT_WINDOW) -> list[dict[str, Any]]:
    """Rows for every run and target, followed by a group row set per model with several seeds."""
    check_window(window)
    rows: list[dict[str, Any]] = []
    for model, members in group_runs(runs).items():
        for r in members:
            for target in [ALL_TARGETS, *r.episodes.targets]:
                rows.append(_row(model, r.name, [r], target, window))
        if len(members) > 1:
            targets = list(dict.fromkeys(t for r in members for t in r.episodes.targets))
            for target in [ALL_TARGETS, *targets]:
                rows.append(_row(model, f"all {len(members)} seeds", members, target, window))
    return rows


def ordinal(n: int | None) -> str:
    """1 -> '1st', 201 -> '201st', 212 -> '212th'; None -> '-' (never reached), as in Table 2."""
    if n is None:
        return "-"
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


def _pm(row: dict[str, Any], key: str, digits: int) -> str:
    m, s = row[f"{key}_mean"], row[f"{key}_sd"]
    if not np.isfinite(m):
        return "-"
    return f"{m:.{digits}f} ± {s:.{digits}f}" if np.isfinite(s) else f"{m:.{digits}f}"


def display_table(rows: list[dict[str, Any]], window: int = DEFAULT_WINDOW) -> tuple[list[str], list[list[str]]]:
    """Header and formatted cells of the Table 2 style view (shared by the rich and Markdown output);
    milestones read off a window shorter than `window` (short runs or rare targets) say so: "9th (w=3)"."""
    header = ["Model", "Run", "Target", "Episodes", "Success", "≥95%", "≥99%"]
    header += [f"Steps {w}" for w in SUMMARY_WINDOWS] + [f"Time (s) {w}" for w in SUMMARY_WINDOWS]
    header += ["Reward last100", "Max wall force (N)"]
    cells = []
    for r in rows:
        short = f" (w={r['window']})" if r["window"] < window else ""
        line = [r["model"], r["run"], r["target"], str(r["episodes"]), f"{100 * r['success_rate']:.1f}%",
                ordinal(r["ep95"]) + short, ordinal(r["ep99"]) + short]
        line += [_pm(r, f"steps_{w}", 1) for w in SUMMARY_WINDOWS]
        line += [_pm(r, f"time_{w}", 2) for w in SUMMARY_WINDOWS]
        line += [_pm(r, "reward_last100", 3), f"{r['max_wall_force_n']:.3f}"]
        cells.append(line)
    return header, cells


def to_markdown(rows: list[dict[str, Any]], window: int = DEFAULT_WINDOW) -> str:
    """A Markdown table of the summary (one line per row)."""
    header, cells = display_table(rows, window)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in line) + " |" for line in cells]
    return "\n".join(lines) + "\n"
