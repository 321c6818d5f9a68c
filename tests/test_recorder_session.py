"""RecordingSession on the real GuidewireEnv: target cycling, per-episode files, key timestamps, aborts,
resuming an interrupted folder and refusing foreign or broken ones."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gwtool.demo.format import episode_paths, load_episode
from gwtool.errors import GwtoolError
from gwtool.recorder.session import RecordingSession, SessionStateError, parse_action

TARGETS = ["prox-main", "prox-side"]
MAX_STEPS = 4


@pytest.fixture(scope="module")
def env():
    from gwtool.env import GuidewireEnv

    e = GuidewireEnv(phantom="lad2d", targets=TARGETS, seed=0, render_mode="rgb_array", max_steps=MAX_STEPS)
    yield e
    e.close()


class ManualClock:
    """A clock the test sets by hand, so key-press times are known exactly."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _run_episode(session: RecordingSession, actions) -> dict:
    session.start()
    state = {}
    for a in actions:
        state = session.command(a)
        if state["status"] != "running":
            break
    return state


def test_targets_cycle_until_each_has_its_quota(env, tmp_path):
    s = RecordingSession(env, tmp_path, TARGETS, episodes_per_target=2, seed=5)
    order = []
    while not s.finished.is_set():
        order.append(s.next_target())
        _run_episode(s, [0] * MAX_STEPS)
    assert order == ["prox-main", "prox-side", "prox-main", "prox-side"]
    eps = [load_episode(p) for p in episode_paths(tmp_path)]
    assert [e.target for e in eps] == order
    assert [e.seed for e in eps] == [5, 6, 7, 8]
    assert all(e.truncated and e.terminal_reason == "max_steps" and e.steps == MAX_STEPS for e in eps)
    with pytest.raises(SessionStateError, match="finished"):
        s.start()


def test_episode_file_holds_what_the_env_produced(env, tmp_path):
    clock = ManualClock()
    s = RecordingSession(env, tmp_path, TARGETS, episodes_per_target=1, operator="op1", seed=3, clock=clock)
    clock.now = 100.0
    s.start()
    frames = [env.last_frame.copy()]
    tips = [env.tip_px.copy()]
    for a, t in zip(("forward", 2, "1"), (100.4, 101.1, 101.15)):
        clock.now = t
        st = s.command(a)
        frames.append(env.last_frame.copy())
        tips.append(env.tip_px.copy())
        assert st["step"] == len(frames) - 1
    assert st["last_command"] == "backward" and st["status"] == "running"
    assert st["elapsed_s"] == pytest.approx(1.15)
    clock.now = 103.0
    s.command(0)  # 4th command: max_steps ends the episode and writes it
    ep = load_episode(tmp_path / "episode_00001.npz")
    np.testing.assert_array_equal(ep.frames[:4], np.stack(frames))
    np.testing.assert_allclose(ep.tip_px[:4], np.stack(tips), atol=1e-4)
    assert ep.actions.tolist() == [0, 2, 1, 0]
    np.testing.assert_allclose(ep.key_times, [0.4, 1.1, 1.15, 3.0])
    assert ep.rewards.dtype == np.float32 and np.isin(np.round(ep.rewards.astype(float), 6), [-0.001, 0.0]).all()  # paper rewards
    assert (ep.source, ep.operator, ep.phantom, ep.phantom_hash) == ("human", "op1", env.phantom.id, env.phantom.hash)
    assert not ep.aborted and not ep.success and ep.seed == 3


def test_same_seed_same_commands_same_trajectory(env, tmp_path):
    tips = []
    for sub in ("a", "b"):
        s = RecordingSession(env, tmp_path / sub, TARGETS, episodes_per_target=1, seed=42)
        _run_episode(s, [0, 0, 2, 0])
        tips.append(load_episode(tmp_path / sub / "episode_00001.npz").tip_px)
    np.testing.assert_array_equal(tips[0], tips[1])
    assert np.linalg.norm(tips[0][-1] - tips[0][0]) > 0.1  # the wire did move


def test_abort_is_kept_apart_and_does_not_count(env, tmp_path):
    s = RecordingSession(env, tmp_path, TARGETS, episodes_per_target=1, seed=0)
    s.start()
    s.command(0)
    st = s.abort()
    assert st["status"] == "ready" and st["target"] == "prox-main"  # the same target again
    ep = load_episode(tmp_path / "aborted" / "episode_00001.npz")
    assert ep.aborted and ep.terminal_reason == "operator-abort" and ep.actions.tolist() == [0] and not ep.success
    assert episode_paths(tmp_path) == []
    assert st["progress"] == {"prox-main": [0, 1], "prox-side": [0, 1]}
    # numbering is shared with aborted/: the next complete episode is number 2
    _run_episode(s, [0] * MAX_STEPS)
    assert [p.name for p in episode_paths(tmp_path)] == ["episode_00002.npz"]
    # finish with an episode running keeps it as aborted too
    s.start()
    s.command(2)
    assert s.finish()["status"] == "finished"
    assert len(list((tmp_path / "aborted").glob("episode_*.npz"))) == 2
    with pytest.raises(SessionStateError, match="no episode is running"):
        s.command(0)


def test_resume_counts_the_folder_and_continues_with_the_missing_target(env, tmp_path):
    s = RecordingSession(env, tmp_path, TARGETS, episodes_per_target=1, seed=0)
    _run_episode(s, [0] * MAX_STEPS)
    again = RecordingSession(env, tmp_path, TARGETS, episodes_per_target=1, seed=0)
    assert again.done == {"prox-main": 1, "prox-side": 0}
    assert again.next_target() == "prox-side"
    _run_episode(again, [0] * MAX_STEPS)
    assert again.finished.is_set()
    assert RecordingSession(env, tmp_path, TARGETS, episodes_per_target=1).finished.is_set()


def test_bad_input_is_a_clear_error(env, tmp_path):
    with pytest.raises(GwtoolError, match=r"unknown target nowhere .*valid: .*prox-main"):
        RecordingSession(env, tmp_path, ["prox-main", "nowhere"])
    with pytest.raises(GwtoolError, match="unknown action"):
        parse_action("sideways")
    with pytest.raises(GwtoolError, match="unknown action"):
        parse_action(3)
    assert [parse_action(x) for x in ("forward", "backward", "rotate", 0, "2")] == [0, 1, 2, 0, 2]


def test_folder_of_another_version_or_phantom_is_refused_untouched(env, tmp_path):
    s = RecordingSession(env, tmp_path, TARGETS, episodes_per_target=2, seed=0)
    _run_episode(s, [0] * MAX_STEPS)
    p = tmp_path / "episode_00001.npz"
    with np.load(p) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["meta"]))

    foreign = dict(meta, phantom="rca3d", phantom_hash="0" * 16)
    np.savez(p, **{**arrays, "meta": np.array(json.dumps(foreign))})
    with pytest.raises(GwtoolError, match="phantom rca3d"):
        RecordingSession(env, tmp_path, TARGETS)

    np.savez(p, **{**arrays, "meta": np.array(json.dumps(dict(meta, format_version=2)))})
    before = p.read_bytes()
    with pytest.raises(GwtoolError, match="format version 2 is not supported"):
        RecordingSession(env, tmp_path, TARGETS)
    assert p.read_bytes() == before and [q.name for q in tmp_path.iterdir()] == ["episode_00001.npz"]

    p.write_bytes(before[:200])
    with pytest.raises(GwtoolError, match="episode_00001.npz: truncated or corrupt"):
        RecordingSession(env, tmp_path, TARGETS)
    assert p.read_bytes() == before[:200]


def test_operator_reaching_the_goal_writes_a_successful_episode(tmp_path):
    """Commands chosen by the scripted expert stand in for the operator's keys (about 60 steps)."""
    from gwtool.env import GuidewireEnv
    from gwtool.recorder.listing import summarise_folder

    env = GuidewireEnv(phantom="lad2d", targets=["prox-side"], seed=0, render_mode="rgb_array")
    s = RecordingSession(env, tmp_path, ["prox-side"], episodes_per_target=1, seed=0)
    s.start()
    while s.running:
        st = s.command(env.expert_action())
    assert st["status"] == "finished" and st["last_result"]["success"]
    ep = load_episode(tmp_path / "episode_00001.npz")
    assert ep.success and ep.terminated and not ep.truncated and ep.terminal_reason == "goal"
    assert np.linalg.norm(ep.tip_px[-1] - env.specs["prox-side"].goal_px) <= env.specs["prox-side"].goal_radius_px + 1e-6
    assert np.linalg.norm(ep.tip_px[0] - env.specs["prox-side"].goal_px) > 3 * env.specs["prox-side"].goal_radius_px
    assert ep.rewards[-1] == 0.0 and 10 < ep.steps < 500
    row = summarise_folder(tmp_path).overall
    assert (row.episodes, row.successes, row.steps_mean, row.steps_sd) == (1, 1, float(ep.steps), 0.0)
