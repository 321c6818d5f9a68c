"""Noise timing: independent online/target noise per update, mean-weight evaluation, soft update over parameters only."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gwtool.agent import AgentConfig, RainbowAgent
from gwtool.agent.noisy import NoisyLinear

torch.set_num_threads(1)


def _agent(**kw) -> RainbowAgent:
    agent = RainbowAgent(AgentConfig(buffer_size=600, **kw))
    rng = np.random.default_rng(0)
    r = agent.replay
    for ep in range(3):
        r.start_episode(rng.integers(0, 255, (84, 84), dtype=np.uint8))
        for t in range(30):
            r.add(int(rng.integers(3)), -0.01, rng.integers(0, 255, (84, 84), dtype=np.uint8), t == 29, False)
    return agent


def _eps(net) -> list[torch.Tensor]:
    return [b.clone() for name, b in net.named_buffers() if name.endswith(("eps_in", "eps_out"))]


def test_factored_forward_equals_materialised_noisy_weights():
    layer = NoisyLinear(40, 7, 0.5).double()
    layer.reset_noise(torch.Generator().manual_seed(1))
    x = torch.randn(5, 40, dtype=torch.float64)
    full = torch.nn.functional.linear(x, layer.materialised_weight(), layer.bias_mu + layer.bias_sigma * layer.eps_out)
    torch.testing.assert_close(layer(x), full, atol=1e-12, rtol=0)
    torch.testing.assert_close(layer(x, noisy=False), torch.nn.functional.linear(x, layer.weight_mu, layer.bias_mu))


def test_each_update_draws_new_independent_noise_for_online_and_target():
    agent = _agent()
    seen_online, seen_target = [], []
    for _ in range(3):
        agent.update()
        seen_online.append(_eps(agent.online))
        seen_target.append(_eps(agent.target))
    for i in range(3):
        # online and target never share a noise sample
        assert all(not torch.equal(a, b) for a, b in zip(seen_online[i], seen_target[i]))
        if i:
            assert all(not torch.equal(a, b) for a, b in zip(seen_online[i], seen_online[i - 1]))
            assert all(not torch.equal(a, b) for a, b in zip(seen_target[i], seen_target[i - 1]))
    # correlation between online and target eps_in of the wide layer is that of independent draws
    a, b = seen_online[-1][0], seen_target[-1][0]
    assert abs(float(torch.corrcoef(torch.stack([a, b]))[0, 1])) < 0.1


def test_acting_reuses_the_current_noise_and_evaluation_uses_mean_weights():
    agent = _agent()
    obs = np.random.default_rng(3).integers(0, 255, (4, 84, 84), dtype=np.uint8)
    noisy_q = agent.q_values(obs, noisy=True)
    np.testing.assert_array_equal(noisy_q, agent.q_values(obs, noisy=True))  # acting does not redraw noise
    mean_q = agent.q_values(obs, noisy=False)
    agent.resample_noise()
    assert not np.array_equal(noisy_q, agent.q_values(obs, noisy=True))
    np.testing.assert_array_equal(mean_q, agent.q_values(obs, noisy=False))  # noise has no effect on evaluation
    net = agent.online
    with torch.no_grad():  # evaluation equals a forward of the network with all sigmas zeroed
        clone = type(net)(4, 84, 3, 51, 512, 0.5)
        clone.load_state_dict(net.state_dict())
        for layer in clone.noisy_layers().values():
            layer.weight_sigma.zero_()
            layer.bias_sigma.zero_()
        q = (torch.softmax(clone(torch.as_tensor(obs)[None]), -1) * agent.z).sum(-1)[0].numpy()
    np.testing.assert_allclose(mean_q, q, atol=1e-6)
    assert agent.act_greedy(obs) == int(np.argmax(mean_q))


@pytest.mark.parametrize("step", ["plain", "fp32"])
def test_soft_update_blends_parameters_by_tau_and_leaves_noise_buffers_alone(step):
    agent = _agent(update_step=step)
    with torch.no_grad():
        for p in agent.online.parameters():
            p.add_(1.0)
    before_t = [p.clone() for p in agent.target.parameters()]
    online = [p.clone() for p in agent.online.parameters()]
    eps_t, eps_o = _eps(agent.target), _eps(agent.online)
    agent.step.soft_update()
    tau = agent.config.tau
    for t0, o, t1 in zip(before_t, online, agent.target.parameters()):
        torch.testing.assert_close(t1, (1 - tau) * t0 + tau * o, atol=1e-6, rtol=1e-6)
    for a, b in zip(eps_t, _eps(agent.target)):
        assert torch.equal(a, b)
    assert all(not torch.equal(a, b) for a, b in zip(eps_o, _eps(agent.target)))
