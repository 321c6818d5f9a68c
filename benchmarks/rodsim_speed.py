"""Robot commands per second on one core: the default wire in a branching 2D lumen with contact and friction.

The default is the whole wire (issue 12: rollers, valve and the bench set-up's guiding catheter,
bench_jl35); beside it the distal 200 mm driven rigidly at its base (the earlier default), then that
distal model at 50, 100, 200, 400 and 800 nodes (2 mm edges, the extra length inside a straight
guiding catheter) and the fitted exponent k of cost ~ n^k. Targets: the whole wire >= 1,000
commands/s with no rolled-back command (issue 12), the distal wire >= 5,000 and k <= 1.1 (issue 2).
Last line: `commands_per_s=<whole> nodes=<n> failed=<f> distal_commands_per_s=<distal> exponent=<k>`.
Run with `nice python benchmarks/rodsim_speed.py [--commands N]`.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from rodsim_branching_lumen import (CATHETER_INNER_DIAMETER_MM, DEPTH_MM, MM_PER_PX, branching_mask,  # noqa: E402
                                    catheter_path_mm)

from cpu import cpu_info  # noqa: E402

from gwtool.rodsim import Catheter, Command, Device, Lumen2D, Wire  # noqa: E402
from gwtool.rodsim.setup import Setup  # noqa: E402

ACTIONS = (Command(advance_mm=0.4, rotate_deg=0.0), Command(advance_mm=-0.4, rotate_deg=0.0),
           Command(advance_mm=0.0, rotate_deg=33.0))


def command_sequence(n: int, seed: int = 0) -> list[Command]:
    """Random paper actions (forward-biased so the tip explores the branches), kept within 0-50 mm inserted."""
    rng = np.random.default_rng(seed)
    seq, inserted = [], 0.0
    for _ in range(n):
        a = int(rng.choice(3, p=[0.5, 0.2, 0.3]))
        if a == 0 and inserted >= 50.0:
            a = 1
        if a == 1 and inserted <= 0.4:
            a = 0
        inserted += 0.4 if a == 0 else -0.4 if a == 1 else 0.0
        seq.append(ACTIONS[a])
    return seq


def measure(dev: Device, lumen: Lumen2D, cath: Catheter, commands: list[Command], budget_s: float,
            warmup: int = 20, **wire_overrides: float) -> tuple[float, int, float, int, int]:
    """(commands/s, nodes, Newton iterations/command, commands timed, failed commands) after a warm-up;
    timing stops after `budget_s` seconds of wall time (the same command sequence for every size)."""
    wire = Wire(dev, lumen, cath, tip_offset_mm=0.0, seed=0, **wire_overrides)
    for c in commands[:warmup]:
        wire.step(c)
    iters = failed = done = 0
    t0 = time.perf_counter()
    for c in commands[warmup:]:
        failed += not wire.step(c).ok
        iters += wire.newton_iterations
        done += 1
        if time.perf_counter() - t0 > budget_s:
            break
    elapsed = time.perf_counter() - t0
    return done / elapsed, wire.positions.shape[0], iters / done, done, failed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--commands", type=int, default=3000, help="timed commands per configuration (at most)")
    parser.add_argument("--budget", type=float, default=20.0, help="wall seconds per configuration (at most)")
    args = parser.parse_args()
    mask = branching_mask()
    lumen = Lumen2D(mask, MM_PER_PX, DEPTH_MM)
    cath = Catheter(catheter_path_mm(2000.0), inner_diameter_mm=CATHETER_INNER_DIAMETER_MM)
    commands = command_sequence(args.commands + 20)

    print(f"cpu: {cpu_info().describe()}, one core")
    dev = Device.default()
    setup = Setup.default()
    ostium = np.r_[catheter_path_mm()[-1], 0.0]
    whole_cath = Catheter(setup.catheter_path_mm(ostium, (1.0, 0.0, 0.0)), CATHETER_INNER_DIAMETER_MM,
                          mu_s=setup.catheter.mu_s, mu_k=setup.catheter.mu_k)
    rate, nodes, iters, done, whole_failed = measure(dev, lumen, whole_cath, commands, args.budget, drive=setup.drive)
    print(f"whole wire, {setup.name} (default, {dev.name}): {nodes} nodes, {rate:.1f} commands/s over {done} commands, "
          f"{iters:.1f} Newton iterations/command, {whole_failed} failed (rolled back)")
    d_rate, d_nodes, d_iters, d_done, d_failed = measure(dev, lumen, cath, commands, args.budget, length_mm=200.0)
    print(f"distal 200 mm driven at its base: {d_nodes} nodes, {d_rate:.1f} commands/s over {d_done} commands, "
          f"{d_iters:.1f} Newton iterations/command, {d_failed} failed (rolled back)")

    sizes, rates = [], []
    spacing = 2.0
    for n in (50, 100, 200, 400, 800):
        # The same wire at 2 mm edges; the extra length lies in the guiding catheter.
        r, got, it, done, failed = measure(dev, lumen, cath, commands, args.budget, length_mm=(n - 1) * spacing,
                                           tip_spacing_mm=spacing, shaft_spacing_mm=spacing)
        sizes.append(got)
        rates.append(r)
        print(f"  {got:4d} nodes (2 mm edges): {r:8.1f} commands/s, {1e3 / r:8.2f} ms/command over {done} commands, "
              f"{it:.1f} Newton it/command, {failed} failed")
    k = float(np.polyfit(np.log(sizes), np.log(1.0 / np.asarray(rates)), 1)[0])
    print(f"fitted cost ~ n^k over {sizes}: k = {k:.3f}  (targets: whole >= 1000 commands/s, none failed; "
          f"distal >= 5000; k <= 1.1)")
    print(f"commands_per_s={rate:.0f} nodes={nodes} failed={whole_failed} distal_commands_per_s={d_rate:.0f} exponent={k:.3f}")


if __name__ == "__main__":
    main()
