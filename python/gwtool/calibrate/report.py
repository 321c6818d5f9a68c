"""The calibration report: per cell, the target beside the starting and the calibrated simulation
(Markdown and JSON), the fitted parameters, and a figure (matplotlib) of every compared row and of the
loss per trial. Built from the study alone: each trial stores its simulated counts.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from gwtool.fileio import atomic_write_bytes, atomic_write_text
from gwtool.stats.motion import MotionStats


def stats_to_json(stats: MotionStats, steps: list[int]) -> dict[str, Any]:
    """A simulation's counts as plain JSON (a trial's `stats` attribute)."""
    return {"displacement": {z: {c: v.tolist() for c, v in t.items()} for z, t in stats.displacement.items()},
            "waits": {c: v.tolist() for c, v in stats.waits.items()}, "censored": stats.censored,
            "episodes": stats.episodes, "steps": stats.steps, "steps_to_end": list(steps)}


def stats_from_json(d: dict[str, Any], deadband: float, mm_per_px: float | None) -> tuple[MotionStats, list[int]]:
    st = MotionStats(deadband=deadband, mm_per_px=mm_per_px, censored=int(d["censored"]), episodes=int(d["episodes"]),
                     steps=int(d["steps"]))
    st.displacement = {z: {c: np.asarray(v, np.int64) for c, v in t.items()} for z, t in d["displacement"].items()}
    st.waits = {c: np.asarray(v, np.int64) for c, v in d["waits"].items()}
    return st, [int(s) for s in d["steps_to_end"]]


def _shares(counts: np.ndarray) -> list[float | None]:
    n = float(np.sum(counts))
    return [float(v) / n if n else None for v in counts]


def build_report(prepared: Any, before: Any, after: Any, study_summary: dict[str, Any]) -> dict[str, Any]:
    """The report's JSON: target, parameters (start, calibrated, bounds), losses, and every compared row.

    `before` / `after` are gwtool.calibrate.evaluate.Evaluation objects (scored)."""
    target = prepared.target
    cal = prepared.calibration
    best_values = study_summary["best_params"]
    rows = []
    for rb, ra in zip(before.rows, after.rows):
        rows.append({
            "table": rb.table, "zone": rb.zone, "command": rb.command, "n_target": int(np.sum(rb.target)),
            "n_before": int(np.sum(rb.sim)), "n_after": int(np.sum(ra.sim)), "weight": rb.weight,
            "tv_before": rb.tv, "tv_after": ra.tv,
            "bins": [{"bin": b, "target": t, "before": x, "after": y}
                     for b, t, x, y in zip(rb.bins, _shares(rb.target), _shares(rb.sim), _shares(ra.sim))],
        })
    return {
        "format": "gwtool-calibration-report", "version": 1,
        "target": {"path": str(target.path), "kind": target.kind, "mm_per_px": target.mm_per_px,
                   "deadband_px": target.deadband_px, "episodes": target.stats.episodes, "commands": target.stats.steps},
        "phantom": getattr(prepared.phantom, "id", ""),
        "script": {"episodes": len(prepared.script.episodes), "commands": prepared.script.commands},
        "parameters": [{"path": p.path, "low": p.low, "high": p.high, "log": p.log, "start": p.start,
                        "calibrated": best_values[p.path]} for p in cal.parameters],
        "loss": {"before": before.loss, "after": after.loss}, "tv": {"before": before.tv, "after": after.tv},
        "steps_error": {"before": before.steps_error, "after": after.steps_error},
        "sim_errors": {"before": before.sim_errors, "after": after.sim_errors},
        "trials": study_summary["trials"], "best_trial": study_summary["best_trial"],
        "rows": rows,
    }


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.1f}%"


def to_markdown(rep: dict[str, Any]) -> str:
    """The report as Markdown: parameters, losses, then each row's shares, target | before | after."""
    t = rep["target"]
    out = [f"# Calibration report", "",
           f"Target: `{t['path']}` ({t['kind']}, {t['episodes']} episodes, {t['commands']} commands, "
           f"deadband {t['deadband_px']:g} px, {t['mm_per_px']} mm/px); phantom {rep['phantom']}; "
           f"script {rep['script']['episodes']} episodes, {rep['script']['commands']} commands.", "",
           f"Trials: {rep['trials']['completed']} completed, {rep['trials']['pruned']} refused by the set-up model, "
           f"{rep['trials']['failed']} failed; best trial {rep['best_trial']}.", "",
           "| parameter | low | high | start | calibrated |", "|---|---|---|---|---|"]
    out += [f"| `{p['path']}` | {p['low']:g} | {p['high']:g} | {p['start']:.4g} | {p['calibrated']:.4g} |"
            for p in rep["parameters"]]
    out += ["", "| | before | after |", "|---|---|---|",
            f"| loss | {rep['loss']['before']:.4f} | {rep['loss']['after']:.4f} |",
            f"| count-weighted TV | {rep['tv']['before']:.4f} | {rep['tv']['after']:.4f} |",
            f"| steps error | {rep['steps_error']['before']:.4f} | {rep['steps_error']['after']:.4f} |",
            f"| simulator failures | {rep['sim_errors']['before']} | {rep['sim_errors']['after']} |", "",
            "Per cell: share of the row's commands (target / before / after calibration).", "",
            "| table | zone | cmd | n target | n sim before / after | bin | target | before | after | TV before | TV after |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rep["rows"]:
        for i, b in enumerate(r["bins"]):
            head = (f"| {r['table']} | {r['zone']} | {r['command']} | {r['n_target']} | {r['n_before']} / {r['n_after']}"
                    if i == 0 else "| | | | |")
            tail = f" {r['tv_before']:.3f} | {r['tv_after']:.3f} |" if i == 0 else " | |"
            out.append(f"{head} | {b['bin']} | {_pct(b['target'])} | {_pct(b['before'])} | {_pct(b['after'])} |{tail}")
    return "\n".join(out) + "\n"


def plot_report(rep: dict[str, Any], losses: list[tuple[int, float]], path: Path) -> Path:
    """Bars of target / before / after shares for every compared row, and the loss per trial."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in rep["rows"] if r["n_target"] > 0]
    ncol = 3
    nrow = (len(rows) + ncol - 1) // ncol + 1
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 2.8 * nrow), squeeze=False)
    for ax, r in zip(axes[:-1].ravel(), rows):
        x = np.arange(len(r["bins"]))
        for k, (key, colour) in enumerate((("target", "black"), ("before", "tab:orange"), ("after", "tab:blue"))):
            ax.bar(x + (k - 1) * 0.27, [b[key] or 0.0 for b in r["bins"]], 0.27, color=colour, label=key)
        ax.set_xticks(x, [b["bin"] for b in r["bins"]], fontsize=7)
        what = "px moved" if r["table"] == "displacement" else "commands before a move"
        ax.set_title(f"{r['zone']} {r['command']}: {what}\nTV {r['tv_before']:.3f} -> {r['tv_after']:.3f}", fontsize=8)
        ax.set_ylim(0, 1)
    for ax in axes[:-1].ravel()[len(rows):]:
        ax.axis("off")
    axes[0, 0].legend(fontsize=7)
    gs = axes[-1, 0].get_gridspec()
    for ax in axes[-1]:
        ax.remove()
    ax = fig.add_subplot(gs[-1, :])
    if losses:
        n, v = zip(*losses)
        ax.plot(n, v, ".", color="grey", label="trial")
        ax.plot(n, np.minimum.accumulate(v), "-", color="tab:blue", label="best so far")
    ax.set_xlabel("trial")
    ax.set_ylabel("loss")
    ax.legend(fontsize=7)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return path


def write_json(rep: dict[str, Any], path: Path) -> Path:
    atomic_write_text(path, json.dumps(rep, indent=2) + "\n")
    return path
