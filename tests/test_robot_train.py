"""Training and evaluating the real agent through the virtual robot: protocol, camera frames, tracker and
env in the loop, a few episodes and a handful of updates (gwtool.train with small settings)."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import torch

try:
    from gwtool.rodsim import Wire  # noqa: F401
except ImportError:
    pytest.skip("rodsim is not built", allow_module_level=True)

from gwtool.phantom.cache import load_cached  # noqa: E402
from gwtool.robot.log import read_log  # noqa: E402
from gwtool.robot.virtual import VirtualRobot  # noqa: E402
from gwtool.train.config import TaskConfig  # noqa: E402
from gwtool.train.evaluate import evaluate  # noqa: E402
from gwtool.train.loop import train  # noqa: E402
from gwtool.train.presets import compose_config  # noqa: E402

pytestmark = pytest.mark.slow
torch.set_num_threads(1)
AGENT = {"buffer_size": 2000, "hidden": 32, "batch_size": 8, "precision": "fp32"}
MAX_STEPS = 20


def test_train_and_evaluate_through_the_virtual_robot(tmp_path):
    phantom = load_cached("lad2d")
    log = tmp_path / "robot_log.csv"
    with VirtualRobot(phantom, seed=0) as robot:
        task = {"phantom": "lad2d", "stage": "proximal", "backend": robot.url}
        cfg = compose_config("P2", {**task, "robot": {"log": str(log), "safety": {"max_commands_per_s": 1000}},
                                    "agent": AGENT, "trajectory_every": 1},
                             episodes=3, max_steps=MAX_STEPS, fill_steps=24, seed=3)
        result = train(cfg, tmp_path / "run", progress=False)
        c = result.counters
        assert c.episode == 3 and c.fill_steps == 24
        with open(tmp_path / "run" / "episodes.csv", newline="") as fh:
            rows = list(csv.DictReader(fh))
        assert len(rows) == 3
        steps = sum(int(r["steps"]) for r in rows)
        assert all(1 <= int(r["steps"]) <= MAX_STEPS for r in rows)
        assert all(r["terminal_reason"] in ("goal", "terminal_signal", "max_steps", "truncated") for r in rows)
        # Updates happened (one per 4 agent steps after the fill), through frames from the robot's camera.
        assert c.train_steps == steps and c.updates == steps // 4 and c.updates >= 3
        moves_training = robot.commands
        assert moves_training >= 24 + steps  # fill and episodes, plus the resets' initial motion
        summary = evaluate(tmp_path / "run" / "model.pt", tmp_path / "eval",
                           TaskConfig(**task, seed=1, max_steps=MAX_STEPS, robot={"safety": {"max_commands_per_s": 1000}}),
                           episodes=2, progress=False)
        assert summary.episodes == 2 and robot.commands > moves_training
    # Every command of training reached the log with the tip the camera saw.
    robot_log = read_log(log)
    commands = [r for r in robot_log.rows if r.command]
    assert len(commands) == moves_training and all(r.status == "ok" for r in robot_log.rows)
    tips = np.array([[r.tip_x_px, r.tip_y_px] for r in robot_log.rows])
    assert np.all(np.isfinite(tips)) and len(robot_log.episodes()) >= 3
