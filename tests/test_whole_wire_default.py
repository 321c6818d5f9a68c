"""Every entry point that simulates builds the whole wire (rollers, valve, catheter) by default:
the environment, the recorder, scripted demonstrations, training, experiment runs and the virtual
robot (issue 12). A whole wire is held by its grips (the rollers first) and has far more nodes than
the 200 mm distal model."""

from __future__ import annotations

import functools

import pytest

import gwtool.demo.script as script
from gwtool.env import GuidewireEnv
from gwtool.phantom.cache import load_cached as load_phantom


@functools.cache
def distal_nodes() -> int:
    distal = GuidewireEnv(phantom="lad2d", config={"wire": {"length_mm": 200.0}}).backend.wire
    assert not distal.whole and distal.roller is None and len(distal.sim.grips) == 0
    return distal.n_nodes


def assert_whole(wire) -> None:
    assert wire.whole and wire.roller is not None and wire.drive_line is not None
    assert len(wire.sim.grips) == 2  # the rollers and the hemostasis valve
    assert wire.n_nodes > distal_nodes()


@pytest.fixture(scope="module")
def env_wire():
    return GuidewireEnv(phantom="lad2d").backend.wire


def test_env_builds_the_whole_wire(env_wire):
    assert_whole(env_wire)


def test_recorder_session_builds_the_whole_wire(tmp_path):
    from gwtool.recorder.session import RecordingSession

    session = RecordingSession.for_phantom("lad2d", ["prox-main"], tmp_path / "demos")
    assert_whole(session.env.backend.wire)


def test_scripted_demos_build_the_whole_wire(tmp_path, monkeypatch):
    seen = []

    class Stop(Exception):
        pass

    def first_episode(env, *args, **kwargs):
        seen.append(env.backend.wire)
        raise Stop

    monkeypatch.setattr(script, "run_expert_episode", first_episode)
    with pytest.raises(Stop):
        script.script_demos(tmp_path / "demos", phantom="lad2d", targets="prox-main", episodes=1)
    assert_whole(seen[0])


def p2_config() -> dict:
    from gwtool.experiment.graph import build_plan
    from gwtool.experiment.spec import load_spec

    spec, _ = load_spec("table1")
    return build_plan(spec, "/tmp/gwtool-whole-wire-plan").tasks["P2-seed0"].payload["config"]


def test_training_and_experiment_runs_build_the_whole_wire():
    from gwtool.train.config import validate_config
    from gwtool.train.envs import make_env

    env = make_env(validate_config(p2_config(), "P2-seed0"))
    assert_whole(env.unwrapped.backend.wire)
    assert env.unwrapped.backend.setup.name == "bench_jl35"


def test_a_run_config_names_its_set_up_and_a_bad_one_is_a_clear_error():
    from gwtool.errors import GwtoolError
    from gwtool.train.config import validate_config
    from gwtool.train.envs import make_env

    cfg = p2_config()
    cfg["env"] = {**cfg.get("env", {}), "setup": "transfemoral_jl35"}
    env = make_env(validate_config(cfg, "P2-seed0"))
    assert env.unwrapped.backend.setup.name == "transfemoral_jl35"
    assert_whole(env.unwrapped.backend.wire)
    cfg["env"]["setup"] = "no_such_bench"
    with pytest.raises(GwtoolError, match="setup.*no_such_bench"):
        validate_config(cfg, "P2-seed0")


def test_virtual_robot_simulates_the_whole_wire():
    from gwtool.robot.virtual import VirtualRobot

    robot = VirtualRobot(load_phantom("lad2d"))
    assert_whole(robot.sim.wire)
