"""`gwtool experiment`: the Table 1 graph resolves as the paper's, runs on a local pool and on Ray at a
tiny size, skips finished runs, resumes interrupted ones, survives a lost worker, and reports Table 2."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import subprocess_env
from gwtool.errors import GwtoolError
from gwtool.experiment.graph import DONE, NEW, PARTIAL, build_plan, episodes_done, task_state
from gwtool.experiment.spec import load_spec

# Tiny: a 12-step limit, a 24-transition fill, 2 DQfD pre-training updates, a checkpoint every episode, a
# small network and the distal 200 mm wire model (these test the runner, not the learner or the physics:
# tests/test_agent_learning.py and the whole-wire tests hold those at their real size).
TINY = {"max_steps": 12, "checkpoint_every": 1, "fill": {"steps": 24},
        "agent": {"pretrain_steps": 2, "buffer_size": 2000, "hidden": 32, "batch_size": 8, "precision": "fp32"},
        "env": {"wire": {"length_mm": 200.0}}}


def write_spec(path: Path, nodes: dict, episodes: int = 2, seeds=(0,), **extra) -> Path:
    path.write_text(yaml.safe_dump({"name": path.stem, "phantom": "lad2d", "seeds": list(seeds), "episodes": episodes,
                                    "config": TINY, "nodes": nodes, **extra}, sort_keys=False))
    return path


def test_table1_graph_is_the_papers():
    """7 models x 3 seeds + one demonstration node; seed k transfers from seed k; D2 resets the head."""
    spec, _ = load_spec("table1")
    plan = build_plan(spec, "/tmp/gwtool-table1-plan")
    assert len(plan.tasks) == 7 * 3 + 1 and spec.seeds == [0, 1, 2] and spec.episodes == 1000
    assert plan.parents("M3-seed1") == ["P2-seed1"] and plan.parents("M2-seed2") == ["P1-seed2"]
    assert sorted(plan.parents("D2-seed0")) == ["M3-seed0"] and plan.parents("P1-seed0") == ["demos"]
    cfg = {t: plan.tasks[t].payload["config"] for t in ("P1-seed0", "M3-seed2", "D1-seed0", "D2-seed0")}
    assert cfg["D2-seed0"]["reset_head"] and not cfg["D1-seed0"]["reset_head"]
    assert cfg["M3-seed2"]["init"].endswith("P2-seed2/model.pt") and cfg["M3-seed2"]["seed"] == 2
    assert cfg["M3-seed2"]["fill"]["method"] == "mixed" and cfg["D1-seed0"]["fill"]["steps"] == 20_000
    assert cfg["P1-seed0"]["demos"].endswith("/demos") and cfg["P1-seed0"]["model"] == "P1"
    demos = plan.tasks["demos"]
    assert demos.payload["targets"] == ["prox-main", "prox-side", "med-main", "med-side"] and demos.total == 40
    order = plan.order()
    assert order.index("P2-seed0") < order.index("M3-seed0") < order.index("D2-seed0")
    assert plan.demo_sources["P1"].startswith("scripted expert") and plan.demo_sources["P2"] == ""


def test_recorded_demos_replace_the_scripted_node(tmp_path):
    from gwtool.demo.format import DemoEpisode, save_episode

    demo_dir = tmp_path / "human"
    save_episode(demo_dir / "episode_00001.npz", DemoEpisode(
        frames=np.zeros((3, 84, 84), np.uint8), actions=np.zeros(2, np.int64), rewards=np.full(2, -0.001, np.float32),
        tip_px=np.zeros((3, 2), np.float32), key_times=np.arange(2.0), target="prox-main", source="human"))
    spec, _ = load_spec("table1")
    plan = build_plan(spec, tmp_path / "out", demos=demo_dir)
    assert "demos" not in plan.tasks and plan.parents("P1-seed0") == []
    assert plan.tasks["M1-seed1"].payload["config"]["demos"] == str(demo_dir.resolve())
    assert plan.demo_sources["M1"] == f"recorded ({demo_dir.resolve()})"
    with pytest.raises(GwtoolError, match="no demonstration episodes"):
        build_plan(spec, tmp_path / "out", demos=tmp_path)


@pytest.mark.parametrize("nodes, message", [
    ({"A": {"preset": "M3", "init": "B"}}, "init from unknown node 'B'"),
    ({"A": {"preset": "P2", "init": "B"}, "B": {"preset": "P2", "init": "A"}}, "cycle"),
    ({"d": {"kind": "demos", "preset": "P1", "targets": ["prox-main"]}}, "a demos node takes"),
    ({"A": {"preset": "P1", "demos": "B"}, "B": {"preset": "P2"}}, "is a train node, not a demos node"),
    ({"A": {"preset": "M3"}}, "initialises from P2's model"),
    ({"A": {"preset": "P2", "config": {"fill": {"steps": -1}}}}, "fill.steps"),
    ({"A": {"preset": "P2", "epsiodes": 3}}, "epsiodes"),
])
def test_bad_specs_name_the_problem(tmp_path, nodes, message):
    path = write_spec(tmp_path / "bad.yaml", nodes)
    with pytest.raises(GwtoolError, match=message):
        spec, base = load_spec(path)
        build_plan(spec, tmp_path / "out", base=base)


def test_device_auto_is_cpu_here_and_cuda_is_a_clear_error(tmp_path):
    import torch
    from typer.testing import CliRunner

    from gwtool.agent import resolve_device
    from gwtool.cli.main import app

    if torch.cuda.is_available():
        pytest.skip("this machine has a GPU")
    assert resolve_device("auto").type == "cpu"
    res = CliRunner().invoke(app, ["experiment", "run", "table1", "-o", str(tmp_path / "x"), "--device", "cuda"])
    assert res.exit_code == 2 and "sees no CUDA device" in res.output
    assert not (tmp_path / "x").exists()  # refused before anything was written


@pytest.mark.slow
def test_local_pool_runs_the_graph_skips_finished_and_extends(tmp_path):
    """demos -> P1, P2 -> M3 on 2 workers; a second call does nothing; more episodes resume every run."""
    from gwtool.experiment.report import write_report
    from gwtool.experiment.runner import run_experiment

    spec = write_spec(tmp_path / "tiny.yaml", {
        "demos": {"kind": "demos", "targets": ["prox-side"], "episodes": 1},
        "P1": {"preset": "P1", "demos": "demos"},
        "P2": {"preset": "P2"},
        "M3": {"preset": "M3", "init": "P2"},
    })
    out = tmp_path / "exp"
    lines: list[str] = []
    res = run_experiment(spec, out, workers=2, progress=False, echo=lines.append, poll_s=0.5)
    assert res.ok, (res.states, res.errors)
    assert set(res.states) == {"demos", "P1-seed0", "P2-seed0", "M3-seed0"}
    for tid in ("P1-seed0", "P2-seed0", "M3-seed0"):
        assert episodes_done(out / tid) == 2 and (out / tid / "model.pt").is_file()
    m3 = yaml.safe_load((out / "M3-seed0" / "config.yaml").read_text())
    assert m3["init"] == str(out.resolve() / "P2-seed0" / "model.pt") and m3["model"] == "M3"
    assert m3["agent"]["pretrain_steps"] == 2 and m3["fill"]["method"] == "mixed"
    assert "P1 demonstrations: scripted expert" in "\n".join(lines)

    before = len(lines)
    again = run_experiment(spec, out, workers=2, progress=False, echo=lines.append)
    assert again.ok and len(lines) == before  # everything skipped: no executor, no worker started

    more = run_experiment(spec, out, workers=2, progress=False, echo=lines.append, overrides={"episodes": 3})
    assert more.ok and all(episodes_done(out / t) == 3 for t in ("P1-seed0", "P2-seed0", "M3-seed0"))

    paths = write_report(out)
    md = paths["markdown"].read_text()
    assert "| P2 | 1 | 3 |" in md and "188th" in md and "P1 vs P2" in md  # beside the paper's 188th episode
    assert "P1: scripted expert" in md and "1 script episodes" in md
    data = json.loads(paths["json"].read_text())
    assert [r["model"] for r in data["table2"]] == ["P1", "P2", "M3"]
    assert data["table2"][1]["paper"]["ep95"] == 188 and data["table2"][1]["steps_first100"][2] == 3
    assert any(f.endswith("figure4_proximal/learning_curves.png") for f in data["figures"])


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(d.name))
    return out


@pytest.mark.slow
def test_ctrl_c_saves_and_a_lost_worker_resumes_from_its_checkpoint(tmp_path):
    """SIGINT to `gwtool experiment run`: the running trainer saves, exit 130; the next call resumes it.
    Then SIGKILL of the worker: the runner restarts the run from its last checkpoint and finishes."""
    spec = write_spec(tmp_path / "one.yaml", {"P2": {"preset": "P2", "config": {"max_steps": 30}}}, episodes=10)
    out = tmp_path / "exp"
    cmd = [sys.executable, "-m", "gwtool", "experiment", "run", str(spec), "-o", str(out), "--workers", "1",
           "--no-progress"]
    run = out / "P2-seed0"

    def start_and_wait(rows: int) -> subprocess.Popen:
        proc = subprocess.Popen(cmd, env=subprocess_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        deadline = time.time() + 180
        while time.time() < deadline and episodes_done(run) < rows:
            time.sleep(0.2)
        assert episodes_done(run) >= rows
        return proc

    proc = start_and_wait(2)
    proc.send_signal(signal.SIGINT)
    output, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, output
    saved = episodes_done(run)
    assert saved >= 2 and (run / "checkpoints" / "last.pt").is_file() and "interrupted" in output
    assert task_state(build_plan(load_spec(spec)[0], out).tasks["P2-seed0"]) == PARTIAL

    proc = start_and_wait(saved + 1)
    for worker in _children(proc.pid):  # the pool's spawned worker (and its resource tracker, if any)
        if "spawn_main" in Path(f"/proc/{worker}/cmdline").read_text():
            os.kill(worker, signal.SIGKILL)
    output, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, output
    assert "restarting from its last checkpoint" in output
    assert [int(r.split(",")[0]) for r in (run / "episodes.csv").read_text().splitlines()[1:]] == list(range(1, 11))
    assert task_state(build_plan(load_spec(spec)[0], out).tasks["P2-seed0"]) == DONE


@pytest.mark.slow
def test_ray_executor_on_a_local_two_cpu_cluster(tmp_path):
    pytest.importorskip("ray")
    from gwtool.experiment.runner import run_experiment

    spec = write_spec(tmp_path / "chain.yaml", {"P2": {"preset": "P2"}, "D2": {"preset": "D2", "init": "P2",
                                                                            "config": {"fill": {"steps": 24}}}})
    out = tmp_path / "exp"
    assert task_state(build_plan(load_spec(spec)[0], out).tasks["P2-seed0"]) == NEW
    res = run_experiment(spec, out, executor="ray", workers=2, progress=False, echo=lambda s: None, poll_s=0.5)
    assert res.ok, (res.states, res.errors)
    d2 = yaml.safe_load((out / "D2-seed0" / "config.yaml").read_text())
    assert d2["reset_head"] and d2["init"].endswith("P2-seed0/model.pt") and episodes_done(out / "D2-seed0") == 2


def test_report_on_known_runs_gives_table2_and_the_wilcoxon_test(tmp_path):
    """Synthetic P1/P2 runs (2 seeds, 600 episodes): milestones, windows and the paired test come out as built."""
    from gwtool.experiment.report import write_report
    from gwtool.experiment.runner import write_manifest
    from gwtool.runs import episodes_csv_text

    spec = write_spec(tmp_path / "known.yaml", {"P1": {"preset": "P2"}, "P2": {"preset": "P2"}}, episodes=600,
                      seeds=(0, 1))
    out = tmp_path / "exp"
    manifest = write_manifest(build_plan(*load_spec(spec)[:1], out))
    data = yaml.safe_load(manifest.read_text())
    data["spec"]["nodes"]["P1"]["preset"] = "P1"  # (planning P1 would need demonstrations; the report does not)
    manifest.write_text(yaml.safe_dump(data))
    rng = np.random.default_rng(0)
    start = {"P1": 150, "P2": 100}  # every episode from here on succeeds
    mean_steps = {"P1": 80.0, "P2": 65.0}
    for model in ("P1", "P2"):
        for seed in (0, 1):
            run = out / f"{model}-seed{seed}"
            run.mkdir(parents=True)
            (run / "config.yaml").write_text(yaml.safe_dump({"model": model, "seed": seed, "stage": "proximal"}))
            steps = np.round(rng.normal(mean_steps[model], 10.0, 600)).astype(int)
            rows = [{"episode": i + 1, "target": "prox-main" if i % 2 else "prox-side", "success": i >= start[model],
                     "steps": int(steps[i]), "operating_time_s": steps[i] * 0.1, "wall_time_s": 1.0,
                     "total_reward": -0.001 * steps[i], "max_wall_force_n": 0.01,
                     "terminal_reason": "goal" if i >= start[model] else "max_steps"} for i in range(600)]
            (run / "episodes.csv").write_text(episodes_csv_text(rows))
    paths = write_report(out)
    data = json.loads(paths["json"].read_text())
    p1, p2 = data["table2"]
    assert (p2["ep95"], p2["ep99"]) == (195, 199) and (p1["ep95"], p1["ep99"]) == (245, 249)
    assert p2["ep95_seeds"] == "195 195" and p2["success_last100"] == 1.0
    mean, sd, n = p2["steps_last500"]
    assert n == 1000 and mean == pytest.approx(65.0, abs=1.0) and sd == pytest.approx(10.0, abs=1.0)
    assert p2["time_last500"][0] == pytest.approx(mean / 10, abs=1e-6)
    assert p2["paper"]["ep95"] == 188 and p1["paper"]["steps_last500"] == [80.1, 41.3]
    cmp = next(c for c in data["comparisons"] if (c["a"], c["b"]) == ("P1", "P2"))
    assert cmp["window"] == "last500" and cmp["steps"]["n"] == 1000 and cmp["steps"]["p_value"] < 1e-10
    assert cmp["steps"]["effect_size"] > 0.5 and cmp["steps"]["significant"]  # P1 needs more steps
    md = paths["markdown"].read_text()
    assert "195th (195 195) / 188th" in md and "| proximal | P1 vs P2 | last500 | steps |" in md
    assert (out / "report" / "figure4_proximal" / "learning_curves.png").stat().st_size > 1000
