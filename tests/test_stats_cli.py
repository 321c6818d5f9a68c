"""`gwtool stats summary | compare | plot | motion` through the CLI: outputs, JSON and exit code 2 errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import wilcoxon
from typer.testing import CliRunner

from gwtool.cli.main import app
from gwtool.runs import EPISODE_COLUMNS
from conftest import subprocess_env

REPO = Path(__file__).resolve().parents[1]


def write_run(folder: Path, steps, model="P2", seed=0, success=None, n_traj=0) -> Path:
    n = len(steps)
    success = np.ones(n, bool) if success is None else success
    folder.mkdir(parents=True)
    lines = [",".join(EPISODE_COLUMNS)]
    lines += [f"{i + 1},{'main' if i % 3 else 'side'},{int(success[i])},{steps[i]},{steps[i] * 0.12:.4f},0.3,"
              f"{-0.001 * steps[i]:.4f},0.2,goal" for i in range(n)]
    (folder / "episodes.csv").write_text("\n".join(lines) + "\n")
    (folder / "config.yaml").write_text(f"model: {model}\nseed: {seed}\n")
    if n_traj:
        (folder / "trajectories").mkdir()
        for k in range(n_traj):
            steps_px = np.tile([0.0, 1.0, 4.0, 12.0], 5)
            tip = np.concatenate([[0.0], np.cumsum(steps_px)])[:, None] * np.array([[1.0, 0.0]]) + 10
            np.savez(folder / "trajectories" / f"episode_{k + 1:05d}.npz", tip_px=tip,
                     actions=np.tile([0, 1, 2, 0], 5), target=np.array("main"))
    return folder


@pytest.fixture()
def pair(tmp_path):
    rng = np.random.default_rng(11)
    a = rng.integers(50, 150, 600)
    b = a + rng.integers(-2, 9, 600)
    return write_run(tmp_path / "P1-s0", a, "P1"), write_run(tmp_path / "P2-s0", b, "P2"), a, b


def invoke(*args):
    return CliRunner().invoke(app, ["stats", *map(str, args)])


def test_compare_json_matches_scipy(pair):
    ra, rb, a, b = pair
    res = invoke("compare", ra, rb, "--metric", "steps", "--window", "last500", "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert {"n", "statistic", "p_value", "median_difference", "effect_size", "significant"} <= set(out)
    ref = wilcoxon(a[-500:], b[-500:])
    assert out["n"] == 500 and out["statistic"] == pytest.approx(float(ref.statistic))
    assert out["p_value"] == pytest.approx(float(ref.pvalue)) and out["significant"] is True
    assert out["median_difference"] == float(np.median(a[-500:] - b[-500:])) and out["effect_size"] < 0
    res = invoke("compare", ra, rb, "--metric", "time", "--window", "first100", "--json", "--zero-method", "pratt")
    out = json.loads(res.stdout)
    ref = wilcoxon(np.round(a[:100] * 0.12, 4), np.round(b[:100] * 0.12, 4), zero_method="pratt")  # as in the csv
    assert out["n"] == 100 and out["p_value"] == pytest.approx(float(ref.pvalue), rel=1e-6)
    more_a = write_run(ra.parent / "P1-s1", a[::-1], "P1", 1)
    more_b = write_run(ra.parent / "P2-s1", b[::-1], "P2", 1)
    out = json.loads(invoke("compare", ra, rb, "--also-a", more_a, "--also-b", more_b, "--json").stdout)
    ref = wilcoxon(np.r_[a[-500:], a[::-1][-500:]], np.r_[b[-500:], b[::-1][-500:]])
    assert out["n"] == 1000 and out["p_value"] == pytest.approx(float(ref.pvalue))
    table = invoke("compare", ra, rb)
    assert table.exit_code == 0 and "p < 0.001" in table.stdout and "yes" in table.stdout


def test_summary_writes_csv_and_markdown(pair, tmp_path):
    ra, rb, a, _ = pair
    s2 = write_run(tmp_path / "P2-s1", np.full(600, 70), "P2", seed=1, success=np.r_[np.zeros(20, bool), np.ones(580, bool)])
    res = invoke("summary", ra, rb, s2, "-o", tmp_path / "out")
    assert res.exit_code == 0, res.output
    assert "Run summary" in res.stdout and "P2-s1" in res.stdout
    rows = (tmp_path / "out" / "summary.csv").read_text().splitlines()
    assert len(rows) == 1 + 3 * 3 + 3  # (all, main, side) per run, plus the P2 group
    md = (tmp_path / "out" / "summary.md").read_text()
    assert md.count("\n") == 2 + 12 and "all 2 seeds" in md
    head = rows[0].split(",")
    first = dict(zip(head, rows[1].split(",")))
    assert float(first["steps_first100_mean"]) == pytest.approx(a[:100].mean())
    assert first["ep95"] == "100" and first["model"] == "P1"
    s1 = next(dict(zip(head, r.split(","))) for r in rows[1:] if r.startswith("P2,P2-s1,1,all"))
    assert s1["ep95"] == "115" and s1["ep99"] == "119"  # 20 failures first: k - 20 successes at k <= 119


def test_plot_and_motion_commands(tmp_path):
    run = write_run(tmp_path / "P2-s0", np.arange(120) + 10, n_traj=6)
    res = invoke("plot", run, "-o", tmp_path / "fig", "--window", "20")
    assert res.exit_code == 0, res.output
    names = sorted(p.name for p in (tmp_path / "fig").iterdir())
    assert names == ["learning_curves.png", "learning_curves.svg", "success_by_target.png", "success_by_target.svg",
                     "trajectories_P2-s0.png", "trajectories_P2-s0.svg"]
    assert "plain background (config names no phantom)" in res.stderr
    bare = write_run(tmp_path / "bare", np.arange(30) + 5)
    res = invoke("plot", bare, "-o", tmp_path / "fig3", "--window", "10")
    assert res.exit_code == 0 and "Figure 5 skipped" in res.stderr
    assert sorted(p.name for p in (tmp_path / "fig3").iterdir()) == [
        "learning_curves.png", "learning_curves.svg", "success_by_target.png", "success_by_target.svg"]
    res = invoke("motion", run, "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    rows = {(r["zone"], r["command"]): r for r in out["displacement"]}
    # per file: F moves 0 and 12 px, B 1 px, R 4 px, five times each
    assert rows[("all", "F")]["n_0"] == 30 and rows[("all", "F")]["n_>10"] == 30
    assert rows[("all", "B")]["n_1-2"] == 30 and rows[("all", "R")]["n_3-5"] == 30
    waits = {r["command"]: r for r in out["commands_before_move"]}
    # B always moves on the 2nd command after the last move (F 0 px, B); R and F 12 px at once
    assert waits["B"]["n_2"] == 30 and waits["R"]["n_1"] == 30 and waits["F"]["n_1"] == 30
    assert out["censored"] == {"P2": 0}
    res = invoke("motion", run, "--json", "--deadband", "1.5")
    out = json.loads(res.stdout)
    rows = {(r["zone"], r["command"]): r for r in out["displacement"]}
    # the 1 px B move stays under the deadband and shows up with R's 4 px: 5 px, after 3 commands
    assert rows[("all", "B")]["n_0"] == 30 and rows[("all", "R")]["n_3-5"] == 30
    assert {r["command"]: r["n_3"] for r in out["commands_before_move"]} == {"F": 0, "B": 0, "R": 30}
    res = invoke("motion", run, "-o", tmp_path / "mo")
    assert res.exit_code == 0 and "Commands before the tip moves" in res.stdout
    assert sorted(p.name for p in (tmp_path / "mo").iterdir()) == [
        "motion.png", "motion.svg", "motion_commands_before_move.csv", "motion_displacement.csv"]


def _error(res, *fragments):
    assert res.exit_code == 2, res.output
    line = res.stderr.strip()
    assert line.startswith("error: ") and "\n" not in line and "Traceback" not in res.output
    for f in fragments:
        assert f in line, line


def test_every_error_exits_2_with_one_line(pair, tmp_path):
    ra, rb, a, _ = pair
    short = write_run(tmp_path / "short", a[:400], "X")
    _error(invoke("compare", ra, short), "cannot pair episodes", "has 600 episodes", "has 400")
    same = write_run(tmp_path / "same", a, "Y")
    _error(invoke("compare", ra, same, "--window", "last100"), "too few pairs", "0 non-zero differences out of 100 pairs")
    s1, s2 = write_run(tmp_path / "s1", a[:300], "Z"), write_run(tmp_path / "s2", a[:300] + 1, "Z")
    _error(invoke("compare", s1, s2), "window last500 needs 500 episodes but the run has 300", str(s1))
    bad = write_run(tmp_path / "bad", a[:10])
    csv = bad / "episodes.csv"
    csv.write_text(csv.read_text().replace(",max_wall_force_n,", ",force,"))
    _error(invoke("summary", bad), "missing column(s) max_wall_force_n", str(csv))
    _error(invoke("compare", ra, bad), "missing column(s) max_wall_force_n")
    garbage = tmp_path / "garbage.csv"
    garbage.write_bytes(b"\xff\xfe\x00\x81binary\x00junk")
    _error(invoke("summary", garbage), "unreadable episodes table", str(garbage))
    _error(invoke("summary", tmp_path / "missing"), "not found")
    _error(invoke("motion", ra), "no trajectories/episode_NNNNN.npz files")
    _error(invoke("motion", ra, "--deadband", "-1"), "deadband must be >= 0")
    traj = write_run(tmp_path / "traj", a[:10], n_traj=1)
    np.savez(traj / "trajectories" / "episode_00002.npz", tip_px=np.zeros((4, 2)), actions=np.array([0]))
    _error(invoke("motion", traj), "tip_px has shape (4, 2), expected (2, 2)", "episode_00002.npz")
    _error(invoke("summary", ra, "--window", "0"), "window must be >= 1")
    _error(invoke("compare", ra, rb, "--also-a", short), "cannot pair seeds: A has 2 run(s) and B has 1")
    (tmp_path / "afile").write_text("x")
    _error(invoke("summary", ra, "-o", tmp_path / "afile"), "output path exists and is not a folder")
    _error(invoke("plot", ra, "-o", tmp_path / "afile"), "output path exists and is not a folder")
    usage = invoke("compare", ra, rb, "--metric", "speed")
    assert usage.exit_code == 2


def test_module_entry_point_json_and_error(pair):
    ra, rb, _, _ = pair
    env = subprocess_env()
    ok = subprocess.run([sys.executable, "-m", "gwtool", "stats", "compare", str(ra), str(rb), "--json"],
                        capture_output=True, text=True, env=env, timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["n"] == 500
    bad = subprocess.run([sys.executable, "-m", "gwtool", "stats", "compare", str(ra), str(ra), "--json"],
                         capture_output=True, text=True, env=env, timeout=120)
    assert bad.returncode == 2 and bad.stderr.strip().startswith("error:") and "too few pairs" in bad.stderr
