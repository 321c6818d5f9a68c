"""The paper's best scenario on lad2d: P2, then M3 from it, then D2 from M3 (1,000 episodes each, Table 1's
settings, one seed), run as an experiment graph (`gwtool experiment run chain_p2_m3_d2`), resumable.

Paper (real robot, three seeds): P2 reaches 95 % success at episode 188, M3 at 212, D2 at 646 with 98 %
over its last 300 episodes; D1 (no head reset) regresses to 25 %. Running it again with the same --out
continues where it stopped (finished runs are skipped, interrupted ones resume from their checkpoint).
Per stage it prints episodes, success, steps and the measured cost per episode (wall seconds per
episode incl. updates, from episodes.csv) and per environment step, the first success and the success
rate per window of 50 episodes; `--analyse` only reads --out. `--p2 RUN` starts the chain from a P2 run
that exists already (its folder is copied to OUT/P2-seed0; with --episodes equal to its episodes it
counts as finished), since P2 is the stage that costs least to reuse and M3/D2 are the ones in question.

Last line: p2_ep95=<ep> m3_ep95=<ep> d2_ep95=<ep> d2_last100_success=<rate> wall_min=<minutes of episodes>
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

from cpu import cpu_info  # benchmarks/ is on sys.path when run as a script

STAGES = ("P2", "M3", "D2")
PAPER = {"P2": 188, "M3": 212, "D2": 646}


def analyse(out: Path) -> dict[str, dict]:
    from gwtool.stats import first_reaching, load_run, moving_success_rate

    res: dict[str, dict] = {}
    for stage in STAGES:
        run = out / f"{stage}-seed0"
        if not (run / "episodes.csv").is_file():
            res[stage] = {"episodes": 0}
            continue
        ep = load_run(run).episodes
        rate, _ = moving_success_rate(ep.success)
        wall = float(ep.wall_time_s.sum())
        wins = ep.success.nonzero()[0]
        res[stage] = {
            "episodes": len(ep), "ep95": first_reaching(rate, 0.95) if len(ep) >= 100 else None,
            "first_success": int(ep.episode[wins[0]]) if len(wins) else None,
            "windows50": [float(ep.success[i:i + 50].mean()) for i in range(0, len(ep), 50)],
            "success": float(ep.success.mean()), "success_last100": float(ep.success[-100:].mean()),
            "steps_mean": float(ep.steps.mean()), "wall_s": wall, "s_per_episode": wall / len(ep),
            "s_per_step": wall / max(1.0, float(ep.steps.sum())),
        }
    return res


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/bench-chain-p2-m3-d2"))
    parser.add_argument("--episodes", type=int, default=None, help="per stage (default: the spec's 1,000)")
    parser.add_argument("--fill-steps", type=int, default=None, help="tiny checks only (default: Table 1's)")
    parser.add_argument("--max-steps", type=int, default=None, help="tiny checks only (default: the paper's 500)")
    parser.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"))
    parser.add_argument("--analyse", action="store_true", help="only read the runs in --out")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--p2", type=Path, default=None, help="a finished P2 run folder to start from (copied)")
    args = parser.parse_args()
    if args.p2 is not None and not (args.out / "P2-seed0").exists():
        if not (args.p2 / "model.pt").is_file():
            parser.error(f"--p2 {args.p2}: no model.pt in that folder")
        shutil.copytree(args.p2, args.out / "P2-seed0")

    print(f"cpu: {cpu_info().describe()}")
    t0 = time.perf_counter()
    if not args.analyse:
        from gwtool.experiment.runner import run_experiment

        config: dict = {}
        if args.fill_steps is not None:
            config["fill"] = {"steps": args.fill_steps}
        if args.max_steps is not None:
            config["max_steps"] = args.max_steps
        result = run_experiment("chain_p2_m3_d2", args.out, workers=1, device=args.device,
                                overrides={"episodes": args.episodes, "config": config or None},
                                progress=not args.no_progress)
        print(result.summary())
    res = analyse(args.out)
    for stage in STAGES:
        r = res[stage]
        if not r["episodes"]:
            print(f"{stage}: not started")
            continue
        print(f"{stage}: {r['episodes']} episodes, success {r['success']:.1%} (last 100 {r['success_last100']:.1%}), "
              f"95 % at {r['ep95'] or '-'} (paper {PAPER[stage]}), first success at {r['first_success'] or '-'}, "
              f"{r['steps_mean']:.1f} steps/episode, {r['s_per_episode']:.1f} s/episode, "
              f"{1000 * r['s_per_step']:.0f} ms/step")
        print(f"{stage}: success per 50 episodes " + " ".join(f"{w:.0%}" for w in r["windows50"]))
    d2 = res["D2"]
    wall_min = sum(r.get("wall_s", 0.0) for r in res.values()) / 60
    print(f"this call: {(time.perf_counter() - t0) / 60:.1f} min")

    def fmt(v):
        return "-" if v is None else v

    d2_last = f"{d2['success_last100']:.3f}" if d2["episodes"] else "nan"
    print(f"p2_ep95={fmt(res['P2'].get('ep95'))} m3_ep95={fmt(res['M3'].get('ep95'))} d2_ep95={fmt(d2.get('ep95'))} "
          f"d2_last100_success={d2_last} wall_min={wall_min:.1f}")


if __name__ == "__main__":
    main()
