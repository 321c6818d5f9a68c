"""Identifiability of the calibration at full size: a robot log simulated at known set-up values on lad2d
(the paper's trained-agent command mix, seeded), the fit started elsewhere, through `gwtool calibrate`'s
library API on the given number of worker processes.

Known values: channel depth 2.2 mm (the phantom's own is 3 mm) and a roller normal force of 1.8 N, in
the partial-slip range of the bench_jl35 rollers (mu_s 0.25: they slip above 0.45 N of push). The fit
starts at 3.0 mm and 2.6 N. Prints the fitted values beside the truth, the count-weighted TV before
and after, and last `tv_before=... tv_after=... param_error_max=... trials=... wall_min=...` where
param_error_max is the largest error as a fraction of its search range (recovered: <= 0.10, and TV
after under a fifth of TV before).
Run with `nice python benchmarks/calibrate_recovery.py [--episodes 4 --steps 150 --trials 60 --workers 2]`.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))

TOLERANCE = 0.10  # recovered: every parameter within 10 % of its search range, and TV after < TV before / 5
TRUTH = {"phantom.depth_mm": 2.2, "drive.rollers.normal_force_n": 1.8}
FREE = {"phantom.depth_mm": (1.5, 5.0, 3.0), "drive.rollers.normal_force_n": (1.0, 4.0, 2.6)}


def main() -> None:
    from cpu import cpu_info

    from gwtool.calibrate.parameters import apply_values
    from gwtool.calibrate.run import calibrate
    from gwtool.calibrate.synthetic import mixed_commands, write_simulated_log
    from gwtool.phantom.cache import load_cached
    from gwtool.rodsim.setup import Setup

    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--trials", type=int, default=60)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None, help="keep the log, study and report here")
    args = ap.parse_args()
    print(f"cpu: {cpu_info().model}")
    folder = args.out or Path(tempfile.mkdtemp(prefix="calibrate_recovery_"))
    folder.mkdir(parents=True, exist_ok=True)
    ph = load_cached("lad2d")
    t0 = time.perf_counter()
    write_simulated_log(folder / "log.csv", ph, apply_values(Setup.default(), TRUTH),
                        mixed_commands(args.episodes, args.steps, seed=7), deadband_px=1.0)
    print(f"target: {args.episodes} episodes x {args.steps} commands simulated in {time.perf_counter() - t0:.1f} s")
    lines = [f"  {k}: {{low: {lo}, high: {hi}, start: {s}}}" for k, (lo, hi, s) in FREE.items()]
    (folder / "cal.yaml").write_text("setup: bench_jl35\nparameters:\n" + "\n".join(lines) + "\n")
    t1 = time.perf_counter()
    res = calibrate(folder / "log.csv", folder / "cal.yaml", folder / "out", trials=args.trials,
                    workers=args.workers, progress=sys.stderr.isatty())
    wall = time.perf_counter() - t1
    rep = res.report
    errors = []
    for p in rep["parameters"]:
        lo, hi, _ = FREE[p["path"]]
        err = abs(p["calibrated"] - TRUTH[p["path"]])
        errors.append(err / (hi - lo))
        print(f"{p['path']}: truth {TRUTH[p['path']]:g}, start {p['start']:g}, fitted {p['calibrated']:.4g} "
              f"(error {err:.3g}, {100 * err / (hi - lo):.1f} % of the range)")
    print(f"loss {rep['loss']['before']:.4f} -> {rep['loss']['after']:.4f}; trials {rep['trials']}; "
          f"report {res.out / 'report.md'}")
    ok = max(errors) <= TOLERANCE and rep["tv"]["after"] < rep["tv"]["before"] / 5
    print(f"recovered within {100 * TOLERANCE:.0f} % of each range: {'yes' if ok else 'NO'}")
    print(f"tv_before={rep['tv']['before']:.4f} tv_after={rep['tv']['after']:.4f} "
          f"param_error_max={max(errors):.4f} trials={rep['trials']['completed']} wall_min={wall / 60:.2f}")


if __name__ == "__main__":
    main()
