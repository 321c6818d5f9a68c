"""GuidewireEnv steps per second with the focus-window rendering, on one core and with 2 async envs.

Actions follow the paper's weighted random action for the proximal stage (forward/backward/rotate =
0.4/0.2/0.4), resets included. Side by side: the bare rodsim command rate on the same wire, so the
environment's own overhead (rendering, task logic, info) shows as a ratio. Target: >= 2000 steps/s.
Last line: `steps_per_s=<one env> steps_per_s_2env=<two async envs>`.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

WRA = np.array([0.4, 0.2, 0.4])


def _pin_one_core() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})


def one_env(steps: int, seed: int) -> tuple[float, float, dict[str, int], float]:
    """(env steps/s, bare wire commands/s, episode endings by reason, env overhead us/step) on one core."""
    from gwtool.env import GuidewireEnv
    from gwtool.rodsim import Command

    env = GuidewireEnv(phantom="lad2d", stage="proximal", seed=seed)
    rng = np.random.default_rng(seed)
    actions = rng.choice(3, size=steps, p=WRA)
    env.reset(seed=seed)
    endings: dict[str, int] = {}
    physics_cpu = 0.0
    step = env.wire.step
    def timed(command):
        # CPU time of this process: robust to other processes sharing the cores.
        nonlocal physics_cpu
        t = time.process_time()
        step(command)
        physics_cpu += time.process_time() - t
    env.wire.step = timed  # measure the physics share inside env.step
    t0, c0 = time.perf_counter(), time.process_time()
    for a in actions:
        _, _, term, trunc, info = env.step(int(a))
        if term or trunc:
            endings[info["terminal_reason"]] = endings.get(info["terminal_reason"], 0) + 1
            env.reset()
    total = time.perf_counter() - t0
    cpu = time.process_time() - c0
    del env.wire.step
    env_rate = steps / total
    overhead_us = (cpu - physics_cpu) / steps * 1e6
    # The same kind of command stream on the bare wire (no rendering, no task), from the start state.
    env.reset(seed=seed)
    wire = env.wire
    cmds = [Command(advance_mm=0.4, rotate_deg=0.0), Command(advance_mm=-0.4, rotate_deg=0.0), Command(advance_mm=0.0, rotate_deg=33.0)]
    start = wire.snapshot()
    t0 = time.perf_counter()
    for k, a in enumerate(actions):
        wire.step(cmds[int(a)])
        if k % 200 == 199:
            wire.restore(start)
    wire_rate = steps / (time.perf_counter() - t0)
    return env_rate, wire_rate, endings, overhead_us


def _make():
    from gwtool.env import GuidewireEnv

    return GuidewireEnv(phantom="lad2d", stage="proximal", seed=0)


def two_async(steps: int, seed: int) -> float:
    """Total env steps/s of a 2-env AsyncVectorEnv (autoreset)."""
    from gymnasium.vector import AsyncVectorEnv

    venv = AsyncVectorEnv([_make, _make])
    try:
        venv.reset(seed=seed)
        rng = np.random.default_rng(seed)
        n = steps // 2
        actions = rng.choice(3, size=(n, 2), p=WRA)
        t0 = time.perf_counter()
        for a in actions:
            venv.step(a)
        return 2 * n / (time.perf_counter() - t0)
    finally:
        venv.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=6000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rate2 = two_async(args.steps, args.seed)
    _pin_one_core()
    rate1, wire_rate, endings, overhead_us = one_env(args.steps, args.seed)
    ends = ", ".join(f"{k} {v}" for k, v in sorted(endings.items())) or "none"
    print(f"one env, one core: {rate1:,.0f} steps/s over {args.steps} steps, rendering on (episode endings: {ends})")
    print(f"env's own work (rendering, task, info, reset; CPU time): {overhead_us:.0f} us/step -> at most {1e6 / overhead_us:,.0f} steps/s")
    print(f"bare rodsim wire, same command mix: {wire_rate:,.0f} commands/s; env/wire ratio {rate1 / wire_rate:.2f}")
    print(f"2 AsyncVectorEnv envs: {rate2:,.0f} steps/s total ({rate2 / rate1:.2f}x one env; {os.cpu_count()} cores)")
    print(f"target >= 2000 steps/s on one env: {'met' if rate1 >= 2000 else 'NOT met'}"
          f" (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores: other work inflates wall times)")
    print(f"steps_per_s={rate1:.0f} steps_per_s_2env={rate2:.0f}")


if __name__ == "__main__":
    main()
