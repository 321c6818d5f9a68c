"""Greedy evaluation of a trained model with the mean weights (no noise): episodes.csv + summary.json."""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from gwtool.fileio import atomic_write_text
from gwtool.rollout import rollout
from gwtool.runs import EpisodeLog, RunFolder, write_trajectory
from gwtool.train.agent_io import load_model, phantom_identity
from gwtool.train.config import TaskConfig
from gwtool.train.envs import episode_seed, make_env, tip_zone
from gwtool.train.progress import RunProgress


@dataclass
class EvalSummary:
    """Success rate, steps and operating time (mean and sd) over the evaluation episodes, per target too."""

    model: str
    phantom: str
    stage: str
    episodes: int
    success_rate: float
    steps_mean: float
    steps_sd: float
    operating_time_mean_s: float
    operating_time_sd_s: float
    per_target_success: dict[str, float]

    def text(self) -> str:
        targets = ", ".join(f"{k} {v:.0%}" for k, v in self.per_target_success.items())
        return (f"{self.episodes} episodes on {self.phantom}/{self.stage}: success {self.success_rate:.1%} ({targets}); "
                f"steps {self.steps_mean:.1f} +- {self.steps_sd:.1f}; operating time "
                f"{self.operating_time_mean_s:.2f} +- {self.operating_time_sd_s:.2f} s")


def summarise(rows: list[dict[str, Any]], model: str, phantom: str, stage: str) -> EvalSummary:
    """Table-2 style figures of a list of episode rows."""
    steps = np.array([r["steps"] for r in rows], float)
    op = np.array([r["operating_time_s"] for r in rows], float)
    success = np.array([bool(r["success"]) for r in rows])
    targets = np.array([str(r["target"]) for r in rows])
    per_target = {t: float(success[targets == t].mean()) for t in dict.fromkeys(targets.tolist())}
    sd = (lambda a: float(a.std(ddof=1)) if len(a) > 1 else 0.0)
    return EvalSummary(model, phantom, stage, len(rows), float(success.mean()), float(steps.mean()), sd(steps),
                       float(op.mean()), sd(op), per_target)


def run_setup(model: str | Path) -> str | None:
    """The set-up the run of `model` trained with (model.pt in a run folder): a preset name or the run's stored
    copy; None for a model outside a run folder or a run on the default bench."""
    folder = RunFolder(Path(model).parent)
    if not folder.config.is_file():
        return None
    env = folder.resolve_setup(folder.read_config()).get("env")
    setup = env.get("setup") if isinstance(env, dict) else None
    return None if setup is None else str(setup)


def evaluate(model: str | Path, out: str | Path, task: TaskConfig | None = None, episodes: int = 100,
             progress: bool = True) -> EvalSummary:
    """Run `episodes` greedy episodes of model.pt on a task (default: lad2d's proximal stage, seed 0) and
    write OUT/episodes.csv, OUT/trajectories/ and OUT/summary.json."""
    torch.set_num_threads(1)
    cfg = task or TaskConfig()
    environment = make_env(cfg)
    ph_id, ph_hash = phantom_identity(getattr(environment.unwrapped, "phantom", None), cfg)
    agent, meta = load_model(model, ph_id, ph_hash)
    zone_of = tip_zone(getattr(environment.unwrapped, "phantom", None))
    out = Path(out)
    log = EpisodeLog(out / "episodes.csv")
    rows = []
    with RunProgress(progress) as bar:
        task = bar.add("eval", episodes, 0)
        for number in range(1, episodes + 1):
            t0 = time.perf_counter()
            rec = rollout(environment, lambda obs, info: agent.act_greedy(obs), seed=episode_seed(cfg.seed, "eval", number),
                          zone_of=zone_of)
            rows.append(rec.row(number, time.perf_counter() - t0))
            traj = rec.trajectory()
            if traj is not None:
                write_trajectory(out / "trajectories", number, traj)
            bar.advance(task, 1, success=f"{np.mean([r['success'] for r in rows]):.0%}", steps=rows[-1]["steps"])
    environment.close()
    log.rows = rows
    log.flush()
    summary = summarise(rows, str(meta.get("model", Path(model).stem)), ph_id, cfg.stage)
    atomic_write_text(out / "summary.json", json.dumps({**asdict(summary), "model_path": str(model)}, indent=2))
    return summary
