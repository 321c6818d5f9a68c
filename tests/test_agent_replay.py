"""Prioritised replay: sum-tree arithmetic, priorities by each index's demo flag, n-step at episode ends, demo slots."""

from __future__ import annotations

import numpy as np
import pytest

from gwtool.agent.replay import PrioritizedReplay
from gwtool.agent.sumtree import SumTree
from gwtool.errors import GwtoolError

GAMMA = 0.9


def frame(episode: int, step: int) -> np.ndarray:
    """A frame that names its episode and step in its first two pixels."""
    f = np.zeros((84, 84), dtype=np.uint8)
    f[0, 0], f[0, 1] = episode, step
    return f


def run_episode(r: PrioritizedReplay, ep: int, rewards: list[float], terminated: bool, truncated: bool) -> None:
    r.start_episode(frame(ep, 0))
    for t, rew in enumerate(rewards):
        last = t == len(rewards) - 1
        r.add(t % 3, rew, frame(ep, t + 1), terminated and last, truncated and last)


def replay(capacity: int = 200, n_step: int = 3, **kw) -> PrioritizedReplay:
    return PrioritizedReplay(capacity=capacity, n_step=n_step, gamma=GAMMA, **kw)


def labels(stacks: np.ndarray) -> np.ndarray:
    """(B, 4, 2) (episode, step) of every frame of the stacks."""
    return stacks[:, :, 0, :2].astype(int)


def slot_of(r: PrioritizedReplay, ep: int, step: int) -> int:
    hits = np.flatnonzero((r.frames[:, 0, 0] == ep) & (r.frames[:, 0, 1] == step) & (r.episode >= 0))
    assert hits.size == 1
    return int(hits[0])


# ------------------------------------------------------------------ sum tree
def test_sum_tree_sums_stay_exact_in_float64_after_many_updates():
    n = 100_000
    tree = SumTree(n)
    assert tree.nodes.dtype == np.float64
    rng = np.random.default_rng(0)
    tree.update(np.arange(n), rng.random(n) ** 0.4)
    for _ in range(300):  # many small priority updates, as in training
        tree.update(rng.integers(0, n, 32), rng.random(32) * 1e-3 + 1e-3)
    assert tree.total == pytest.approx(tree.leaves().sum(), rel=1e-12)
    idx = tree.find(rng.random(10_000) * tree.total)
    assert idx.min() >= 0 and idx.max() < n and (tree.get(idx) > 0).all()


def test_sum_tree_top_of_tree_never_indexes_past_the_last_leaf():
    tree = SumTree(5)  # not a power of two: leaves 5..7 of the 8-leaf level are empty
    tree.update(np.arange(5), np.array([0.1, 0.2, 0.3, 0.4, 0.7]))
    total = tree.total
    got = tree.find(np.array([total, np.nextafter(total, 0), total * 1.0000001, 1e9, -1.0, 0.0]))
    assert got.tolist() == [4, 4, 4, 4, 0, 0]
    tree.update(np.array([4]), np.array([0.0]))  # last leaf empty: mass at the top goes to leaf 3
    assert tree.find(np.array([tree.total])).tolist() == [3]


def test_sum_tree_duplicate_indices_written_once_with_last_value():
    tree = SumTree(16)
    tree.update(np.arange(16), np.ones(16))
    tree.update(np.array([3, 3, 3, 9, 3]), np.array([5.0, 6.0, 7.0, 2.0, 8.0]))
    leaves = tree.leaves().copy()
    assert leaves[3] == 8.0 and leaves[9] == 2.0
    assert tree.total == pytest.approx(14 + 8 + 2)  # a delta-propagating tree adds 3's change four times
    check = SumTree(16)
    check.update(np.arange(16), leaves)
    np.testing.assert_array_equal(tree.nodes, check.nodes)


def test_stratified_sampling_is_proportional_to_priority():
    tree = SumTree(4)
    tree.update(np.arange(4), np.array([1.0, 2.0, 3.0, 4.0]))
    rng = np.random.default_rng(0)
    counts = np.bincount(np.concatenate([tree.sample(32, rng) for _ in range(500)]), minlength=4)
    np.testing.assert_allclose(counts / counts.sum(), [0.1, 0.2, 0.3, 0.4], atol=0.01)


# -------------------------------------------------------------- priorities
def test_new_transitions_enter_at_the_running_max_priority():
    r = replay(alpha=0.5)
    run_episode(r, 1, [-0.1] * 5, True, False)
    assert np.allclose(r.tree.get(np.flatnonzero(r.active)), 1.0)
    r.update_priorities(np.array([slot_of(r, 1, 0)]), np.array([8.999]))  # p = 8.999 + 1e-3 = 9
    run_episode(r, 2, [-0.1] * 2, True, False)
    assert r.max_priority == pytest.approx(9.0)
    assert r.tree.get(np.array([slot_of(r, 2, 0)]))[0] == pytest.approx(3.0)  # 9 ** 0.5


def test_demo_bonus_follows_each_sampled_index_flag_not_its_batch_position():
    r = replay(alpha=1.0)
    run_episode(r, 1, [-0.1] * 6, True, False)
    frames = np.stack([frame(50, t) for t in range(5)])
    r.add_demo_episode(frames, np.zeros(4, dtype=int), np.full(4, -0.1), True, False)
    agent_slots = [slot_of(r, 1, t) for t in range(4)]
    demo_slots = [slot_of(r, 50, t) for t in range(2)]
    # demonstration rows deliberately last in the batch: a by-position bonus would give it to rows 0 and 1
    batch = np.array(agent_slots + demo_slots)
    losses = np.full(6, 0.25)
    r.update_priorities(batch, losses)
    np.testing.assert_allclose(r.tree.get(batch), [0.251] * 4 + [1.25] * 2)
    np.testing.assert_allclose(r.demo_tree.get(np.array(demo_slots)), [1.25, 1.25])
    assert r.demo_tree.get(np.array(agent_slots)).sum() == 0.0


def test_beta_anneals_from_beta0_to_one_over_the_planned_agent_steps():
    r = replay(beta0=0.6, beta_steps=100)
    assert r.beta == pytest.approx(0.6)
    run_episode(r, 1, [-0.1] * 50, False, True)
    assert r.beta == pytest.approx(0.8)
    r.add_demo_episode(np.stack([frame(9, t) for t in range(31)]), np.zeros(30, dtype=int), np.zeros(30), True, False)
    assert r.beta == pytest.approx(0.8)  # demonstrations are not environment steps
    run_episode(r, 2, [-0.1] * 80, False, True)
    assert r.beta == 1.0


def test_importance_weights_are_normalised_by_the_batch_maximum():
    r = replay(alpha=1.0)
    run_episode(r, 1, [-0.1] * 10, True, False)
    slots = np.flatnonzero(r.active)
    r.update_priorities(slots, np.linspace(0.0, 2.0, slots.size))
    b = r.sample(64, beta=0.5)
    p = r.tree.get(b.indices) / r.tree.total
    w = (len(r) * p) ** -0.5
    np.testing.assert_allclose(b.weights.numpy(), w / w.max(), rtol=1e-6)


# ------------------------------------------------------------------- n-step
def test_n_step_returns_at_a_terminated_end_use_the_shorter_horizon_and_no_bootstrap():
    r = replay(n_step=3)
    rewards = [-0.1, -0.2, -0.3, -0.4, -0.5]
    run_episode(r, 1, rewards, True, False)
    slots = np.array([slot_of(r, 1, t) for t in range(5)])
    ret, k, done, nxt = r.n_step_targets(slots)
    g = GAMMA
    np.testing.assert_allclose(ret, [-0.1 - 0.2 * g - 0.3 * g * g, -0.2 - 0.3 * g - 0.4 * g * g,
                                     -0.3 - 0.4 * g - 0.5 * g * g, -0.4 - 0.5 * g, -0.5], rtol=1e-6)
    assert k.tolist() == [3, 3, 3, 2, 1]
    assert done.tolist() == [False, False, True, True, True]
    assert [tuple(r.frames[s, 0, :2]) for s in nxt] == [(1, 3), (1, 4), (1, 5), (1, 5), (1, 5)]


def test_truncated_end_bootstraps_from_the_last_state_with_gamma_k():
    r = replay(n_step=3)
    run_episode(r, 1, [-0.1, -0.2, -0.3, -0.4], False, True)
    slots = np.array([slot_of(r, 1, t) for t in range(4)])
    ret, k, done, nxt = r.n_step_targets(slots)
    assert k.tolist() == [3, 3, 2, 1]
    assert not done.any()
    assert [tuple(r.frames[s, 0, :2]) for s in nxt] == [(1, 3), (1, 4), (1, 4), (1, 4)]
    b = r.sample(256)
    np.testing.assert_allclose(b.discount_n.numpy(), GAMMA ** b.horizon.numpy(), rtol=1e-6)
    assert not b.done_n.any() and not b.done_1.any()


def test_returns_never_cross_an_episode_boundary_and_stacks_repeat_the_first_frame():
    r = replay(n_step=4)
    run_episode(r, 1, [-0.1, -0.1], True, False)
    run_episode(r, 2, [-1.0, -1.0, -1.0, -1.0, -1.0, -1.0], False, True)
    b = r.sample(512)
    obs, n1, nn = labels(b.obs.numpy()), labels(b.next_obs_1.numpy()), labels(b.next_obs_n.numpy())
    for i in range(512):
        ep, t = obs[i, -1]
        assert (obs[i, :, 0] == ep).all() and (n1[i, :, 0] == ep).all() and (nn[i, :, 0] == ep).all()
        np.testing.assert_array_equal(obs[i, :, 1], np.maximum(0, t - np.arange(3, -1, -1)))  # newest last
        assert n1[i, -1, 1] == t + 1 and nn[i, -1, 1] == t + b.horizon[i]
        per_step = -0.1 if ep == 1 else -1.0
        k = int(b.horizon[i])
        assert b.returns_n[i] == pytest.approx(per_step * sum(GAMMA**j for j in range(k)), rel=1e-6)


def test_a_transition_is_sampleable_only_once_its_n_step_window_is_complete():
    r = replay(n_step=3)
    r.start_episode(frame(1, 0))
    for t in range(4):
        r.add(0, -0.1, frame(1, t + 1), False, False)
    assert len(r) == 2  # steps 0 and 1 have three later transitions stored; steps 2 and 3 wait
    r.add(0, -0.1, frame(1, 5), True, False)
    assert len(r) == 5
    r.start_episode(frame(2, 0))
    r.add(0, -0.1, frame(2, 1), False, False)
    r.start_episode(frame(3, 0))  # an episode left open is closed as truncated
    assert len(r) == 6
    s = slot_of(r, 2, 0)
    assert r.truncated[s] and not r.terminated[s]


# ----------------------------------------------------------- demonstrations
def test_demo_slots_are_never_overwritten_and_stale_agent_stacks_are_never_sampled():
    r = replay(capacity=60, n_step=3)
    demo_frames = np.stack([frame(200, t) for t in range(11)])
    run_episode(r, 1, [-0.1] * 5, True, False)
    r.add_demo_episode(demo_frames, np.ones(10, dtype=int), np.full(10, -0.01), True, False)
    demo_slots = np.flatnonzero(r.demo)
    assert demo_slots.size == 11
    for ep in range(2, 40):  # about 8 laps of the 49 agent slots
        run_episode(r, ep, [-0.1] * 7, ep % 2 == 0, ep % 2 == 1)
        np.testing.assert_array_equal(r.frames[demo_slots], demo_frames)
        assert r.demo_transitions == 10
        b = r.sample(64)
        obs, nn = labels(b.obs.numpy()), labels(b.next_obs_n.numpy())
        for i in range(64):
            ep_i, t = obs[i, -1]
            np.testing.assert_array_equal(obs[i, :, 0], ep_i)
            np.testing.assert_array_equal(obs[i, :, 1], np.maximum(0, t - np.arange(3, -1, -1)))
            assert nn[i, -1, 0] == ep_i and nn[i, -1, 1] == t + b.horizon[i]
    d = r.sample(32, demo_only=True)
    assert d.is_demo.all() and (labels(d.obs.numpy())[:, :, 0] == 200).all()


def test_demonstrations_that_do_not_fit_or_bad_frames_are_clear_errors():
    r = replay(capacity=20, n_step=3)
    with pytest.raises(GwtoolError, match="do not fit"):
        r.add_demo_episode(np.zeros((19, 84, 84), np.uint8), np.zeros(18, int), np.zeros(18), True, False)
    with pytest.raises(GwtoolError, match="T\\+1 frames"):
        r.add_demo_episode(np.zeros((5, 84, 84), np.uint8), np.zeros(5, int), np.zeros(5), True, False)
    with pytest.raises(GwtoolError, match="shape"):
        r.start_episode(np.zeros((80, 84), np.uint8))
    with pytest.raises(GwtoolError, match="start_episode"):
        replay().add(0, 0.0, frame(0, 1), False, False)
