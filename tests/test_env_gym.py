"""GuidewireEnv on the bundled lad2d phantom with the real rodsim wire: Gymnasium API, episodes, rendering."""

import pickle

import gymnasium as gym
import numpy as np
import pytest
from skimage.segmentation import find_boundaries

import gwtool.env  # noqa: F401  (registers gwtool/Guidewire-v0)
from gwtool.env import ENV_ID, EnvConfig, GuidewireEnv
from gwtool.errors import GwtoolError

WRA = [0.4, 0.2, 0.4]
INFO_KEYS = {"tip_px", "tip_mm", "tip_angle", "goal", "subgoals_reached", "path_distance_px", "max_wall_force", "stuck",
             "folded", "terminal_reason", "sim_time_s", "wall_time_s", "roller_mm", "roller_deg", "success"}


@pytest.fixture(scope="module")
def env():
    e = GuidewireEnv(phantom="lad2d", stage="proximal", seed=0, render_mode="rgb_array")
    yield e
    e.close()


def _rollout(e, seed, n):
    obs, info = e.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [(obs.copy(), 0.0, info["tip_px"].copy())]
    for _ in range(n):
        obs, r, term, trunc, info = e.step(int(rng.choice(3, p=WRA)))
        out.append((obs.copy(), r, info["tip_px"].copy()))
        if term or trunc:
            break
    return out


def test_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    # The checker demands identical info dicts for equal seeds; wall time is the one non-deterministic
    # value, so it is switched off here (test_spaces_info_and_observation_layout checks it is reported).
    e = gym.make(ENV_ID, phantom="lad2d", seed=3, render_mode="rgb_array", report_wall_time=False)
    check_env(e.unwrapped, skip_render_check=False)
    e.close()


def test_spaces_info_and_observation_layout(env):
    obs, info = env.reset(seed=1)
    assert env.observation_space.shape == (4, 84, 84) and env.observation_space.dtype == np.uint8
    assert env.action_space.n == 3
    assert obs.shape == (4, 84, 84) and obs.dtype == np.uint8
    assert INFO_KEYS <= set(info)
    assert info["goal"] in env.phantom.stages["proximal"]
    # After reset the stack holds four copies of the first frame; each step pushes the newest frame last.
    assert all((obs[k] == obs[3]).all() for k in range(3))
    obs2, r, term, trunc, info2 = env.step(0)
    assert (obs2[-1] == env.last_frame).all() and (obs2[:3] == obs[1:]).all()
    assert INFO_KEYS <= set(info2)
    assert info2["sim_time_s"] == pytest.approx(env.config.wire.command_duration_s) and info2["wall_time_s"] > 0
    assert info2["roller_mm"] == pytest.approx(info["roller_mm"] + 0.4)
    np.testing.assert_allclose(info2["tip_px"], np.asarray(info2["tip_mm"])[:2] / env.phantom.mm_per_px, atol=1e-9)


def test_frame_has_the_tip_at_the_centre_and_white_lumen_edges(env):
    env.reset(seed=2)
    for _ in range(8):
        _, _, term, trunc, _ = env.step(0)
        if term or trunc:
            break
    f = env.last_frame
    tip = env.tip_px
    # The window's centre pixel is the tip's pixel, and the tip is drawn with the wire's grey.
    x0, y0 = int(round(tip[0])) - 42, int(round(tip[1])) - 42
    assert f[42, 42] == env.config.wire_grey
    # Independent edge map (scikit-image, 4-connected inner boundary) of the same window.
    mask = np.asarray(env.phantom.mask, bool)
    edges = find_boundaries(mask, connectivity=1, mode="inner")
    padded = np.pad(edges, 84)
    crop = padded[y0 + 84 : y0 + 168, x0 + 84 : x0 + 168]
    white = f == 255
    assert crop.sum() > 40
    assert not (white & ~crop).any()  # every white pixel is a lumen edge
    assert white.sum() >= 0.8 * crop.sum()  # and the edges are white except where the wire or a disc covers them


def test_render_rgb_array_shows_the_whole_phantom(env):
    env.reset(seed=0)
    img = env.render()
    h, w = np.asarray(env.phantom.mask).shape
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8
    assert img.shape[0] % h == 0 and img.shape[0] // h == img.shape[1] // w
    assert (img == np.array([20, 170, 40], np.uint8)).all(axis=2).sum() > 10  # the goal disc


def test_determinism_under_a_seed():
    a = GuidewireEnv(phantom="lad2d", seed=7)
    b = GuidewireEnv(phantom="lad2d", seed=7)
    ra, rb = _rollout(a, 11, 60), _rollout(b, 11, 60)
    assert len(ra) == len(rb)
    for (oa, xa, ta), (ob, xb, tb) in zip(ra, rb):
        assert (oa == ob).all() and xa == xb and (ta == tb).all()
    # Resetting the same env with the same seed repeats the episode exactly.
    rc = _rollout(a, 11, 60)
    assert all((x[0] == y[0]).all() for x, y in zip(ra, rc))
    # Another seed: another initial motion or goal, so another start.
    starts = {tuple(np.round(_rollout(a, s, 0)[0][2], 6)) + (a.task_spec.name,) for s in range(6)}
    assert len(starts) > 1


def test_goal_is_drawn_uniformly_from_the_stage_targets(env):
    names = [env.reset(seed=s, options={"initial_motion": False})[1]["goal"] for s in range(60)]
    stage = env.phantom.stages["proximal"]
    assert set(names) == set(stage)
    counts = np.array([names.count(t) for t in stage])
    assert counts.min() >= 60 / len(stage) * 0.5


def test_max_steps_truncates_and_rewards_sum(env):
    e = GuidewireEnv(phantom="lad2d", seed=0, max_steps=500)
    e.reset(seed=5, options={"initial_motion": False})
    total, events, n = 0.0, 0, 0
    prev = 0
    while True:
        obs, r, term, trunc, info = e.step(n % 2)  # forward, back, forward, ...: the tip stays near the start
        n += 1
        total += r
        events += info["subgoals_reached"] > prev
        prev = info["subgoals_reached"]
        if term or trunc:
            break
    assert n == 500 and trunc and not term
    assert info["terminal_reason"] == "max_steps" and not info["success"]
    assert total == pytest.approx(-0.001 * (500 - events))
    with pytest.raises(RuntimeError, match="reset"):
        e.step(0)


def test_goal_and_terminal_end_the_episode_with_their_rewards():
    # A goal radius covering the whole phantom: the first step reaches the goal.
    g = GuidewireEnv(phantom="lad2d", seed=0, config=EnvConfig(goal_radius_px=5000.0))
    g.reset(seed=0)
    _, r, term, trunc, info = g.step(0)
    assert term and not trunc and info["success"] and info["terminal_reason"] == "goal" and r == 0.0
    # A terminal radius covering everything (and a tiny goal): the first step ends at a terminal signal.
    t = GuidewireEnv(phantom="lad2d", seed=0, targets=["prox-main"], config=EnvConfig(terminal_radius_px=5000.0, goal_radius_px=0.5))
    assert len(t.task_spec.terminals_px) > 0
    t.reset(seed=0)
    _, r, term, trunc, info = t.step(0)
    assert term and not trunc and not info["success"]
    assert info["terminal_reason"] == "terminal_signal" and r == pytest.approx(-0.5)


def test_physics_failure_is_a_truncation_and_counted(monkeypatch):
    e = GuidewireEnv(phantom="lad2d", seed=0)
    e.reset(seed=0)

    def boom(command):
        raise RuntimeError("newton solve diverged")

    monkeypatch.setattr(e, "wire", _Failing(e.wire, boom))
    _, r, term, trunc, info = e.step(0)
    assert trunc and not term and info["terminal_reason"] == "sim_error" and e.sim_errors == 1


class _Failing:
    """Delegates to the real wire but makes step() fail, to exercise the env's error path."""

    def __init__(self, wire, step):
        self._wire, self.step = wire, step

    def __getattr__(self, name):
        return getattr(self._wire, name)


def test_gymnasium_make_pickle_and_async_vector_env():
    e = gym.make(ENV_ID, phantom="lad2d", stage="proximal", seed=0)
    obs, _ = e.reset(seed=4)
    assert obs.shape == (4, 84, 84)
    clone = pickle.loads(pickle.dumps(e.unwrapped))
    assert isinstance(clone, GuidewireEnv)
    assert (clone.reset(seed=4)[0] == obs).all()
    e.close()
    venv = gym.vector.AsyncVectorEnv([lambda: gym.make(ENV_ID, phantom="lad2d", seed=0)] * 2)
    try:
        obs, infos = venv.reset(seed=[1, 2])
        assert obs.shape == (2, 4, 84, 84) and obs.dtype == np.uint8
        for _ in range(5):
            obs, r, term, trunc, infos = venv.step(np.array([0, 2]))
        assert r.shape == (2,) and np.all(r <= 0) and infos["tip_px"].shape == (2, 2)
    finally:
        venv.close()


def test_bad_arguments_are_clear_errors():
    with pytest.raises(GwtoolError, match="unknown target.*nowhere"):
        GuidewireEnv(phantom="lad2d", targets="nowhere")
    with pytest.raises(GwtoolError, match="unknown stage"):
        GuidewireEnv(phantom="lad2d", stage="coronary")
    with pytest.raises(GwtoolError, match="unknown environment setting"):
        GuidewireEnv(phantom="lad2d", config={"step_mm": 1})
    with pytest.raises(GwtoolError, match="unknown device preset"):
        GuidewireEnv(phantom="lad2d", device="nosuch")
    with pytest.raises(GwtoolError, match="no such phantom"):
        GuidewireEnv(phantom="/nonexistent/phantom")
    e = GuidewireEnv(phantom="lad2d", seed=0)
    e.reset(seed=0)
    with pytest.raises(ValueError, match="invalid action"):
        e.step(3)


def test_3d_phantom_wire_seen_through_the_camera():
    e = GuidewireEnv(phantom="rca3d", stage="proximal", seed=0)
    obs, info = e.reset(seed=0, options={"initial_motion": False})
    for _ in range(5):
        obs, r, term, trunc, info = e.step(0)
    assert not trunc
    np.testing.assert_allclose(info["tip_px"], e.phantom.project(np.asarray(info["tip_mm"])[None])[0], atol=1e-9)
    assert abs(info["tip_mm"][2]) > 1e-3  # a real 3D position, not a plate
    assert e.last_frame[42, 42] == e.config.wire_grey and (e.last_frame == 255).sum() > 40


def test_reset_restores_the_start_and_applies_a_seeded_initial_motion(env):
    cfg = env.config
    seen = set()
    for s in range(12):
        _, info = env.reset(seed=s)
        n_fwd, n_rot = round(info["roller_mm"] / cfg.advance_mm), round(info["roller_deg"] / cfg.rotate_deg)
        assert 0 <= n_fwd <= cfg.init_forward_max and 0 <= n_rot <= cfg.init_rotate_max
        assert info["roller_mm"] == pytest.approx(n_fwd * cfg.advance_mm) and info["roller_deg"] == pytest.approx(n_rot * cfg.rotate_deg)
        seen.add((n_fwd, n_rot))
    assert len(seen) >= 4
    # Without the initial motion every reset puts the wire back exactly where it started.
    _, a = env.reset(seed=0, options={"initial_motion": False})
    for _ in range(10):
        env.step(0)
    _, b = env.reset(seed=1, options={"initial_motion": False})
    assert a["roller_mm"] == b["roller_mm"] == 0.0 and np.array_equal(a["tip_mm"], b["tip_mm"])
