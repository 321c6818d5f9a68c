"""Learning speed of the P2 preset (WRA fill only) on lad2d against the paper's robot (Table 2, P2).

Trains `gwtool train --preset P2` for --episodes (default 1000) and reports the episode at which the
moving success rate over the last --window (100) episodes first reaches 95 % and 99 % (only full
windows count: the earliest possible value is episode 100), the steps over the last 100 episodes and
the wall time of the whole run (fill included). The paper's real robot: 95 % at episode 188, 99 % at
216, 63.1 +- 19.4 steps over the last 100 episodes, about 4.5 h per run. Target: at least as good in
under 20 minutes. `--run DIR` only analyses an existing run folder; `--resume` continues --out.

Last line: ep95=<episode> ep99=<episode> steps_last100=<mean> wall_min=<minutes>
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from cpu import cpu_info  # noqa: E402

PAPER = {"ep95": 188, "ep99": 216, "steps_last100": 63.1, "steps_sd": 19.4, "wall_min": 270.0}


def first_reaching(success: np.ndarray, level: float, window: int) -> int | None:
    """1-based episode at which the mean over the last `window` episodes first reaches `level`."""
    if len(success) < window:
        return None
    means = np.convolve(success.astype(float), np.ones(window) / window, mode="valid")
    hits = np.nonzero(means >= level - 1e-12)[0]
    return int(hits[0] + window) if hits.size else None


def analyse(run: Path, window: int) -> dict:
    with open(run / "episodes.csv", newline="") as fh:
        rows = sorted(csv.DictReader(fh), key=lambda r: int(r["episode"]))
    success = np.array([r["success"] in ("1", "true", "True") for r in rows])
    steps = np.array([int(r["steps"]) for r in rows], float)
    last = steps[-100:]
    first = steps[:100]
    return {
        "steps_first100": float(first.mean()) if len(first) else float("nan"),
        "steps_first_sd": float(first.std(ddof=1)) if len(first) > 1 else 0.0,
        "episodes": len(rows),
        "ep95": first_reaching(success, 0.95, window),
        "ep99": first_reaching(success, 0.99, window),
        "steps_last100": float(last.mean()) if len(last) else float("nan"),
        "steps_sd": float(last.std(ddof=1)) if len(last) > 1 else 0.0,
        "success_last100": float(success[-100:].mean()) if len(success) else float("nan"),
        "episode_wall_min": float(sum(float(r["wall_time_s"]) for r in rows) / 60.0),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--fill-steps", type=int, default=None, help="default: the preset's 10,000")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--window", type=int, default=100)
    parser.add_argument("--out", type=Path, default=Path("runs/bench-learn-proximal"))
    parser.add_argument("--run", type=Path, default=None, help="analyse this run folder instead of training")
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args()

    wall_min = None
    counters = None
    if args.run is None:
        from gwtool.train.loop import train
        from gwtool.train.presets import compose_config

        t0 = time.perf_counter()
        if args.resume:
            result = train(None, args.out, resume=True, episodes=args.episodes, progress=not args.no_progress)
        else:
            cfg = compose_config("P2", episodes=args.episodes, seed=args.seed, fill_steps=args.fill_steps,
                                 threads=args.threads)
            result = train(cfg, args.out, progress=not args.no_progress)
        wall_min = (time.perf_counter() - t0) / 60.0
        run = args.out
        counters = None if args.resume else result.counters  # a resumed run counts earlier work too
        print(result.summary())
    else:
        run = args.run
    m = analyse(run, args.window)
    if wall_min is None:
        wall_min = m["episode_wall_min"]
    import torch

    print(f"cpu: {cpu_info().describe()}, torch threads {torch.get_num_threads()}")
    if counters is not None:
        print(f"work: {counters.fill_steps} fill steps, {counters.train_steps} training steps, {counters.updates} updates "
              f"({counters.updates / (wall_min * 60):.2f} updates per second of the whole run)")
    print(f"run: {run} ({m['episodes']} episodes; success window {args.window}, full windows only)")
    fmt = (lambda v: "none" if v is None else str(v))
    print(f"{'':>8} {'ep95':>6} {'ep99':>6} {'steps last 100':>18} {'wall min':>9}")
    print(f"{'paper':>8} {PAPER['ep95']:>6} {PAPER['ep99']:>6} {PAPER['steps_last100']:>9.1f} +- {PAPER['steps_sd']:<5.1f} "
          f"{PAPER['wall_min']:>9.0f}")
    print(f"{'gwtool':>8} {fmt(m['ep95']):>6} {fmt(m['ep99']):>6} {m['steps_last100']:>9.1f} +- {m['steps_sd']:<5.1f} "
          f"{wall_min:>9.1f}")
    print(f"success over the last 100 episodes: {m['success_last100']:.1%}; steps over the first 100: "
          f"{m['steps_first100']:.1f} +- {m['steps_first_sd']:.1f} (paper 164.8 +- 99.9)")
    print(f"ep95={fmt(m['ep95'])} ep99={fmt(m['ep99'])} steps_last100={m['steps_last100']:.1f} wall_min={wall_min:.1f}")


if __name__ == "__main__":
    main()
