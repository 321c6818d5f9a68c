"""Updates per second of gwtool's RainbowAgent against a plain implementation of the same network.

Both learn from the same prioritised replay (batch 32, 1-step + 10-step C51 terms, DQfD margin on
demonstration rows, grad clip, soft target update). The plain reference materialises the noisy
weights, runs every forward separately in float32 NCHW and uses torch's default Adam. Rounds of
the two alternate in one process so that the shared CPU's load hits both alike.
Usage: python benchmarks/agent_speed.py [--threads 1] [--rounds 5] [--updates 15]
"""

from __future__ import annotations

import argparse
import copy
import os
import platform
import statistics
import subprocess
import time

import numpy as np
import torch
from torch import nn

from gwtool.agent import AgentConfig, RainbowAgent, bf16_supported
from gwtool.agent.loss import dqfd_loss, expected_q, project_floor_ceil
from gwtool.agent.network import RainbowNetwork


class PlainNoisyLinear(nn.Module):
    """Textbook noisy layer: W = mu + sigma * (eps_out outer eps_in) materialised every forward."""

    def __init__(self, src) -> None:
        super().__init__()
        self.weight_mu = nn.Parameter(src.weight_mu.detach().clone())
        self.weight_sigma = nn.Parameter(src.weight_sigma.detach().clone())
        self.bias_mu = nn.Parameter(src.bias_mu.detach().clone())
        self.bias_sigma = nn.Parameter(src.bias_sigma.detach().clone())
        self.register_buffer("weight_eps", torch.zeros_like(src.weight_mu))
        self.register_buffer("bias_eps", torch.zeros_like(src.bias_mu))

    def reset_noise(self) -> None:
        def f(n):
            x = torch.randn(n)
            return x.sign() * x.abs().sqrt()

        eps_in, eps_out = f(self.weight_mu.shape[1]), f(self.weight_mu.shape[0])
        self.weight_eps.copy_(torch.outer(eps_out, eps_in))
        self.bias_eps.copy_(eps_out)

    def forward(self, x):
        w = self.weight_mu + self.weight_sigma * self.weight_eps
        return nn.functional.linear(x, w, self.bias_mu + self.bias_sigma * self.bias_eps)


class PlainNetwork(nn.Module):
    """The same architecture and initial weights as gwtool's RainbowNetwork, written plainly."""

    def __init__(self, src: RainbowNetwork) -> None:
        super().__init__()
        self.features = copy.deepcopy(src.features)
        self.vh, self.vo = PlainNoisyLinear(src.value_hidden), PlainNoisyLinear(src.value_out)
        self.ah, self.ao = PlainNoisyLinear(src.adv_hidden), PlainNoisyLinear(src.adv_out)
        self.n_actions, self.atoms = src.n_actions, src.atoms

    def reset_noise(self) -> None:
        for m in (self.vh, self.vo, self.ah, self.ao):
            m.reset_noise()

    def forward(self, obs):
        h = self.features(obs.float() / 255.0)
        v = self.vo(torch.relu(self.vh(h))).view(-1, 1, self.atoms)
        a = self.ao(torch.relu(self.ah(h))).view(-1, self.n_actions, self.atoms)
        return v + a - a.mean(1, keepdim=True)


class PlainLearner:
    """Reference update: separate forwards, floor/ceil projection, clip_grad_norm_, default Adam, loop soft update."""

    def __init__(self, agent: RainbowAgent) -> None:
        c = agent.config
        self.c, self.replay, self.z = c, agent.replay, agent.z
        self.online = PlainNetwork(agent.online)
        self.target = copy.deepcopy(self.online)
        self.opt = torch.optim.Adam(self.online.parameters(), lr=c.lr, eps=c.adam_eps, weight_decay=c.weight_decay)

    def target_dist(self, next_obs, returns, discounts, done):
        with torch.no_grad():
            best = expected_q(self.online(next_obs), self.z).argmax(1)
            p = torch.softmax(self.target(next_obs), -1)[torch.arange(len(best)), best]
            return project_floor_ceil(p, returns, discounts, done, self.z)

    def update(self) -> None:
        c = self.c
        batch = self.replay.sample(c.batch_size)
        self.online.reset_noise()
        self.target.reset_noise()
        m1 = self.target_dist(batch.next_obs_1, batch.rewards, torch.full_like(batch.rewards, c.gamma), batch.done_1)
        mn = self.target_dist(batch.next_obs_n, batch.returns_n, batch.discount_n, batch.done_n)
        terms = dqfd_loss(self.online(batch.obs), batch.actions, m1, mn, batch.weights, batch.is_demo, self.z, c.margin)
        self.opt.zero_grad()
        terms.total.backward()
        nn.utils.clip_grad_norm_(self.online.parameters(), c.grad_clip)
        self.opt.step()
        with torch.no_grad():
            for tp, p in zip(self.target.parameters(), self.online.parameters()):
                tp.mul_(1 - c.tau).add_(p, alpha=c.tau)
        self.replay.update_priorities(batch.indices, terms.priorities.numpy())


OURS = "ours (bf16 + channels_last + compiled fused step)"


def cpu_model() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        flags = next((l for l in out.splitlines() if l.startswith("Flags")), "")
        name = next((l.split(":", 1)[1].strip() for l in out.splitlines() if l.startswith("Model name")), "?")
        extras = [f for f in ("avx512f", "avx512_bf16", "amx_bf16", "amx_tile") if f" {f}" in flags]
        return f"{name} ({os.cpu_count()} CPUs; {' '.join(extras)})"
    except (OSError, subprocess.CalledProcessError):
        return platform.processor() or "unknown"


def filled_agent(config: AgentConfig, seed: int = 0) -> RainbowAgent:
    """An agent whose replay holds 20 agent episodes and 4 demonstration episodes of random frames."""
    agent = RainbowAgent(config)
    rng = np.random.default_rng(seed)
    frame = lambda: rng.integers(0, 255, (84, 84), dtype=np.uint8)  # noqa: E731
    for ep in range(20):
        agent.replay.start_episode(frame())
        for t in range(100):
            agent.replay.add(int(rng.integers(3)), -0.001, frame(), t == 99 and ep % 3 == 0, t == 99 and ep % 3 != 0)
    for _ in range(4):
        frames = np.stack([frame() for _ in range(101)])
        agent.replay.add_demo_episode(frames, rng.integers(0, 3, 100), np.full(100, -0.001), True, False)
    return agent


def rate(fn, n: int) -> tuple[float, float]:
    """(updates per wall-clock second, updates per second of this process's CPU time)."""
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n):
        fn()
    return n / (time.perf_counter() - t0), n / (time.process_time() - c0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--updates", type=int, default=12)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    print(f"cpu: {cpu_model()}")
    print(f"torch {torch.__version__}: intra-op threads {torch.get_num_threads()}, inter-op {torch.get_num_interop_threads()}, "
          f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}, mkldnn bf16 {bf16_supported()}, "
          f"load average {os.getloadavg()[0]:.2f}")
    variants = {
        OURS: AgentConfig(buffer_size=4000),
        "ours + target forward on a second thread": AgentConfig(buffer_size=4000, parallel_target=True),
        "ours, bf16 autocast without the compiled step": AgentConfig(buffer_size=4000, fused_step=False),
        "ours, float32 (factored noise, fused Adam, shared passes)": AgentConfig(buffer_size=4000, precision="fp32", channels_last=False),
    }
    agents = {name: filled_agent(cfg) for name, cfg in variants.items()}
    plain = PlainLearner(filled_agent(AgentConfig(buffer_size=4000, precision="fp32", channels_last=False)))
    runners = {**{n: a.update for n, a in agents.items()}, "plain reference": plain.update}
    for fn in runners.values():  # warm-up (allocator, oneDNN primitive caches)
        rate(fn, 3)
    rates: dict[str, list[float]] = {n: [] for n in runners}
    cpu_rates: dict[str, list[float]] = {n: [] for n in runners}
    for _ in range(args.rounds):
        for name, fn in runners.items():
            wall, cpu = rate(fn, args.updates)
            rates[name].append(wall)
            cpu_rates[name].append(cpu)
    print("median over rounds; CPU-time rates discount time slices lost to other processes on a shared machine")
    for name, rs in rates.items():
        med, cpu = statistics.median(rs), statistics.median(cpu_rates[name])
        print(f"{name:58s} {med:6.2f} updates/s {1000 / med:7.1f} ms/update | {cpu:6.2f} per CPU-s "
              f"(rounds: {', '.join(f'{r:.1f}' for r in rs)})")
    ours, ref = statistics.median(rates[OURS]), statistics.median(rates["plain reference"])
    # the speedup is the median of per-round ratios: each round times both back to back under similar load
    speedup = statistics.median(o / r for o, r in zip(rates[OURS], rates["plain reference"]))
    cpu_speedup = statistics.median(o / r for o, r in zip(cpu_rates[OURS], cpu_rates["plain reference"]))
    print(f"cpu_time_speedup={cpu_speedup:.2f} load_average_end={os.getloadavg()[0]:.2f}")
    print(f"speedup={speedup:.2f} updates_per_s={ours:.2f} reference_updates_per_s={ref:.2f}")


if __name__ == "__main__":
    main()
