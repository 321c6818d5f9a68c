"""The scripted expert reaches every target of the bundled 3D phantom rca3d on the whole-wire default.

One seeded episode per target at a step limit with margin over the steps it needs (CI size); GWTOOL_FULL=1
runs the paper's 500-step limit and 5 episodes per target. lad2d's reachability is tests/test_env_expert.py.
"""

import os

import pytest

from gwtool.env import GuidewireEnv
from gwtool.env.expert import run_expert_episode

FULL = os.environ.get("GWTOOL_FULL") == "1"
EPISODES = 5 if FULL else 1
MAX_STEPS = 500 if FULL else 400


@pytest.mark.slow
def test_expert_reaches_every_rca3d_target():
    env = GuidewireEnv(phantom="rca3d", stage=None, targets="all", seed=0, max_steps=MAX_STEPS)
    assert env.config.wire.length_mm is None  # the whole wire, rollers to tip
    steps = {}
    for k, name in enumerate(env.target_names):
        for i in range(EPISODES):
            ep = run_expert_episode(env, name, 1000 * k + i)
            assert ep.success and ep.info["terminal_reason"] == "goal", (name, ep.info["terminal_reason"], ep.steps)
            steps.setdefault(name, []).append(ep.steps)
    print("expert steps per rca3d target:", steps)
    assert sorted(steps) == sorted(env.phantom.targets)
