"""Command-to-tip motion on lad2d as the robot's camera sees it (issue 12), today's model beside the whole wire.

A fixed command mix like a trained agent's (80 % forward, 5 % backward, 15 % rotate, drawn i.i.d. from
a seeded generator) drives GuidewireEnv on every target of lad2d for a few dozen seeded episodes each;
the tip is seen through an emulated camera (0.17 mm/px) by a tracker that reports a move only beyond a
3 px deadband (gwtool.stats.motion). Per model, zone and command: the shares of visible displacement
0 / 1-2 / 3-5 / 6-10 / >10 camera px; the share of four-forward runs with no visible move; the tip's
true advance per forward (5th / 50th / 95th percentile, mm). The real robot (issue 12): a forward moves
the tip visibly in fewer than half of the commands, still four-forward runs are common, a rotation
moves it visibly in a small minority but now and then whips (> 10 px).

Models: `distal` (the distal 200 mm driven rigidly at its base: today's model) and `whole` (the whole
wire from the rollers: the default). Last line, for the last model:
`p_visible_F=... p_visible_R=... p_jump_R=... ffff_still=...`.
Run with `nice python benchmarks/motion_fidelity.py [--episodes 24 --steps 300]`.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cpu import cpu_info  # noqa: E402

from gwtool.env import GuidewireEnv  # noqa: E402
from gwtool.phantom.cache import load_cached as load_phantom  # noqa: E402
from gwtool.runs.trajectories import Trajectory  # noqa: E402
from gwtool.stats.motion import COMMANDS, DISPLACEMENT_BINS, MotionStats  # noqa: E402

MIX = (0.80, 0.05, 0.15)  # forward, backward, rotate
MODELS = {"distal": {"length_mm": 200.0}, "whole": {}}


def run_model(name: str, phantom, episodes: int, steps: int, seed: int, camera_mm_per_px: float, deadband: float,
              setup: str | None) -> tuple[MotionStats, np.ndarray, int, float, int]:
    """(motion counts, true tip advance per forward [mm], commands, CPU s, failed commands) of one model."""
    stats = MotionStats(deadband=deadband)
    zone_of = phantom.zone_of
    scale = float(phantom.mm_per_px) / camera_mm_per_px
    advance: list[float] = []
    commands = failed = 0
    cpu = 0.0
    for ti, target in enumerate(phantom.targets):
        env = GuidewireEnv(phantom=phantom, stage=None, targets=[target], seed=seed, max_steps=steps,
                           config={"wire": MODELS[name]}, setup=setup, report_wall_time=False)
        for ep in range(episodes):
            rng = np.random.default_rng([seed, ti, ep])
            env.reset(seed=seed + 1000 * ti + ep)
            tips_px, tips_mm, actions = [env.tip_px.copy()], [env.wire.tip_position.copy()], []
            done = False
            while not done and len(actions) < steps:
                a = int(rng.choice(3, p=MIX))
                t0 = time.process_time()
                _, _, term, trunc, info = env.step(a)
                cpu += time.process_time() - t0
                commands += 1
                failed += info.get("terminal_reason") == "sim_error"
                done = term or trunc
                actions.append(a)
                tips_px.append(env.tip_px.copy())
                tips_mm.append(env.wire.tip_position.copy())
            tip_mm = np.asarray(tips_mm)
            acts = np.asarray(actions)
            step_mm = np.linalg.norm(np.diff(tip_mm, axis=0), axis=1)
            advance += step_mm[acts == 0].tolist()
            stats.add(Trajectory(ep, np.asarray(tips_px), acts, target, None, Path(f"episode_{ep:05d}.npz")),
                      zone_of, scale)
        env.close()
    return stats, np.asarray(advance), commands, cpu, failed


def print_table(name: str, st: MotionStats) -> None:
    print(f"\n[{name}] visible tip displacement per command, camera px (share of commands)")
    print(f"  {'zone':<9} {'cmd':<3} {'n':>6}  " + "  ".join(f"{b + ' px':>8}" for b in DISPLACEMENT_BINS))
    for zone in sorted(st.displacement, key=lambda z: (z != "all", z)):
        for c in COMMANDS:
            counts = st.displacement[zone][c]
            n = int(counts.sum())
            cells = "  ".join(f"{100 * v / n:7.1f}%" if n else f"{'-':>8}" for v in counts)
            print(f"  {zone:<9} {c:<3} {n:6d}  {cells}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=24, help="episodes per target")
    parser.add_argument("--steps", type=int, default=300, help="commands per episode at most")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--camera-mm-per-px", type=float, default=0.17)
    parser.add_argument("--deadband", type=float, default=3.0, help="tracker deadband, camera px")
    parser.add_argument("--models", default="distal,whole", help="comma-separated: distal, whole")
    parser.add_argument("--setup", default=None, help="set-up preset or YAML for the whole wire (default: bench_jl35)")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="override a set-up field, e.g. --set wire.vessel_mu_s=0.2 (repeatable)")
    args = parser.parse_args()
    if args.set:
        from gwtool.rodsim.setup import load_setup

        changes = {}
        for item in args.set:
            key, _, value = item.partition("=")
            changes[key] = float(value)
        args.setup = load_setup(args.setup).replace(**changes)
    phantom = load_phantom("lad2d")
    print(f"cpu: {cpu_info().describe()}, one core")
    print(f"lad2d, targets {', '.join(phantom.targets)}; {args.episodes} episodes x <= {args.steps} commands each; "
          f"mix F/B/R {MIX}; camera {args.camera_mm_per_px} mm/px, deadband {args.deadband} px")
    summary = {}
    for name in [m.strip() for m in args.models.split(",") if m.strip()]:
        if name not in MODELS:
            raise SystemExit(f"unknown model {name!r} (use {', '.join(MODELS)})")
        st, adv, n, cpu, failed = run_model(name, phantom, args.episodes, args.steps, args.seed,
                                            args.camera_mm_per_px, args.deadband, args.setup)
        print_table(name, st)
        p5, p50, p95 = np.percentile(adv, [5, 50, 95]) if adv.size else (np.nan,) * 3
        summary[name] = s = st.summary()
        print(f"  four-forward runs: {st.ffff_runs}, still: {100 * s['ffff_still']:.1f}%")
        print(f"  tip advance per forward (true, mm): p5 {p5:.3f}  p50 {p50:.3f}  p95 {p95:.3f}")
        print(f"  {n} commands, {failed} failed (rolled back), {1e3 * cpu / max(n, 1):.1f} ms CPU per env step")
    print("\nsummary          p_visible_F  p_visible_R  p_jump_R  ffff_still")
    for name, s in summary.items():
        print(f"  {name:<14} {s['p_visible_F']:11.3f}  {s['p_visible_R']:11.3f}  {s['p_jump_R']:8.3f}  {s['ffff_still']:10.3f}")
    last = summary[list(summary)[-1]]
    print(" ".join(f"{k}={v:.3f}" for k, v in last.items()))


if __name__ == "__main__":
    main()
