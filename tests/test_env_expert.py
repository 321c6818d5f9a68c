"""The scripted expert reaches every lad2d target; demo script and navigate commands write their files.

Paper-level check: success >= 90 % over 20 episodes per target with GWTOOL_FULL=1; CI runs 3 per target.
"""

import json
import math
import os

import numpy as np
import pytest

from gwtool.env import GuidewireEnv
from gwtool.env.expert import run_expert_episode

FULL = os.environ.get("GWTOOL_FULL") == "1"
EPISODES = 20 if FULL else 3


@pytest.fixture(scope="module")
def env():
    return GuidewireEnv(phantom="lad2d", stage=None, targets="all", seed=0)


_EPISODES: dict[tuple[str, int], object] = {}


def expert_episode(env, name: str, seed: int):
    """run_expert_episode, kept for this module: the reachability check's whole-wire episodes serve as the
    reference of the determinism check instead of running again."""
    if (name, seed) not in _EPISODES:
        _EPISODES[name, seed] = run_expert_episode(env, name, seed)
    return _EPISODES[name, seed]


def episode_seed(env, name: str, i: int) -> int:
    return 1000 * env.target_names.index(name) + i


@pytest.mark.slow
def test_expert_reaches_every_lad2d_target(env):
    results = {}
    for name in env.target_names:
        eps = [expert_episode(env, name, episode_seed(env, name, i)) for i in range(EPISODES)]
        results[name] = [ep.success for ep in eps]
        for ep in eps:
            if ep.success:
                assert ep.info["terminal_reason"] == "goal" and ep.terminated and ep.steps <= 500
                np.testing.assert_allclose(np.sum(ep.rewards), ep.total_reward)
    rates = {n: sum(v) / len(v) for n, v in results.items()}
    print("expert success per target:", rates)
    need = math.ceil(0.9 * EPISODES) / EPISODES
    assert all(r >= need for r in rates.values()), rates


def test_expert_does_not_change_the_state(env):
    env.reset(seed=3, options={"target": "prox-side"})
    for _ in range(20):
        before = np.asarray(env.wire.positions).copy()
        a = env.expert_action()
        assert a in (0, 1, 2)
        assert (np.asarray(env.wire.positions) == before).all()
        env.step(a)


def test_expert_episodes_are_deterministic_under_a_seed(env):
    """A seed's episode run again on the same env is the same episode (the reference is the reachability
    check's, when it ran: then other targets' episodes ran in between)."""
    seed = episode_seed(env, "prox-side", 0)
    a = expert_episode(env, "prox-side", seed)
    b = run_expert_episode(env, "prox-side", seed)
    assert a.actions == b.actions and np.array_equal(np.stack(a.frames), np.stack(b.frames))
    assert a.success and a.total_reward == pytest.approx(-0.001 * sum(r != 0 for r in a.rewards))


def test_demo_script_and_navigate_commands(tmp_path):
    from typer.testing import CliRunner

    from gwtool.cli.main import app
    from gwtool.demo.format import load_folder

    runner = CliRunner()
    res = runner.invoke(app, ["demo", "script", "--phantom", "lad2d", "--targets", "prox-main", "--episodes", "1",
                              "-o", str(tmp_path / "demos"), "--seed", "5"])
    assert res.exit_code == 0, res.output
    eps = load_folder(tmp_path / "demos")
    assert len(eps) == 1 and eps[0].target == "prox-main" and eps[0].success and eps[0].source == "script"
    assert eps[0].frames.shape == (eps[0].steps + 1, 84, 84)
    assert np.all(np.diff(eps[0].key_times) > 0)
    # Appending continues the seed sequence instead of repeating episodes.
    res = runner.invoke(app, ["demo", "script", "--targets", "prox-main", "--episodes", "1", "-o", str(tmp_path / "demos"),
                              "--seed", "5"])
    assert res.exit_code == 0, res.output
    assert [e.seed for e in load_folder(tmp_path / "demos")] == [5, 6]
    res = runner.invoke(app, ["navigate", "--phantom", "lad2d", "--target", "prox-main", "-o", str(tmp_path / "nav")])
    assert res.exit_code == 0, res.output
    summary = json.loads((tmp_path / "nav" / "summary.json").read_text())
    assert summary["targets"][0]["target"] == "prox-main" and summary["targets"][0]["success"]
    assert (tmp_path / "nav" / "path.png").stat().st_size > 1000
    res = runner.invoke(app, ["navigate", "--target", "nowhere", "-o", str(tmp_path / "bad")])
    assert res.exit_code == 2 and "unknown target" in res.output
    assert not (tmp_path / "bad").exists()
