"""Contract check: `gwtool stats` reads the run folders that `gwtool train` really writes (toy env)."""

from __future__ import annotations

import json

import pytest

torch = pytest.importorskip("torch")
torch.set_num_threads(1)

from typer.testing import CliRunner  # noqa: E402

from gwtool.cli.main import app  # noqa: E402
from gwtool.runs import load_runs  # noqa: E402
from gwtool.stats.summary import summarise  # noqa: E402

TOY = {"env_id": "gwtool/ToyGoalSide-v0", "episodes": 8, "max_steps": 20, "fill": {"steps": 60},
       "agent": {"buffer_size": 2000, "hidden": 32, "precision": "fp32", "batch_size": 16, "pretrain_steps": 20},
       "checkpoint_every": 1000, "trajectory_every": 1}


@pytest.mark.slow
def test_summary_and_compare_on_trained_toy_runs(tmp_path):
    from gwtool.train.loop import train
    from gwtool.train.presets import compose_config

    folders = []
    for model, seed in (("TOYA", 0), ("TOYA", 1), ("TOYB", 2)):
        folders.append(tmp_path / f"{model}-seed{seed}")
        train(compose_config(None, {**TOY, "model": model, "seed": seed}), folders[-1], progress=False)
    runs = load_runs(folders)
    assert [r.model for r in runs] == ["TOYA", "TOYA", "TOYB"] and [r.seed for r in runs] == [0, 1, 2]
    assert all(len(r.episodes) == 8 for r in runs)
    rows = summarise(runs)
    overall = [r for r in rows if r["target"] == "all"]
    assert [r["run"] for r in overall] == ["TOYA-seed0", "TOYA-seed1", "all 2 seeds", "TOYB-seed2"]
    for r, run in zip(overall[:2], runs[:2]):
        assert r["success_rate"] == pytest.approx(run.episodes.success.mean())
        assert r["steps_first100_mean"] == pytest.approx(run.episodes.steps.mean())
    res = CliRunner().invoke(app, ["stats", "compare", str(folders[0]), str(folders[2]), "--window", "all", "--json"])
    # Eight toy episodes may hold fewer than six unequal pairs: then (and only then) a clean refusal.
    nonzero = int((runs[0].episodes.steps != runs[2].episodes.steps).sum())
    if nonzero < 6:
        assert res.exit_code == 2 and f"{nonzero} non-zero differences out of 8 pairs" in res.stderr, res.output
    else:
        assert res.exit_code == 0, res.output
        assert json.loads(res.stdout)["n"] == 8 and json.loads(res.stdout)["n_nonzero"] == nonzero
    res = CliRunner().invoke(app, ["stats", "plot", *map(str, folders), "-o", str(tmp_path / "fig"), "--window", "4"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "fig" / "learning_curves.svg").is_file()
