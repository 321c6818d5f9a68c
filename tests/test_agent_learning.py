"""The agent learns: online RL on the toy pixel env, and DQfD pre-training that imitates the expert."""

from __future__ import annotations

import numpy as np
import torch

from gwtool.agent import AgentConfig, RainbowAgent
from gwtool.agent.toy import ToyGoalSideEnv

torch.set_num_threads(1)


def greedy_success(agent: RainbowAgent, episodes: int = 50, seed: int = 10_000) -> float:
    env = ToyGoalSideEnv()
    wins = 0
    for e in range(episodes):
        obs, _ = env.reset(seed=seed + e)
        while True:
            obs, _, term, trunc, info = env.step(agent.act_greedy(obs))
            if term or trunc:
                break
        wins += info["success"]
    return wins / episodes


def expert_demos(agent: RainbowAgent, episodes: int, seed: int) -> list[tuple[np.ndarray, int]]:
    env = ToyGoalSideEnv()
    pairs = []
    for e in range(episodes):
        obs, _ = env.reset(seed=seed + e)
        frames, actions, rewards = [env.last_frame], [], []
        while True:
            a = env.expert_action()
            pairs.append((obs, a))
            obs, r, term, trunc, _ = env.step(a)
            frames.append(env.last_frame)
            actions.append(a)
            rewards.append(r)
            if term or trunc:
                break
        agent.replay.add_demo_episode(np.stack(frames), np.array(actions), np.array(rewards), term, trunc)
    return pairs


def test_agent_learns_the_toy_env_from_its_own_experience():
    """300 random steps, then 300 steps each followed by one update: >= 90 % greedy success (chance: about 50 %).

    Paper settings except a short horizon for 3-step episodes and lr 3e-4 (1e-4 needs ~500 updates here).
    """
    cfg = AgentConfig(buffer_size=5000, n_step=3, beta_steps=1000, lr=3e-4, seed=0)
    agent = RainbowAgent(cfg)
    env = ToyGoalSideEnv()
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    agent.replay.start_episode(env.last_frame)
    episode = 0
    for step in range(600):
        a = int(rng.integers(3)) if step < 300 else agent.act(obs)
        obs, r, term, trunc, _ = env.step(a)
        agent.replay.add(a, r, env.last_frame, term, trunc)
        if term or trunc:
            episode += 1
            obs, _ = env.reset(seed=episode)
            agent.replay.start_episode(env.last_frame)
        if step >= 300:
            agent.update()
    assert agent.updates == 300
    assert greedy_success(agent) >= 0.9


def test_pretraining_imitates_the_expert_and_keeps_the_trained_noise():
    agent = RainbowAgent(AgentConfig(buffer_size=3000, n_step=3, seed=2))
    pairs = expert_demos(agent, episodes=30, seed=500)
    sigma0 = {n: l.weight_sigma.detach().clone() for n, l in agent.online.noisy_layers().items()}
    logs = agent.pretrain(150)
    assert logs["demo_fraction"] == 1.0 and agent.updates == 150
    obs = np.stack([o for o, _ in pairs])
    expert = np.array([a for _, a in pairs])
    accuracy = float((agent.q_values(obs).argmax(1) == expert).mean())
    assert accuracy >= 0.9
    # pre-training must not reset exploration: the noisy layers carry their trained sigmas into RL,
    # and the optimiser state carries on
    for name, layer in agent.online.noisy_layers().items():
        assert not torch.equal(layer.weight_sigma, sigma0[name])
    scales = agent.noise_scales()
    assert set(scales) == {f"noise/{n}" for n in sigma0} and all(v > 0 for v in scales.values())
    step_counts = {int(s["step"]) for s in agent.optimizer.state.values()}
    assert step_counts == {150}
