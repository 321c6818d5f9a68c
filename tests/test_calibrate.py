"""gwtool calibrate: the loss on known counts, the two inputs through the one tracker emulation, set-up
field bounds, common random numbers, identifiability at known set-up values, and Ctrl-C + --resume."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import subprocess_env

from gwtool.calibrate.loss import Row, tv_distance, weighted_tv
from gwtool.calibrate.parameters import InvalidCandidate, apply_values, field_at
from gwtool.calibrate.targets import load_target
from gwtool.robot.log import LogMeta, RobotLogWriter
from gwtool.stats.motion import MotionStats, motion_stats
from gwtool.stats.motion_file import read_motion_file, to_json
from gwtool.runs import Trajectory

FULL = os.environ.get("GWTOOL_FULL") == "1"


def test_tv_distance_and_weights():
    assert tv_distance([10, 0, 0], [5, 5, 0]) == pytest.approx(0.5)
    assert tv_distance([1, 3], [2, 6]) == pytest.approx(0.0)
    assert tv_distance([4, 0], [0, 0]) == 1.0  # the simulation never got there
    assert tv_distance([0, 0], [3, 1]) == 0.0
    a = Row("displacement", "all", "F", ("a", "b"), np.array([30, 0]), np.array([0, 5]), 1.0)  # TV 1, n 30
    b = Row("displacement", "all", "R", ("a", "b"), np.array([5, 5]), np.array([5, 5]), 1.0)  # TV 0, n 10
    w = Row("commands_before_move", "all", "F", ("a", "b"), np.array([10, 0]), np.array([5, 5]), 2.0)  # TV .5
    assert weighted_tv([a, b]) == pytest.approx(30 / 40)
    assert weighted_tv([a, b, w]) == pytest.approx((30 + 0 + 2 * 10 * 0.5) / (30 + 10 + 20))


def _trajectories():
    rng = np.random.default_rng(3)
    out = []
    for k in range(3):
        steps = rng.choice([0.0, 0.4, 1.5, 4.0, 12.0], size=(40, 1)) * rng.normal(size=(40, 2))
        tip = np.vstack([[100.0, 100.0], 100.0 + np.cumsum(steps, axis=0)])
        zone = np.where(np.arange(41) < 20, "proximal", "medial")
        out.append(Trajectory(k + 1, tip, rng.choice(3, size=40, p=[0.7, 0.1, 0.2]).astype(np.int64), "", zone, None))
    return out


def _same(a: MotionStats, b: MotionStats) -> None:
    assert a.displacement.keys() == b.displacement.keys()
    for z in a.displacement:
        for c in "FBR":
            np.testing.assert_array_equal(a.displacement[z][c], b.displacement[z][c])
    for c in "FBR":
        np.testing.assert_array_equal(a.waits[c], b.waits[c])
    assert (a.censored, a.episodes, a.steps) == (b.censored, b.episodes, b.steps)


def test_motion_file_round_trip(tmp_path):
    st = MotionStats(deadband=1.0, mm_per_px=0.25)
    for t in _trajectories():
        st.add(t)
    path = tmp_path / "motion.json"
    path.write_text(json.dumps(to_json({"P2": st}, 1.0)))
    f = read_motion_file(path)
    assert f.models() == ["P2"] and f.mm_per_px == 0.25
    _same(f.stats("P2"), st)
    target = load_target(path)
    assert target.kind == "motion-file" and target.zoned and target.episodes is None
    assert target.command_mix().sum() == pytest.approx(1.0)


def test_robot_log_counts_like_stats_motion(tmp_path):
    """A robot log and the same tips as trajectories give the same table (one tracker emulation)."""
    trajs = _trajectories()
    writer = RobotLogWriter(tmp_path / "log.csv", LogMeta(mm_per_px=0.25, deadband_px=1.5))
    for t in trajs:
        writer.start_episode()
        for k, (p, z) in enumerate(zip(t.tip_px, t.zone)):
            writer.row(k, "" if k == 0 else "FBR"[t.actions[k - 1]], np.round(p, 3), zone=str(z))
    writer.close()
    target = load_target(tmp_path / "log.csv")
    rounded = [Trajectory(t.episode, np.round(t.tip_px, 3), t.actions, "", t.zone, None) for t in trajs]
    _same(target.stats, motion_stats(rounded, deadband=1.5))
    assert target.kind == "robot-log" and target.zoned and len(target.episodes) == 3
    assert target.stats.displacement["medial"]["F"].sum() > 0


def test_parameter_paths_and_bounds_come_from_the_setup_model():
    from gwtool.rodsim.setup import Setup

    base = Setup.default()
    assert field_at(base, "drive.rollers.normal_force_n") == (base.drive.rollers.normal_force_n, {"ge": 0.0, "le": 100.0})
    assert field_at(base, "catheter.mu_k") == (base.catheter.mu_k, {"ge": 0.0, "le": 2.0})
    assert field_at(base, "phantom.depth_mm") == (None, {"gt": 0.0, "le": 50.0})
    moved = apply_values(base, {"catheter.mu_k": 0.05, "drive.rollers.normal_force_n": 3.0})
    assert (moved.catheter.mu_k, moved.drive.rollers.normal_force_n) == (0.05, 3.0)
    assert moved.catheter.mu_s == base.catheter.mu_s and isinstance(moved, Setup)
    with pytest.raises(InvalidCandidate, match="mu_k .* must not exceed mu_s"):
        apply_values(base, {"catheter.mu_k": base.catheter.mu_s + 0.01})
    radius = base.catheter.segments[1].radius_mm  # list items by index
    assert field_at(base, "catheter.segments.1.radius_mm") == (radius, {"ge": 2.0, "le": 10_000.0})
    bent = apply_values(base, {"catheter.segments.1.radius_mm": radius + 1.0})
    assert bent.catheter.segments[1].radius_mm == radius + 1.0 and bent.catheter.segments[0] == base.catheter.segments[0]


# ---- the simulator at known set-up values ----------------------------------------------------------
def _recovery_case(tmp_path, truth: dict, free: dict, episodes: int, steps: int):
    """A robot log simulated at `truth` (the base set-up otherwise) and a calibration file freeing `free`."""
    from gwtool.calibrate.synthetic import mixed_commands, write_simulated_log
    from gwtool.phantom.cache import load_cached
    from gwtool.rodsim.setup import Setup

    ph = load_cached("lad2d")
    write_simulated_log(tmp_path / "log.csv", ph, apply_values(Setup.default(), truth),
                        mixed_commands(episodes, steps, seed=7), deadband_px=1.0)
    lines = [f"  {k}: {{low: {lo}, high: {hi}, start: {s}}}" for k, (lo, hi, s) in free.items()]
    (tmp_path / "cal.yaml").write_text("setup: bench_jl35\nparameters:\n" + "\n".join(lines) + "\n")
    return tmp_path / "log.csv", tmp_path / "cal.yaml"


def test_common_random_numbers(tmp_path):
    """Every candidate runs the same script: one candidate twice gives identical counts, another differs."""
    from gwtool.calibrate.job import Job, prepare

    log, cal = _recovery_case(tmp_path, {}, {"phantom.depth_mm": (1.5, 5.0, 3.0)}, 1, 25)
    p = prepare(Job(str(cal), str(log)))
    assert p.script.commands == 25 and p.target.stats.steps == 25
    a = p.evaluator.simulate(p.calibration.candidate({"phantom.depth_mm": 3.0}))
    b = p.evaluator.simulate(p.calibration.candidate({"phantom.depth_mm": 3.0}))
    _same(a.stats, b.stats)
    assert a.commands == 25 and a.loss == b.loss


# Identifiability: the values, the fit's start and its tolerances. CI runs a short log; GWTOOL_FULL=1
# and benchmarks/calibrate_recovery.py the full size.
TRUTH = {"phantom.depth_mm": 2.2}
FREE = {"phantom.depth_mm": (1.5, 5.0, 3.0)}
TOLERANCE = {"phantom.depth_mm": 0.35}


def quantum(rows) -> float:
    """The count-weighted TV of one command counted in another bin: 1 / sum_rows(w n) (a move that appears or
    vanishes also shifts a commands-before-move row, so one command costs one to three quanta)."""
    return 1.0 / sum(r.weight * float(np.sum(r.target)) for r in rows)


@pytest.fixture(scope="module")
def recovery(tmp_path_factory):
    """The CI-size identifiability case fitted once (one worker: deterministic given the search seed):
    (folder, the evaluation at the true values, the calibration's result)."""
    from gwtool.calibrate.job import Job, prepare
    from gwtool.calibrate.run import calibrate

    tmp = tmp_path_factory.mktemp("recovery")
    episodes, steps, trials = (6, 150, 40) if FULL else (2, 60, 12)
    log, cal = _recovery_case(tmp, TRUTH, FREE, episodes, steps)
    p = prepare(Job(str(cal), str(log)))
    at_truth = p.evaluator.simulate(p.calibration.candidate(TRUTH))
    return tmp, at_truth, calibrate(log, cal, tmp / "out", trials=trials, workers=1, progress=False), trials


@pytest.mark.slow
def test_identifiability_recovers_known_setup(recovery):
    """At the true values the simulation reproduces the log exactly (TV 0: same script, same start, one
    tracker emulation), so the TV has no floor above 0; it is quantised in steps of 1/sum(w n)."""
    _, at_truth, res, trials = recovery
    assert at_truth.tv == 0.0 and at_truth.sim_errors == 0
    rep = res.report
    for p in rep["parameters"]:
        assert abs(p["calibrated"] - TRUTH[p["path"]]) <= TOLERANCE[p["path"]], rep["parameters"]
    q = quantum(at_truth.rows)
    assert rep["tv"]["before"] >= 5 * q  # the start is several commands' worth away
    assert rep["tv"]["after"] <= 0.25 * rep["tv"]["before"], (rep["tv"], q)
    assert rep["trials"]["completed"] >= trials
    names = sorted(p.name for p in res.out.iterdir())
    assert names == ["calibrated_setup.yaml", "report.json", "report.md", "report.png", "study.db"]
    assert json.loads((res.out / "report.json").read_text())["tv"] == rep["tv"]
    assert "| displacement | proximal | F |" in (res.out / "report.md").read_text()


@pytest.mark.slow
def test_calibrated_setup_is_accepted_by_train_eval_demo_and_navigate(recovery, tmp_path):
    """The set-up file the calibration wrote drives `gwtool navigate --setup`, and train's run config
    (env.setup), eval's and demo's --setup build their simulator from it."""
    from typer.testing import CliRunner

    from gwtool.cli.main import app
    from gwtool.env.env import GuidewireEnv
    from gwtool.rodsim.setup import Setup
    from gwtool.train.config import RunConfig, TaskConfig, validate_config
    from gwtool.train.envs import make_env

    _, _, res, _ = recovery
    path = res.out / "calibrated_setup.yaml"
    depth = res.report["parameters"][0]["calibrated"]
    fitted = Setup.from_yaml(path)
    assert fitted == Setup.default().replace(**{"phantom.depth_mm": depth, "name": "bench_jl35_calibrated"})
    for kind in (RunConfig, TaskConfig):  # train's --config, eval's --setup
        env = make_env(validate_config({"stage": "proximal", "env": {"setup": str(path)}}, kind=kind))
        assert env.unwrapped.backend.setup == fitted
        env.close()
    demo_env = GuidewireEnv(phantom="lad2d", stage=None, targets="prox-main", setup=str(path))  # demo's --setup
    assert demo_env.backend.setup == fitted
    demo_env.close()
    run = CliRunner().invoke(app, ["navigate", "--target", "prox-main", "--setup", str(path), "-o", str(tmp_path / "nav")])
    assert run.exit_code == 0, run.output
    summary = json.loads((tmp_path / "nav" / "summary.json").read_text())
    assert summary["sim_errors"] == 0 and len(summary["targets"]) == 1


@pytest.mark.slow
def test_interrupt_keeps_trials_and_resume_continues(tmp_path):
    """Ctrl-C (SIGINT to the process group, as a terminal sends it), twice, keeps the finished trials with
    no traceback; --resume continues the same study to the asked number of completed trials."""
    import optuna

    log, cal = _recovery_case(tmp_path, {}, {"phantom.depth_mm": (1.5, 5.0, 3.0)}, 1, 20)
    env = subprocess_env(COLUMNS="200")  # the gwtool this session imported (a wheel in CI, a dev tree here)
    argv = [sys.executable, "-m", "gwtool", "calibrate", str(log), "--params", str(cal), "-o", str(tmp_path / "out"),
            "--trials", "8", "--workers", "2"]
    proc = subprocess.Popen(argv, env=env, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    db = tmp_path / "out" / "study.db"

    def done() -> int:
        if not db.exists():
            return 0
        try:
            st = optuna.load_study(study_name="calibrate", storage=f"sqlite:///{db}")
            return sum(t.state == optuna.trial.TrialState.COMPLETE for t in st.trials)
        except Exception:  # noqa: BLE001 - the study is being created
            return 0

    deadline = time.time() + 300
    while done() < 2 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.5)
    assert proc.poll() is None, proc.communicate()[1][-2000:]  # still running when two trials are in
    os.killpg(proc.pid, signal.SIGINT)
    time.sleep(0.5)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGINT)  # an impatient second Ctrl-C: still a clean stop, nothing lost
    out, err = proc.communicate(timeout=120)
    kept = done()
    assert proc.returncode == 130, err
    assert "--resume" in err and "Traceback" not in err, err
    assert 2 <= kept < 8
    assert not (tmp_path / "out" / "calibrated_setup.yaml").exists()
    res = subprocess.run(argv + ["--resume"], env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert done() >= 8 and (tmp_path / "out" / "calibrated_setup.yaml").exists()
    st = optuna.load_study(study_name="calibrate", storage=f"sqlite:///{db}")
    starts = [t for t in st.trials if t.user_attrs.get("role") == "start"]
    assert len(starts) == 1 and starts[0].number == 0  # the same study, continued


def test_a_study_resumes_only_with_the_same_inputs(tmp_path):
    """The resume fingerprint covers the calibration file, its base set-up file, the log and its sidecar."""
    from gwtool.calibrate.job import Job
    from gwtool.rodsim.setup import SETUPS_DIR

    base = (SETUPS_DIR / "bench_jl35.yaml").read_text()
    (tmp_path / "base.yaml").write_text(base)
    (tmp_path / "cal.yaml").write_text("setup: base.yaml\nparameters:\n  phantom.depth_mm: {low: 1.5, high: 5.0, start: 3.0}\n")
    (tmp_path / "log.csv").write_text("episode,step,command,tip_x_px,tip_y_px\n")
    (tmp_path / "log.json").write_text('{"mm_per_px": 0.17}')
    job = Job(str(tmp_path / "cal.yaml"), str(tmp_path / "log.csv"))
    first = job.fingerprint()
    assert job.fingerprint() == first
    (tmp_path / "log.json").write_text('{"mm_per_px": 0.2}')
    second = job.fingerprint()
    assert second != first
    (tmp_path / "base.yaml").write_text(base.replace("mu_s: 0.10", "mu_s: 0.12", 1))
    assert job.fingerprint() not in (first, second)


def test_a_new_study_appears_whole(tmp_path, monkeypatch):
    """The study is built beside OUT/study.db and renamed into place: a reader polling study.db (a dashboard,
    a script) never meets a half-made schema, whose CREATE TABLE race stopped the search; a failed creation
    leaves nothing behind."""
    import optuna

    from gwtool.calibrate import search
    from gwtool.calibrate.job import Job, prepare

    log, cal = _recovery_case(tmp_path, {}, {"phantom.depth_mm": (1.5, 5.0, 3.0)}, 1, 5)
    job = Job(str(cal), str(log))
    prepared = prepare(job)
    db = tmp_path / "out" / "study.db"
    db.parent.mkdir()
    made = optuna.create_study
    seen = []

    def create_study(**kw):
        seen.append(db.exists())
        return made(**kw)

    monkeypatch.setattr(search.optuna, "create_study", create_study)
    study = search.open_study(job, prepared, db, False)
    assert seen == [False] and db.exists()
    assert [p.name for p in db.parent.iterdir()] == ["study.db"]
    again = optuna.load_study(study_name=search.STUDY, storage=f"sqlite:///{db}")
    assert again.user_attrs["parameters"] == ["phantom.depth_mm"] and len(study.trials) == 1

    def broken(**kw):
        raise RuntimeError("disk full")

    monkeypatch.setattr(search.optuna, "create_study", broken)
    other = tmp_path / "other" / "study.db"
    other.parent.mkdir()
    with pytest.raises(RuntimeError, match="disk full"):
        search.open_study(job, prepared, other, False)
    assert list(other.parent.iterdir()) == []
