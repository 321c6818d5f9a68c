"""`gwtool experiment report`: Table 2 of an experiment folder beside the paper's, the paper's paired
Wilcoxon comparisons, Figure 4 style success curves per stage, and which demonstrations were used.

Numbers come from gwtool.stats (summarise, compare_runs, the Figure 4 plots): milestones are read off
the seed-averaged 100-episode success rate; steps and operating time are mean +- sd over the
episodes of all seeds in each window (as the paper's Table 2); comparisons pair episode k of seed s
of model A with the same of model B over the last 500 episodes (the whole runs when shorter, said so).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from gwtool import yamlio
from gwtool.demo.format import episode_paths, load_episode
from gwtool.errors import GwtoolError
from gwtool.experiment import paper
from gwtool.experiment.runner import MANIFEST
from gwtool.fileio import atomic_write_text
from gwtool.stats import compare_runs, load_run, summarise
from gwtool.stats.plots import plot_learning_curves, plot_success_by_target
from gwtool.stats.summary import ordinal

WINDOWS = ("first100", "last100", "last500")


def load_experiment(folder: str | Path) -> tuple[dict[str, Any], dict[str, list]]:
    """The manifest and the runs of every train node with logged episodes, by node (seed order)."""
    folder = Path(folder)
    path = folder / MANIFEST
    if not path.is_file():
        raise GwtoolError(f"not an experiment folder (no {MANIFEST}; written by gwtool experiment run)", folder)

    manifest = yamlio.read_mapping(path, "experiment manifest")
    if manifest.get("format") != "gwtool-experiment":
        raise GwtoolError("not a gwtool experiment manifest", path)
    runs: dict[str, list] = {}
    for tid, t in manifest.get("tasks", {}).items():
        run_dir = folder / str(t["folder"])
        if t.get("kind") == "train" and (run_dir / "episodes.csv").is_file():
            runs.setdefault(t["node"], []).append(load_run(run_dir))
    for members in runs.values():
        members.sort(key=lambda r: (r.seed is None, r.seed))
    return manifest, runs


def _model_row(node: str, members: list, spec_nodes: dict[str, Any]) -> dict[str, Any]:
    rows = [r for r in summarise(members) if r["target"] == "all"]
    row = rows[-1]  # the seed-group row when several seeds, else the run's own row
    preset = (spec_nodes.get(node) or {}).get("preset") or node
    succ = [r.episodes.success for r in members]
    out: dict[str, Any] = {
        "model": node, "preset": preset, "seeds": [r.seed for r in members],
        "episodes": [len(r.episodes) for r in members],
        "ep95": row["ep95"], "ep99": row["ep99"], "ep95_seeds": row["ep95_seeds"], "ep99_seeds": row["ep99_seeds"],
        "success_rate": row["success_rate"], "success_last100": row["success_rate_last100"],
        "success_last300": float(np.mean(np.concatenate([s[-300:] for s in succ]))),
        "terminal_reasons": _reasons(members),
    }
    for short in ("steps", "time"):
        for w in WINDOWS:
            out[f"{short}_{w}"] = (row[f"{short}_{w}_mean"], row[f"{short}_{w}_sd"], row[f"{short}_{w}_n"])
    out["paper"] = paper.TABLE2.get(preset)
    return out


def _reasons(members: list) -> dict[str, int]:
    counts: dict[str, int] = {}
    for r in members:
        for reason in r.episodes.terminal_reason:
            counts[str(reason) or "-"] = counts.get(str(reason) or "-", 0) + 1
    return counts


def _comparisons(runs: dict[str, list], models: dict[str, str]) -> list[dict[str, Any]]:
    by_preset = {preset: node for node, preset in models.items()}
    out = []
    for stage, a, b in paper.COMPARISONS:
        na, nb = by_preset.get(a), by_preset.get(b)
        entry: dict[str, Any] = {"stage": stage, "a": na or a, "b": nb or b}
        if na not in runs or nb not in runs:
            entry["skipped"] = "not both models in this experiment"
            out.append(entry)
            continue
        ra, rb = runs[na], runs[nb]
        k = min(len(ra), len(rb))
        ra, rb = ra[:k], rb[:k]
        n = min(len(r.episodes) for r in ra + rb)
        if any(len(r.episodes) != n for r in ra + rb):
            entry["skipped"] = "runs have unequal episode counts (finish them first)"
            out.append(entry)
            continue
        window = "last500" if n >= 500 else "all"
        entry.update(window=window, seeds=k, episodes=n)
        for metric in ("steps", "time"):
            try:
                entry[metric] = compare_runs(ra, rb, metric=metric, window=window).to_json()
            except GwtoolError as exc:
                entry[metric] = {"error": str(exc)}
        out.append(entry)
    return out


def _demonstrations(manifest: dict[str, Any], runs: dict[str, list]) -> dict[str, str]:
    """Per model with demonstrations: where they came from, how many episodes, and their source field."""
    out = {}
    for node, source in (manifest.get("demonstrations") or {}).items():
        folder = None
        if node in runs and runs[node] and runs[node][0].config.get("demos"):
            folder = Path(runs[node][0].config["demos"])
        text = source
        if folder is not None and folder.is_dir():
            kinds: dict[str, int] = {}
            for p in episode_paths(folder):
                source = load_episode(p).source or "?"
                kinds[source] = kinds.get(source, 0) + 1
            text += ": " + ", ".join(f"{n} {k} episodes" for k, n in sorted(kinds.items()))
        out[node] = text
    return out


def _fmt_ms(value: Any, digits: int) -> str:
    if value is None:
        return "-"
    m, s = value[0], value[1]
    if m is None or not np.isfinite(m):
        return "-"
    return f"{m:.{digits}f} ± {s:.{digits}f}" if s is not None and np.isfinite(s) else f"{m:.{digits}f}"


def _ordinal(n: Any) -> str:
    return ordinal(int(n)) if n else "-"


def to_markdown(name: str, table: list[dict[str, Any]], comparisons: list[dict[str, Any]],
                demos: dict[str, str], figures: list[str]) -> str:
    lines = [f"# Experiment {name}: Table 2 beside the paper", "",
             "Each cell: this experiment / the paper (Kweon et al., Table 2). Steps and operating time: mean ± sd "
             "over the episodes of all seeds in the window; milestones: first episode at which the seed-averaged "
             "100-episode success rate reaches 95 % / 99 % (per seed in brackets).", ""]
    header = ["Model", "Seeds", "Episodes", "≥95 %", "≥99 %"] + [f"Steps {w}" for w in WINDOWS] + \
             [f"Time (s) {w}" for w in WINDOWS] + ["Success last 100"]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in table:
        p = r["paper"] or {}
        cells = [r["model"], str(len(r["seeds"])), "/".join(str(e) for e in r["episodes"]),
                 f"{_ordinal(r['ep95'])} ({r['ep95_seeds']}) / {_ordinal(p.get('ep95'))}",
                 f"{_ordinal(r['ep99'])} ({r['ep99_seeds']}) / {_ordinal(p.get('ep99'))}"]
        cells += [f"{_fmt_ms(r[f'steps_{w}'], 1)} / {_fmt_ms(p.get(f'steps_{w}'), 1)}" for w in WINDOWS]
        cells += [f"{_fmt_ms(r[f'time_{w}'], 2)} / {_fmt_ms(p.get(f'time_{w}'), 2)}" for w in WINDOWS]
        cells += [f"{100 * r['success_last100']:.1f} %"]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Paper's findings: " + "; ".join(f"{k}: {v}" for k, v in paper.FINDINGS.items()) + ".", ""]
    for r in table:
        if r["preset"] in paper.PAPER_LAST100_SUCCESS:
            lines.append(f"- {r['model']}: success over the last 100 episodes {100 * r['success_last100']:.1f} % "
                         f"(paper {100 * paper.PAPER_LAST100_SUCCESS[r['preset']]:.0f} %)")
        if r["preset"] in paper.PAPER_LAST300_SUCCESS:
            lines.append(f"- {r['model']}: success over the last 300 episodes {100 * r['success_last300']:.1f} % "
                         f"(paper {100 * paper.PAPER_LAST300_SUCCESS[r['preset']]:.0f} %)")
    lines += ["", "## Paired Wilcoxon signed-rank tests (two-sided, significant at p < 0.001)", "",
              "| Stage | A vs B | Window | Metric | A mean ± sd | B mean ± sd | p | effect size r | n pairs |",
              "|---|---|---|---|---|---|---|---|---|"]
    for c in comparisons:
        if "skipped" in c:
            lines.append(f"| {c['stage']} | {c['a']} vs {c['b']} | - | - | - | - | {c['skipped']} | - | - |")
            continue
        for metric in ("steps", "time"):
            res = c[metric]
            if "error" in res:
                lines.append(f"| {c['stage']} | {c['a']} vs {c['b']} | {c['window']} | {metric} | - | - | "
                             f"{res['error']} | - | - |")
                continue
            lines.append(f"| {c['stage']} | {c['a']} vs {c['b']} | {c['window']} | {metric} | "
                         f"{res['mean_a']:.2f} ± {res['sd_a']:.2f} | {res['mean_b']:.2f} ± {res['sd_b']:.2f} | "
                         f"{res['p_value']:.3g}{' *' if res['significant'] else ''} | {res['effect_size']:+.3f} | "
                         f"{res['n']} |")
    lines += ["", "## Demonstrations", ""]
    lines += [f"- {node}: {text}" for node, text in demos.items()] or ["- none used"]
    lines += ["", "## Figures (Figure 4 style)", ""] + [f"- {f}" for f in figures]
    return "\n".join(lines) + "\n"


def write_report(folder: str | Path, out: str | Path | None = None) -> dict[str, Any]:
    """report.md, report.json and per-stage learning curves in `out` (default FOLDER/report)."""
    folder = Path(folder)
    manifest, runs = load_experiment(folder)
    if not runs:
        raise GwtoolError("no run of this experiment has logged episodes yet", folder)
    out = Path(out) if out is not None else folder / "report"
    out.mkdir(parents=True, exist_ok=True)
    nodes = manifest["spec"]["nodes"]
    order = [n for n in nodes if n in runs]
    models = {n: (nodes[n].get("preset") or n) for n in order}
    table = [_model_row(n, runs[n], nodes) for n in order]
    comparisons = _comparisons(runs, models)
    demos = _demonstrations(manifest, runs)
    figures: list[str] = []
    stages: dict[str, list] = {}
    for n in order:
        stage = runs[n][0].config.get("stage", "custom")
        stages.setdefault(stage, []).extend(runs[n])
    for stage, members in stages.items():
        stage_dir = out / f"figure4_{stage}"
        stage_dir.mkdir(parents=True, exist_ok=True)
        figures += [str(p.relative_to(out)) for p in plot_learning_curves(members, stage_dir) if p.suffix == ".png"]
        figures += [str(p.relative_to(out)) for p in plot_success_by_target(members, stage_dir) if p.suffix == ".png"]
    name = manifest["spec"].get("name", folder.name)
    md = to_markdown(name, table, comparisons, demos, figures)
    data = {"experiment": name, "folder": str(folder), "table2": table, "comparisons": comparisons,
            "demonstrations": demos, "figures": figures}
    atomic_write_text(out / "report.md", md)
    atomic_write_text(out / "report.json", json.dumps(_finite(data), indent=2, default=_json_default, allow_nan=False))
    return {"markdown": out / "report.md", "json": out / "report.json", "figures": [out / f for f in figures]}


def _finite(value: Any) -> Any:
    """NaN / inf (an undefined sd, a milestone never reached) as null: report.json stays strict JSON."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    return value


def _json_default(value: Any) -> Any:
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(type(value).__name__)
