"""Figures of the paper from run folders: learning curves (Figure 4), tip trajectories (Figure 5),
tip motion per command (Figure 6c/d). Each figure is written as PNG and SVG, atomically.

Curves of a model with several seeds are the episode-wise seed mean (truncated to the shortest
run) with a min-max band over the seeds. Moving averages use the same trailing window as the
success rate (`gwtool.stats.success`): defined from the episode where the window is full.
"""

from __future__ import annotations

import io
import re
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from gwtool.fileio import atomic_write_bytes
from gwtool.runs import Run, Trajectory, list_trajectories, load_trajectory, run_phantom
from gwtool.stats.groups import group_runs
from gwtool.stats.motion import COMMANDS, DISPLACEMENT_BINS, WAIT_BINS, MotionStats
from gwtool.stats.success import DEFAULT_WINDOW, moving_success_rate, seed_mean_rate

PHASES = ("early", "middle", "late")


def moving_average(values: np.ndarray, window: int = DEFAULT_WINDOW) -> np.ndarray:
    """Trailing mean over min(window, n) values; NaN until the window is full."""
    values = np.asarray(values, dtype=float)
    n = len(values)
    out = np.full(n, np.nan)
    if n == 0:
        return out
    w = min(window, n)
    csum = np.concatenate([[0.0], np.cumsum(values)])
    out[w - 1:] = (csum[w:] - csum[:-w]) / w
    return out


def safe_name(name: str) -> str:
    """A file-name-safe version of a run or model name."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("_") or "run"


def _save(fig, out_dir: Path, stem: str) -> list[Path]:
    paths = []
    with matplotlib.rc_context({"svg.hashsalt": "gwtool", "svg.fonttype": "none"}):
        for ext in ("png", "svg"):
            buf = io.BytesIO()
            fig.savefig(buf, format=ext, dpi=120, metadata={"Date": None} if ext == "svg" else None)
            path = out_dir / f"{stem}.{ext}"
            atomic_write_bytes(path, buf.getvalue())
            paths.append(path)
    return paths


def plot_learning_curves(runs: list[Run], out_dir: str | Path, window: int = DEFAULT_WINDOW) -> list[Path]:
    """Figure 4 style: moving success rate, steps and total reward per episode, one line per model."""
    out_dir = Path(out_dir)
    fig = Figure(figsize=(8, 9), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    panels = (("success", "Success rate (%)"), ("steps", "Steps per episode"), ("reward", "Total reward"))
    for model, members in group_runs(runs).items():
        n = min(len(r.episodes) for r in members)
        x = np.arange(1, n + 1)
        per_seed = {
            "success": np.vstack([100 * moving_success_rate(r.episodes.success[:n], window)[0] for r in members]),
            "steps": np.vstack([r.episodes.steps[:n] for r in members]),
            "reward": np.vstack([r.episodes.total_reward[:n] for r in members]),
        }
        for ax, (key, _) in zip(axes, panels):
            raw = per_seed[key]
            curves = raw if key == "success" else np.vstack([moving_average(v, window) for v in raw])
            line = ax.plot(x, curves.mean(axis=0), label=f"{model} (n={len(members)})", gid=f"{key}-{safe_name(model)}")[0]
            if len(members) > 1:
                ax.fill_between(x, curves.min(axis=0), curves.max(axis=0), color=line.get_color(), alpha=0.2, linewidth=0)
            if key != "success":  # every seed's per-episode values behind the moving average
                ax.scatter(np.tile(x, len(raw)), raw.ravel(), s=4, alpha=0.3, color=line.get_color(), linewidths=0)
    for ax, (_, label) in zip(axes, panels):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_ylim(-2, 102)
    axes[0].set_title(f"Moving average over {window} episodes")
    axes[0].legend(loc="lower right")
    axes[-1].set_xlabel("Episode")
    return _save(fig, out_dir, "learning_curves")


def plot_success_by_target(runs: list[Run], out_dir: str | Path, window: int = DEFAULT_WINDOW) -> list[Path]:
    """Figure 4 per target: one panel per model, one moving success-rate line per target (seed mean;
    each target's window runs over its own episodes, as the summary's milestones)."""
    groups = group_runs(runs)
    fig = Figure(figsize=(8, 2.8 * len(groups) + 0.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(groups), 1, sharex=True, squeeze=False)[:, 0])
    for ax, (model, members) in zip(axes, groups.items()):
        n = min(len(r.episodes) for r in members)
        targets = list(dict.fromkeys(t for r in members for t in r.episodes.targets))
        for target in targets:
            rate, w = seed_mean_rate([r.episodes.success for r in members],
                                     [r.episodes.target == target for r in members], window)
            ax.plot(np.arange(1, n + 1), 100 * rate, label=f"{target} (w={w})",
                    gid=f"target-{safe_name(model)}-{safe_name(target)}")
        ax.set_title(f"{model} ({len(members)} seed{'s' if len(members) > 1 else ''})")
        ax.set_ylabel("Success rate (%)")
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    axes[-1].set_xlabel("Episode")
    return _save(fig, Path(out_dir), "success_by_target")


def phase_episodes(trajectory_files: list[Path], per_phase: int = 5) -> dict[str, list[Path]]:
    """Up to `per_phase` trajectory files at the start, the middle and the end of the run."""
    n = len(trajectory_files)
    k = min(per_phase, max(1, n // 3)) if n else 0
    mid = max(0, n // 2 - k // 2)
    picks = {"early": trajectory_files[:k], "middle": trajectory_files[mid:mid + k], "late": trajectory_files[n - k:]}
    return picks if n else {p: [] for p in PHASES}


def phantom_background(run: Run) -> tuple[np.ndarray | None, str]:
    """The 2D lumen mask of the run's phantom, or None and the reason (then a plain background)."""
    phantom, note = run_phantom(run)
    if phantom is None:
        return None, note
    mask = np.asarray(getattr(phantom, "mask", np.empty(0)))
    return (mask, "") if mask.ndim == 2 else (None, "phantom has no 2D mask")


def plot_trajectories(run: Run, out_dir: str | Path, per_phase: int = 5) -> tuple[list[Path], str]:
    """Figure 5 style: tip paths of early, middle and late episodes over the phantom (or a plain
    background); returns the files (none without trajectory files) and a note for the user."""
    files = list_trajectories(run.trajectories_dir)
    if not files:
        return [], f"no trajectory files in {run.trajectories_dir}: Figure 5 skipped"
    picks = phase_episodes(files, per_phase)
    mask, note = phantom_background(run)
    note = f"plain background ({note})" if note else ""
    fig = Figure(figsize=(12, 4.5), layout="constrained")
    axes = fig.subplots(1, 3, sharex=True, sharey=True)
    colors: dict[str, str] = {}
    palette = [f"C{i}" for i in range(10)]
    for ax, phase in zip(axes, PHASES):
        if mask is not None:
            ax.imshow(mask, cmap="Greys", vmin=0, vmax=3, interpolation="nearest")  # lumen light grey on white
        trajs: list[Trajectory] = [load_trajectory(p) for p in picks[phase]]
        for tr in trajs:
            color = colors.setdefault(tr.target, palette[len(colors) % len(palette)])
            ax.plot(tr.tip_px[:, 0], tr.tip_px[:, 1], color=color, linewidth=1.0, alpha=0.85,
                    gid=f"traj-{phase}-{tr.episode}")
            ax.plot(tr.tip_px[-1:, 0], tr.tip_px[-1:, 1], "o", color=color, markersize=3)
        span = f"episodes {trajs[0].episode}-{trajs[-1].episode}" if trajs else "no trajectories"
        ax.set_title(f"{phase} ({span})")
        ax.set_aspect("equal")
        if mask is None:
            ax.set_facecolor("#f4f4f4")
    if mask is None:
        axes[0].invert_yaxis()  # image convention: y grows downward (shared by all three axes)
    for target, color in colors.items():
        axes[-1].plot([], [], color=color, label=target)
    if colors:
        axes[-1].legend(loc="best", fontsize=8)
    fig.suptitle(f"Tip trajectories: {run.name}")
    return _save(fig, Path(out_dir), f"trajectories_{safe_name(run.name)}"), note


def plot_motion(stats: dict[str, MotionStats], out_dir: str | Path) -> list[Path]:
    """Figure 6c per zone (share of commands per displacement bin, per command, one bar per model)
    and Figure 6d (number of commands before the tip moves, pooled over command types)."""
    models = list(stats)
    zones = list(dict.fromkeys(z for st in stats.values() for z in st.displacement))
    fig = Figure(figsize=(4.2 * (len(zones) + 1), 4.5), layout="constrained")
    axes = fig.subplots(1, len(zones) + 1, squeeze=False)[0]
    width = 0.8 / max(1, len(models))
    x = np.arange(len(COMMANDS))
    for ax, zone in zip(axes, zones):
        for m_i, model in enumerate(models):
            table = stats[model].displacement.get(zone, {})
            bottom = np.zeros(len(COMMANDS))
            for b_i, b in enumerate(DISPLACEMENT_BINS):
                share = np.array([table[c][b_i] / max(1, table[c].sum()) if c in table else 0.0 for c in COMMANDS])
                ax.bar(x + m_i * width, 100 * share, width, bottom=100 * bottom, color=f"C{b_i}",
                       edgecolor="white", linewidth=0.5, label=f"{b} px" if m_i == 0 else None)
                bottom += share
        ticks = [f"{c}" if len(models) == 1 else f"{c}\n" + "/".join(models) for c in COMMANDS]
        ax.set_xticks(x + 0.4 - width / 2, ticks)
        ax.set_ylabel("Commands (%)")
        ax.set_title(f"Tip displacement per command: {zone}")
    axes[0].legend(fontsize=8)
    ax_d = axes[-1]
    for m_i, model in enumerate(models):
        waits = sum((stats[model].waits.get(c, np.zeros(len(WAIT_BINS))) for c in COMMANDS), np.zeros(len(WAIT_BINS)))
        ax_d.bar(np.arange(len(WAIT_BINS)) + m_i * width, waits, width, label=model)
    ax_d.set_xticks(np.arange(len(WAIT_BINS)) + 0.4 - width / 2, WAIT_BINS)
    ax_d.set_xlabel("Commands until the tip moves")
    ax_d.set_ylabel("Moves")
    ax_d.set_title(f"Commands before moving (deadband {stats[models[0]].deadband:g} px)" if models else "")
    ax_d.legend(fontsize=8)
    return _save(fig, Path(out_dir), "motion")
