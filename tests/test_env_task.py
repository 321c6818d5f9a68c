"""Task logic on constructed geometry: subgoals, goal, terminal signals, the paper's rewards, roller reversal."""

import numpy as np
import pytest

from gwtool.env.actions import BACKWARD, FORWARD, ROTATE, RollerDrive
from gwtool.env.config import EnvConfig
from gwtool.env.task import TaskSpec, TaskTracker
from gwtool.errors import GwtoolError


def _spec():
    # A straight path along y = 50 from x = 0 to the goal at x = 100; subgoals every 20 px; one terminal
    # signal at the entrance of a side branch at (40, 70).
    return TaskSpec(
        name="t",
        goal_px=np.array([100.0, 50.0]),
        subgoals_px=np.array([[20.0, 50.0], [40.0, 50.0], [60.0, 50.0], [80.0, 50.0]]),
        terminals_px=np.array([[40.0, 70.0]]),
        goal_radius_px=4.0,
        subgoal_radius_px=4.0,
        terminal_radius_px=5.0,
        path_px=np.array([[0.0, 50.0], [100.0, 50.0]]),
    )


def test_step_penalty_far_from_everything():
    tr = TaskTracker(_spec())
    out = tr.update([10.0, 50.0])
    assert out.reward == pytest.approx(-0.001)
    assert not out.terminated and out.new_subgoals == 0 and out.reason == ""


def test_subgoal_reached_once_gives_zero_then_penalty_again():
    tr = TaskTracker(_spec())
    out = tr.update([21.0, 52.0])  # 2.2 px from subgoal 0 (radius 4)
    assert out.reward == 0.0 and out.new_subgoals == 1 and not out.terminated
    assert tr.subgoals_reached == 1
    assert len(tr.remaining_subgoals_px) == 3
    again = tr.update([21.0, 52.0])
    assert again.reward == pytest.approx(-0.001) and again.new_subgoals == 0


def test_subgoal_just_outside_radius_not_reached():
    tr = TaskTracker(_spec())
    assert tr.update([20.0, 54.5]).new_subgoals == 0


def test_reaching_a_later_subgoal_retires_the_earlier_ones():
    tr = TaskTracker(_spec())
    out = tr.update([60.0, 50.0])
    assert out.new_subgoals == 3 and tr.subgoals_reached == 3
    np.testing.assert_allclose(tr.remaining_subgoals_px, [[80.0, 50.0]])


def test_goal_terminates_with_success_and_zero_reward():
    tr = TaskTracker(_spec())
    out = tr.update([97.0, 51.0])
    assert out.goal and out.terminated and out.reason == "goal" and out.reward == 0.0


def test_terminal_signal_ends_with_minus_half():
    tr = TaskTracker(_spec())
    out = tr.update([41.0, 66.0])  # 4.1 px from the terminal (radius 5)
    assert out.terminal and out.terminated and not out.goal
    assert out.reason == "terminal_signal" and out.reward == pytest.approx(-0.5)


def test_reward_sum_of_a_scripted_tip_track():
    # 100 steps along the path, 1 px per step from x = 1 to x = 100: the 4 subgoals are first reached at
    # x = 16, 36, 56, 76 (radius 4) and the goal at x = 96; the other 95 steps cost -0.001 each.
    tr = TaskTracker(_spec())
    total, steps = 0.0, 0
    for x in range(1, 101):
        out = tr.update([float(x), 50.0])
        total += out.reward
        steps += 1
        if out.terminated:
            break
    assert out.goal and steps == 96
    assert total == pytest.approx(-0.001 * (96 - 5))


def test_reset_forgets_reached_subgoals():
    tr = TaskTracker(_spec())
    tr.update([40.0, 50.0])
    tr.reset()
    assert tr.subgoals_reached == 0 and len(tr.remaining_subgoals_px) == 4


def test_config_radius_overrides_the_targets():
    class T:
        position_px = (10.0, 10.0)
        subgoals_px = [(5.0, 5.0)]
        terminals_px = np.zeros((0, 2))
        path_px = [(0.0, 0.0), (10.0, 10.0)]
        goal_radius_px = 4.0
        subgoal_radius_px = 4.0
        terminal_radius_px = 4.0

    spec = TaskSpec.from_target("x", T(), EnvConfig(goal_radius_px=7.5))
    assert spec.goal_radius_px == 7.5 and spec.subgoal_radius_px == 4.0
    assert spec.terminals_px.shape == (0, 2)
    assert TaskTracker(spec).update([10.0, 3.0]).goal  # 7 px away: inside 7.5


def test_rotation_keeps_sign_until_the_roller_limit_then_reverses():
    drive = RollerDrive(advance_mm=0.4, rotate_deg=33.0, max_roller_deg=100.0)
    angles = []
    for _ in range(10):
        adv, rot = drive.command(ROTATE)
        assert adv == 0.0
        angles.append(drive.roller_deg)
    # +33, +66, +99 then 132 > 100 reverses: 66, 33, 0, -33, -66, -99, then back up: -66
    assert angles == pytest.approx([33, 66, 99, 66, 33, 0, -33, -66, -99, -66])
    assert drive.command(FORWARD) == (0.4, 0.0) and drive.command(BACKWARD) == (-0.4, 0.0)
    assert drive.roller_mm == pytest.approx(0.0)
    with pytest.raises(ValueError):
        drive.command(3)


def test_rotation_at_exactly_the_limit_does_not_reverse_early():
    drive = RollerDrive(rotate_deg=33.0, max_roller_deg=99.0)
    assert [drive.command(ROTATE)[1] for _ in range(4)] == [33.0, 33.0, 33.0, -33.0]


def test_env_config_validation_names_the_problem():
    with pytest.raises(ValueError, match="advance_mm"):
        EnvConfig(advance_mm=0.0)
    with pytest.raises(GwtoolError, match="unknown environment setting.*bogus"):
        EnvConfig.from_mapping({"bogus": 1}, "run.yaml")
    with pytest.raises(GwtoolError, match="run.yaml.*max_steps"):
        EnvConfig.from_mapping({"max_steps": 0}, "run.yaml")
    cfg = EnvConfig()
    assert (cfg.advance_mm, cfg.rotate_deg, cfg.max_steps, cfg.step_reward, cfg.terminal_reward) == (0.4, 33.0, 500, -0.001, -0.5)
