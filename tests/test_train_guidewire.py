"""Training and evaluation on the real GuidewireEnv (lad2d): a tiny P2 run, an M3-style mixed fill from
its model, greedy evaluation through the CLI. Small unless GWTOOL_FULL=1."""

from __future__ import annotations

import csv
import os

import numpy as np
import pytest
import torch

try:
    from gwtool.rodsim import Catheter, Lumen2D, Wire  # noqa: F401  (GuidewireEnv needs the simulator)
except ImportError:
    pytest.skip("rodsim (gwtool.rodsim.Wire) is not built", allow_module_level=True)

from gwtool.errors import GwtoolError  # noqa: E402
from gwtool.train.loop import train  # noqa: E402
from gwtool.train.presets import compose_config  # noqa: E402

pytestmark = pytest.mark.slow
torch.set_num_threads(1)
FULL = os.environ.get("GWTOOL_FULL") == "1"
AGENT = {"buffer_size": 20_000 if FULL else 3000, "hidden": 512 if FULL else 32, "batch_size": 32 if FULL else 8,
         "precision": "bf16" if FULL else "fp32"}  # small: no torch.compile warm-up
EPISODES = 20 if FULL else 2
MAX_STEPS = 500 if FULL else 25
FILL = 1000 if FULL else 30


def rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def p2_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("gw") / "P2"
    cfg = compose_config("P2", {"agent": AGENT, "trajectory_every": 1}, episodes=EPISODES, max_steps=MAX_STEPS,
                         fill_steps=FILL, seed=3)
    result = train(cfg, out, progress=False)
    return out, result


def test_tiny_p2_run_on_guidewire_env(p2_run):
    from gwtool.agent import read_checkpoint
    from gwtool.phantom import Phantom

    out, result = p2_run
    ph = Phantom.load("lad2d")
    c = result.counters
    assert c.fill_steps == c.fill_wra_steps == FILL and c.episode == EPISODES
    table = rows(out / "episodes.csv")
    assert len(table) == EPISODES
    for r in table:
        assert r["target"] in ph.stages["proximal"]
        steps = int(r["steps"])
        assert 1 <= steps <= MAX_STEPS
        assert float(r["operating_time_s"]) == pytest.approx(0.1 * steps, rel=1e-6)  # 0.1 s per command
        assert r["terminal_reason"] in ("goal", "terminal_signal", "max_steps", "sim_error")
        assert (r["success"] == "1") == (r["terminal_reason"] == "goal")
        assert float(r["max_wall_force_n"]) >= 0.0
    traj = np.load(out / "trajectories" / "episode_00001.npz")
    t = int(table[0]["steps"])
    assert traj["tip_px"].shape == (t + 1, 2) and traj["actions"].shape == (t,)
    assert str(traj["target"]) == table[0]["target"]
    assert set(traj["zone"].tolist()) <= {"proximal", "medial", "distal"}
    meta = read_checkpoint(out / "model.pt")["meta"]
    assert (meta["phantom"], meta["phantom_hash"], meta["stage"], meta["model"]) == ("lad2d", ph.hash, "proximal", "P2")


def test_same_seed_same_episodes_on_guidewire_env(p2_run, tmp_path):
    out, _ = p2_run
    cfg = compose_config("P2", {"agent": AGENT, "trajectory_every": 1}, episodes=EPISODES, max_steps=MAX_STEPS,
                         fill_steps=FILL, seed=3)
    train(cfg, tmp_path / "again", progress=False)
    strip = (lambda t: [{k: v for k, v in r.items() if k != "wall_time_s"} for r in t])
    assert strip(rows(tmp_path / "again" / "episodes.csv")) == strip(rows(out / "episodes.csv"))


def test_m3_mixed_fill_from_p2_model(p2_run, tmp_path):
    out, _ = p2_run
    cfg = compose_config("M3", {"agent": AGENT}, init=str(out / "model.pt"), episodes=1, max_steps=MAX_STEPS,
                         fill_steps=FILL, seed=1)
    result = train(cfg, tmp_path / "M3", progress=False)
    c = result.counters
    assert c.fill_policy_steps + c.fill_wra_steps == FILL
    assert c.fill_policy_steps > 0  # the tip starts in the proximal zone, where P2's policy acts


def test_eval_cli_on_guidewire_env(p2_run, tmp_path):
    from typer.testing import CliRunner

    from gwtool.cli.main import app

    out, _ = p2_run
    res = CliRunner().invoke(app, ["eval", str(out / "model.pt"), "--phantom", "lad2d", "--stage", "proximal",
                                   "--episodes", "1", "--max-steps", str(MAX_STEPS), "--out", str(tmp_path / "ev"), "--no-progress"])
    assert res.exit_code == 0, res.output
    assert "success" in res.output
    assert len(rows(tmp_path / "ev" / "episodes.csv")) == 1


def test_model_of_another_phantom_rejected_on_lad2d(tmp_path):
    from gwtool.agent import AgentConfig, RainbowAgent
    from gwtool.train.config import TaskConfig
    from gwtool.train.evaluate import evaluate

    agent = RainbowAgent(AgentConfig(hidden=32, buffer_size=100), with_replay=False)
    path = agent.save(tmp_path / "m.pt", extra={"phantom": "rca3d", "phantom_hash": "x"})
    with pytest.raises(GwtoolError, match="trained on phantom 'rca3d', not 'lad2d'"):
        evaluate(path, tmp_path / "ev", TaskConfig(phantom="lad2d", stage="proximal"), episodes=1, progress=False)


def test_p1_with_scripted_demonstrations(tmp_path):
    """P1 on lad2d: scripted-expert demonstrations of both proximal targets in permanent slots, DQfD
    pre-training on them alone, then the WRA fill and training."""
    from gwtool.demo.format import save_episode
    from gwtool.env import GuidewireEnv
    from gwtool.env.expert import run_expert_episode

    env = GuidewireEnv(phantom="lad2d", stage="proximal", seed=0)
    n_demo = 0
    for k, target in enumerate(("prox-main", "prox-side")):
        demo = run_expert_episode(env, target, seed=k).to_demo(env.phantom, "script", "scripted-expert")
        save_episode(tmp_path / "demos" / f"episode_{k + 1:05d}.npz", demo)
        n_demo += demo.steps
    cfg = compose_config("P1", {"agent": {**AGENT, "pretrain_steps": 10}}, demos=str(tmp_path / "demos"),
                         episodes=1, max_steps=MAX_STEPS, fill_steps=FILL)
    c = train(cfg, tmp_path / "P1", progress=False).counters
    assert (c.demo_episodes, c.demo_transitions, c.pretrain_updates) == (2, n_demo, 10)
    assert c.fill_wra_steps == FILL and c.episode == 1


def test_run_folder_keeps_its_setup_through_a_move_and_an_edit(tmp_path, monkeypatch):
    """A run started from a config in another folder with a relative env.setup (read from the config's
    folder) copies the set-up into the run folder; moved elsewhere, with the original edited into junk and
    the working directory changed, the run resumes and eval finds the copy. A run folder's config.yaml
    naming a set-up outside the folder is refused (exit 2, one line)."""
    import shutil

    import yaml
    from typer.testing import CliRunner

    from gwtool.cli.main import app
    from gwtool.rodsim.setup import SETUPS_DIR, Setup
    from gwtool.train.evaluate import run_setup

    (tmp_path / "setups").mkdir()
    original = (SETUPS_DIR / "bench_jl35.yaml").read_text().replace("  depth_mm: null", "  depth_mm: 2.5")
    (tmp_path / "setups" / "mine.yaml").write_text(original)
    (tmp_path / "configs").mkdir()
    (tmp_path / "configs" / "run.yaml").write_text(yaml.safe_dump({
        "stage": "proximal", "episodes": 1, "max_steps": 4, "checkpoint_every": 1, "fill": {"steps": 4},
        "agent": {**AGENT, "buffer_size": 200}, "env": {"setup": "../setups/mine.yaml", "wire": {"length_mm": 200.0}}}))
    (tmp_path / "work").mkdir()
    monkeypatch.chdir(tmp_path / "work")
    runner = CliRunner()
    res = runner.invoke(app, ["train", "--config", "../configs/run.yaml", "--out", "run", "--no-progress"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "work" / "run" / "setup.yaml").read_text() == original
    assert yaml.safe_load((tmp_path / "work" / "run" / "config.yaml").read_text())["env"]["setup"] == "setup.yaml"

    (tmp_path / "setups" / "mine.yaml").write_text("junk: [")  # later edits of the original reach no run
    shutil.move(tmp_path / "work" / "run", tmp_path / "moved")
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, ["train", "--resume", "--out", "moved", "--episodes", "2", "--no-progress"])
    assert res.exit_code == 0, res.output
    assert len(rows(tmp_path / "moved" / "episodes.csv")) == 2
    assert yaml.safe_load((tmp_path / "moved" / "config.yaml").read_text())["env"]["setup"] == "setup.yaml"
    stored = run_setup(tmp_path / "moved" / "model.pt")  # what `gwtool eval` uses without --setup
    assert stored == str(tmp_path / "moved" / "setup.yaml") and Setup.from_yaml(stored).phantom.depth_mm == 2.5

    cfg = yaml.safe_load((tmp_path / "moved" / "config.yaml").read_text())
    (tmp_path / "outside.yaml").write_text(original)
    for outside in ("../outside.yaml", str(tmp_path / "outside.yaml")):
        cfg["env"]["setup"] = outside
        (tmp_path / "moved" / "config.yaml").write_text(yaml.safe_dump(cfg))
        for argv in (["train", "--resume", "--out", "moved", "--episodes", "3"],
                     ["eval", "moved/model.pt", "--stage", "proximal", "--episodes", "1"]):
            res = runner.invoke(app, argv)
            assert res.exit_code == 2 and "Traceback" not in res.output, res.output
            assert f"env.setup: {outside} lies outside the run folder" in res.output
    assert len(rows(tmp_path / "moved" / "episodes.csv")) == 2 and not (tmp_path / "moved" / "eval-proximal").exists()
