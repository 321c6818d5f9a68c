"""Updates per second of gwtool's RainbowAgent against a plain implementation of the same network.

All variants learn from the same prioritised replay (batch 32, 1-step + 10-step C51 terms, DQfD margin
on demonstration rows, grad clip, soft target update). The textbook reference materialises the noisy
weights, runs every forward separately in float32 and uses torch's default Adam; "ours" is the update
step "auto" picks on this CPU (gwtool.agent.update). Rounds of the variants alternate in one process so
that the shared CPU's load hits all alike; CPU-time rates discount time slices lost to other processes.
FLOPs per update are counted (matrix products and convolutions) on one reference update; the share of
peak uses benchmarks/cpu.py. `--stage` also times the P2 environment and acting, and estimates the wall
time of one 1000-episode proximal stage from the measured rates.
Usage: python benchmarks/agent_speed.py [--threads 1] [--rounds 5] [--updates 12] [--stage]
"""

from __future__ import annotations

import os

# two intra-op threads spin-wait at OpenMP barriers and collapse when other processes use the CPU; passive
# waiting avoids it (read by libgomp when torch loads, so before the import)
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import argparse
import copy
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.utils.flop_counter import FlopCounterMode

from gwtool.agent import AgentConfig, RainbowAgent, bf16_supported
from gwtool.agent.loss import dqfd_loss, expected_q, project_floor_ceil
from gwtool.agent.network import RainbowNetwork
from gwtool.agent.update import choose_step

sys.path.insert(0, str(Path(__file__).parent))
from cpu import cpu_info, sgemm_rate  # noqa: E402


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


def rate(fn, n: int) -> tuple[float, float, float]:
    """Calls per second of wall-clock time, of this process's CPU time and of the calling thread's CPU time.

    The calling thread runs every serial part and its share of each parallel one, so its CPU time per
    call is what a call takes on an otherwise idle machine, also while other processes share the CPU.
    """
    t0, c0, m0 = time.perf_counter(), time.process_time(), time.thread_time()
    for _ in range(n):
        fn()
    return n / (time.perf_counter() - t0), n / (time.process_time() - c0), n / (time.thread_time() - m0)


def flops_per_update(agent: RainbowAgent) -> tuple[float, dict[str, float]]:
    """FLOPs of one reference update (5 forwards of 32 stacks, 1 backward), by operator."""
    reference = PlainLearner(agent)
    with FlopCounterMode(display=False) as counter:
        reference.update()
    counts = counter.get_flop_counts().get("Global", {})
    return float(counter.get_total_flops()), {str(op).removeprefix("aten."): float(f) for op, f in counts.items()}


def stage_costs(agent: RainbowAgent, steps: int = 200) -> tuple[float, float, float, float]:
    """(env, act) seconds per step of the P2 environment (random actions): main-thread CPU, then wall each."""
    from gwtool.train.envs import make_env
    from gwtool.train.presets import compose_config

    env = make_env(compose_config("P2", episodes=1, seed=0))
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    env_cpu = env_wall = act_cpu = act_wall = 0.0
    for _ in range(steps):
        t0, c0 = time.perf_counter(), time.thread_time()
        agent.act(obs)
        t1, c1 = time.perf_counter(), time.thread_time()
        obs, _, terminated, truncated, _ = env.step(int(rng.integers(3)))
        if terminated or truncated:
            obs, _ = env.reset(seed=int(rng.integers(1 << 31)))
        act_wall, act_cpu = act_wall + t1 - t0, act_cpu + c1 - c0
        env_wall, env_cpu = env_wall + time.perf_counter() - t1, env_cpu + time.thread_time() - c1
    env.close()
    return env_cpu / steps, env_wall / steps, act_cpu / steps, act_wall / steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--updates", type=int, default=12)
    ap.add_argument("--stage", action="store_true", help="also time env + acting and estimate a 1000-episode stage")
    ap.add_argument("--stage-steps", type=int, default=150_000, help="environment steps of the stage (after the fill)")
    ap.add_argument("--fill-steps", type=int, default=10_000)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    cpu = cpu_info()
    print(f"cpu: {cpu.describe()}")
    print(f"torch {torch.__version__}: intra-op threads {torch.get_num_threads()}, inter-op {torch.get_num_interop_threads()}, "
          f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}, "
          f"OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY', 'unset')}, mkldnn bf16 {bf16_supported()}, "
          f"load average {os.getloadavg()[0]:.2f}")
    auto = choose_step(AgentConfig())
    ours = f"ours (update step '{auto}')"
    variants = {ours: AgentConfig(buffer_size=4000)}
    if auto != "fp32":
        variants["fp32 step"] = AgentConfig(buffer_size=4000, update_step="fp32")
    variants[f"{auto} step + target forward on a helper thread"] = AgentConfig(buffer_size=4000, parallel_target=True)
    variants["plain step (the agent's reference)"] = AgentConfig(buffer_size=4000, update_step="plain")
    agents = {name: filled_agent(cfg) for name, cfg in variants.items()}
    flops, by_op = flops_per_update(filled_agent(AgentConfig(buffer_size=4000, update_step="plain")))
    plain = PlainLearner(filled_agent(AgentConfig(buffer_size=4000, update_step="plain")))
    reference = "textbook reference"
    runners = {**{n: a.update for n, a in agents.items()}, reference: plain.update}
    for fn in runners.values():  # warm-up (allocator, oneDNN primitive caches, compilation)
        rate(fn, 3)
    rates: dict[str, list[tuple[float, float, float]]] = {n: [] for n in runners}  # (wall, process CPU, main thread)
    for _ in range(args.rounds):
        for name, fn in runners.items():
            rates[name].append(rate(fn, args.updates))
    med = {name: [statistics.median(r[i] for r in rs) for i in range(3)] for name, rs in rates.items()}
    print("updates per second, median over rounds: of wall-clock time | of process CPU time | of main-thread CPU time")
    print("(the last estimates an idle machine: the main thread runs the serial parts and its share of the parallel ones,\n"
          " so its CPU time is the critical path when the other threads keep up; an optimistic bound)")
    for name, (wall, per_cpu, per_main) in med.items():
        helper = name in agents and agents[name].config.parallel_target
        # the main thread's CPU time is the critical path only while every thread has a core of its own
        idle = (f"{per_main:6.2f} idle ({1000 / per_main:6.1f} ms)" if torch.get_num_threads() * (1 + helper) <= cpu.cores
                else "  n/a (more threads than cores)")
        print(f"{name:52s} {wall:6.2f} wall | {per_cpu:6.2f} per CPU-s | {idle} "
              f"(wall rounds: {', '.join(f'{r[0]:.1f}' for r in rates[name])})")
    # speedups are medians of per-round ratios: each round times all variants back to back under similar load
    speedup = [statistics.median(o[i] / r[i] for o, r in zip(rates[ours], rates[reference])) for i in range(3)]
    ups, ups_cpu, ups_idle = med[ours]

    sgemm = sgemm_rate()
    nominal = cpu.nominal_peak_gflops()
    peak = max(nominal, sgemm * cpu.cores)
    print(f"work: {flops / 1e9:.3f} GFLOP per update ({', '.join(f'{k} {v / 1e9:.2f}' for k, v in by_op.items())})")
    print(f"peak: {cpu.cores} cores x {cpu.flop_per_cycle} FLOP/cycle x {cpu.clock_ghz:.2f} GHz = {nominal:.1f} GFLOP/s; "
          f"one thread sustains {sgemm:.1f} GFLOP/CPU-s in a 1024^3 sgemm -> peak taken as {peak:.1f} GFLOP/s")
    for label, u in (("wall-clock, as measured now", ups), ("idle machine (main-thread rate)", ups_idle)):
        print(f"ours, {label}: {flops * u / 1e9:.1f} GFLOP/s = {flops * u / 1e9 / peak:.1%} of the CPU's peak")
    print(f"per CPU-second: {flops * ups_cpu / 1e9:.1f} GFLOP = {flops * ups_cpu / 1e9 / (peak / cpu.cores):.1%} of one core's peak")
    print(f"30 updates/s would need {30 * flops / 1e9:.0f} GFLOP/s ({30 * flops / 1e9 / peak:.0%} of peak)")
    summary = (f"speedup={speedup[0]:.2f} updates_per_s={ups:.2f} reference_updates_per_s={med[reference][0]:.2f} "
               f"cpu_time_speedup={speedup[1]:.2f} idle_speedup={speedup[2]:.2f} idle_updates_per_s={ups_idle:.2f} "
               f"gflop_per_update={flops / 1e9:.3f} idle_gflops={flops * ups_idle / 1e9:.1f} "
               f"idle_peak_share={flops * ups_idle / 1e9 / peak:.3f}")
    if args.stage:
        env_main, env_wall, act_main, act_wall = stage_costs(agents[ours])
        n_updates = args.stage_steps // AgentConfig().update_every
        steps = args.fill_steps + args.stage_steps
        print(f"P2 env step {env_wall * 1e3:.2f} ms wall / {env_main * 1e3:.2f} ms main-thread CPU; act {act_wall * 1e3:.2f} ms "
              f"wall / {act_main * 1e3:.2f} ms main-thread CPU")
        for label, e, a, u in (("wall-clock rates as measured now", env_wall, act_wall, 1 / ups),
                               ("main-thread rates (an otherwise idle machine)", env_main, act_main, 1 / ups_idle)):
            minutes = (steps * e + args.stage_steps * a + n_updates * u) / 60
            print(f"stage estimate from {label}: {args.fill_steps} fill + {args.stage_steps} steps, {n_updates} updates: "
                  f"env {steps * e / 60:.1f} + act {args.stage_steps * a / 60:.1f} + updates {n_updates * u / 60:.1f} "
                  f"= {minutes:.1f} min")
        summary += f" idle_stage_min={(steps * env_main + args.stage_steps * act_main + n_updates / ups_idle) / 60:.1f}"
    print(f"load_average_end={os.getloadavg()[0]:.2f}")
    print(summary)


if __name__ == "__main__":
    main()
