"""GuidewireEnv on the virtual robot: the whole real path (protocol, camera frames, registration, tip tracker,
env) against the simulator it hides, the safety stops, the robot log, and the lab's CLI checks."""

from __future__ import annotations

import socket
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np
import pytest
from typer.testing import CliRunner

from gwtool.errors import GwtoolError

try:
    from gwtool.rodsim import Wire  # noqa: F401
except ImportError:
    pytest.skip("rodsim is not built", allow_module_level=True)

from conftest import subprocess_env  # noqa: E402
from gwtool.cli.main import app  # noqa: E402
from gwtool.env import ENV_ID, GuidewireEnv  # noqa: E402
from gwtool.phantom.cache import load_cached  # noqa: E402
from gwtool.robot import protocol as P  # noqa: E402
from gwtool.robot.log import read_log  # noqa: E402
from gwtool.robot.safety import SafetyConfig, SafetyGuard  # noqa: E402
from gwtool.robot.virtual import VirtualRobot, VirtualRobotConfig  # noqa: E402


@pytest.fixture(scope="module")
def phantom():
    return load_cached("lad2d")


@pytest.fixture()
def robot(phantom):
    with VirtualRobot(phantom, seed=0) as r:
        yield r


ACTIONS = [0, 0, 0, 0, 2] * 12


def test_robot_env_tracks_the_simulator_it_drives(robot, tmp_path):
    """Same seed, same actions: the robot env and the simulator env move the same wire; the robot env sees
    it through the camera within tracker error and scores it with the same task code."""
    log = tmp_path / "robot_log.csv"
    env = gym.make(ENV_ID, phantom="lad2d", stage=None, targets="med-main", seed=0, backend=robot.url,
                   robot={"log": str(log), "safety": {"max_commands_per_s": 1000}})
    sim = GuidewireEnv(phantom="lad2d", stage=None, targets="med-main", seed=0)
    try:
        obs, info = env.reset(seed=5)
        sim_obs, sim_info = sim.reset(seed=5)
        assert obs.shape == (4, 84, 84) and obs.dtype == np.uint8 and env.observation_space.contains(obs)
        n_init = len(read_log(log).rows) - 1
        errs, rewards = [], []
        for k, a in enumerate(ACTIONS):
            obs, r, term, trunc, info = env.step(a)
            _, sr, sterm, strunc, sinfo = sim.step(a)
            # The virtual robot's wire is the simulator's, command for command (bit-identical).
            assert np.array_equal(robot.truth_tip_px(), sinfo["tip_px"])
            errs.append(np.hypot(*(info["tip_px"] - sinfo["tip_px"])))
            rewards.append((r, sr))
            assert r in (-0.001, 0.0, -0.5) and info["goal"] == "med-main" and info["steps"] == k + 1
            if term or trunc or sterm or strunc:
                break
        errs = np.asarray(errs)
        print(f"robot env vs simulator: {len(errs)} steps, tip error p50 {np.median(errs):.2f} max {errs.max():.2f} px")
        # Measured on the whole wire 1.22 / 4.72 (deadband 1 px, ORB registration); the largest errors are at
        # the first steps, the tip still beside the catheter's end at the ostium.
        assert np.median(errs) < 1.8 and errs.max() < 6.0
        # Subgoal rewards agree except where the tracker error straddles a subgoal's radius.
        agree = np.mean([a == b for a, b in rewards])
        assert agree >= 0.9
        assert abs(info["subgoals_reached"] - sinfo["subgoals_reached"]) <= 1
        assert info["max_wall_force"] == pytest.approx(sinfo["max_wall_force"])  # the robot reports the drive force
    finally:
        env.close()
    rows = read_log(log).rows
    assert rows[0].step == 0 and rows[0].phase == "start"
    assert [r.phase for r in rows[1:]] == ["init"] * n_init + ["agent"] * len(errs)
    assert "".join(r.command for r in rows[1 + n_init:]) == "".join("FBR"[a] for a in ACTIONS[:len(errs)])
    assert all(r.status == "ok" for r in rows)
    assert np.allclose([rows[-1].tip_x_px, rows[-1].tip_y_px], info["tip_px"], atol=1e-3)
    assert read_log(log).meta.deadband_px == 1.0 and read_log(log).meta.mm_per_px == 0.25


def test_safety_stop_at_the_insertion_limit(robot, tmp_path):
    env = GuidewireEnv(phantom="lad2d", seed=0, backend=robot.url,
                       robot={"safety": {"max_inserted_mm": 2.0, "max_commands_per_s": 1000}, "log": str(tmp_path / "l.csv")})
    try:
        env.reset(seed=0, options={"initial_motion": False})
        for k in range(10):
            _, r, term, trunc, info = env.step(0)
            if trunc:
                break
        assert info["terminal_reason"] == "safety_stop" and k == 5  # 5 x 0.4 mm reach the limit, the 6th is refused
        assert robot.stopped and robot.inserted_mm == pytest.approx(2.0)
        assert "max_inserted_mm" in env.backend.detail
        assert read_log(tmp_path / "l.csv").rows[-1].status == "safety_stop"
        env.reset(seed=1)  # RESET clears the stop
        assert not robot.stopped
        _, _, _, trunc, info = env.step(2)
        assert not trunc
    finally:
        env.close()


def test_robot_refusal_and_tracker_loss_end_the_episode(phantom, tmp_path):
    with VirtualRobot(phantom, seed=0, config=VirtualRobotConfig(travel_mm=(-20.0, 1.0))) as robot:
        env = GuidewireEnv(phantom="lad2d", seed=0, backend=robot.url, robot={"safety": {"max_commands_per_s": 1000}})
        env.reset(seed=0, options={"initial_motion": False})
        reasons = [env.step(0)[4]["terminal_reason"] for _ in range(3)]
        assert reasons == ["", "", "robot_error"] and "travel limit" in env.backend.detail and robot.stopped
        env.close()
    with VirtualRobot(phantom, seed=0) as robot:
        env = GuidewireEnv(phantom="lad2d", stage=None, targets="med-main", seed=0, backend=robot.url,
                           robot={"safety": {"max_commands_per_s": 1000}})
        env.reset(seed=0)
        for _ in range(40):
            env.step(0)
        background = robot.camera.render(robot.camera._catheter_px, 1.0, seed=3)  # the wire vanished from view
        robot.render = lambda: background
        _, r, term, trunc, info = env.step(0)
        assert trunc and not term and info["terminal_reason"] == "tracker_lost" and robot.stopped
        assert env.backend.detail == "no wire in the lumen"
        env.close()


def test_silent_robot_and_robot_only_limits(phantom):
    silent = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    silent.bind(("127.0.0.1", 0))
    try:
        with pytest.raises(GwtoolError, match="did not answer STATUS"):
            GuidewireEnv(phantom="lad2d", backend=f"robot://127.0.0.1:{silent.getsockname()[1]}",
                         robot={"timeout_s": 0.05, "retries": 1})
    finally:
        silent.close()
    with pytest.raises(GwtoolError, match="unknown backend"):
        GuidewireEnv(phantom="lad2d", backend="carla://x")
    with pytest.raises(GwtoolError, match="only to a robot backend"):
        GuidewireEnv(phantom="lad2d", camera="0")
    with pytest.raises(GwtoolError, match="robot settings: invalid field safety.max_commands_per_s"):
        GuidewireEnv(phantom="lad2d", backend="robot://127.0.0.1:9", robot={"safety": {"max_commands_per_s": 0}})
    with VirtualRobot(phantom, seed=0) as robot:
        env = GuidewireEnv(phantom="lad2d", seed=0, backend=robot.url)
        env.reset(seed=0)
        with pytest.raises(GwtoolError, match="scripted expert"):
            env.expert_action()
        env.close()


def test_safety_guard_paces_commands():
    now = [0.0]
    slept = []

    def sleep(s):
        slept.append(s)
        now[0] += s

    g = SafetyGuard(SafetyConfig(max_commands_per_s=10.0), clock=lambda: now[0], sleep=sleep)
    assert g.pace() == 0.0
    now[0] += 0.03
    assert g.pace() == pytest.approx(0.07)
    now[0] += 0.5
    assert g.pace() == 0.0 and slept == [pytest.approx(0.07)]
    assert g.refusal(0.4, 149.7) and not g.refusal(0.4, 149.6) and g.refusal(-0.4, -4.8) and not g.refusal(-0.4, 0.0)
    with pytest.raises(ValueError):
        SafetyConfig(min_inserted_mm=-1, max_inserted_mm=-2)


def test_lab_cli_checks(robot, tmp_path):
    runner = CliRunner()
    res = runner.invoke(app, ["robot", "ping", robot.url, "--count", "3"])
    assert res.exit_code == 0 and "3 replies" in res.output and "clamped" in res.output
    res = runner.invoke(app, ["robot", "command", robot.url, "advance", "0.4"])
    assert res.exit_code == 0 and "1 moves, inserted 0.40 mm" in res.output
    res = runner.invoke(app, ["robot", "command", robot.url, "advance", "40"])
    assert res.exit_code == 2 and "refused ADVANCE 40: value out of range" in res.output
    res = runner.invoke(app, ["robot", "command", robot.url, "jump"])
    assert res.exit_code == 2 and "unknown command" in res.output
    res = runner.invoke(app, ["robot", "command", robot.url, "reset"])
    assert res.exit_code == 0
    reg = tmp_path / "registration.yaml"
    res = runner.invoke(app, ["camera", "register", "--robot", robot.url, "-o", str(reg)])
    assert res.exit_code == 0, res.output
    assert reg.is_file() and reg.with_suffix(".png").is_file() and "registered orb" in res.output
    import cv2

    cv2.imwrite(str(tmp_path / "background.png"), robot.render())  # after the reset: the wire in the catheter
    for k in range(25):  # move the wire into the vessel (requests straight into the robot's handler)
        robot.handle(P.encode(P.Request(P.Kind.ADVANCE, 1000 + k, 0.4)))
    res = runner.invoke(app, ["camera", "track", str(reg), "--robot", robot.url, "-o", str(tmp_path / "track"), "--frames", "2",
                                 "--background", str(tmp_path / "background.png")])
    assert res.exit_code == 0, res.output
    tips = (tmp_path / "track" / "tips.csv").read_text().splitlines()
    assert len(tips) == 3 and tips[-1].startswith("2,1,")
    x, y = map(float, tips[-1].split(",")[2:4])
    assert np.hypot(x - robot.truth_tip_px()[0], y - robot.truth_tip_px()[1]) < 3.0
    assert (tmp_path / "track" / "window.png").is_file()
    # The registration file drives the env too.
    env = GuidewireEnv(phantom="lad2d", seed=0, backend=robot.url, robot={"registration": str(reg)})
    env.reset(seed=0)
    env.close()
    res = runner.invoke(app, ["camera", "track", str(reg), "--phantom", "rca3d", "--robot", robot.url])
    assert res.exit_code == 2 and "registration is for phantom 'lad2d'" in res.output
    log = tmp_path / "x.csv"
    log.write_text("episode,step,command,tip_x_px,tip_y_px\n1,0,,1,2\n")
    res = runner.invoke(app, ["robot", "log", str(log)])
    assert res.exit_code == 2 and "sidecar" in res.output


def test_robot_sim_command_serves_until_its_time_is_up(tmp_path):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    proc = subprocess.Popen([sys.executable, "-m", "gwtool", "robot", "sim", "--port", str(port), "--seconds", "60"],
                            env=subprocess_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        from gwtool.robot.client import RobotClient

        deadline = time.monotonic() + 60
        client = RobotClient(f"robot://127.0.0.1:{port}", timeout_s=0.3, retries=0)
        while True:
            try:
                st = client.advance(0.4)
                break
            except GwtoolError:
                assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read() if proc.poll() else "slow"
        assert st.commands == 1
        client.close()
    finally:
        proc.terminate()
        out, err = proc.communicate(timeout=30)
    assert "virtual robot on robot://127.0.0.1" in out
