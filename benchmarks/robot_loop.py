"""The real path on one machine: the tip tracker's error and the agent loop's latency through the virtual robot.

GuidewireEnv(backend="robot://...") drives a VirtualRobot (the rodsim wire behind protocol v1 over UDP,
JPEG camera frames over TCP); each step is: command datagram -> simulated move -> status reply -> frame
request -> render + encode -> decode -> registration warp + tip tracking -> focus window. Actions are the
paper's proximal WRA (0.4/0.2/0.4), resets included; the registration is automatic (ORB + ECC); the rate
limit is lifted so the loop's own latency shows. Tip error: the tracker's estimate against the simulated
tip (phantom px, before the 1 px deadband; the reported tip, deadband included, on its own line), over the
steps whose tip is out of the catheter (a tip pulled back into it is not visible and is counted apart). Side by
side: the simulator backend's env step on the same phantom. The paper's robot ran ~10 commands/s, so the
loop fits its budget when loop_ms_p50 < 100.
Last line: `tip_err_px_p50=... tip_err_px_p95=... loop_ms_p50=...`.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

WRA = np.array([0.4, 0.2, 0.4])


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def timed(obj, name: str, store: list[float]) -> None:
    """Wrap obj.name so each call's wall time lands in `store`."""
    fn = getattr(obj, name)

    def wrapper(*a, **k):
        t = time.perf_counter()
        try:
            return fn(*a, **k)
        finally:
            store.append(time.perf_counter() - t)

    setattr(obj, name, wrapper)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--phantom", default="lad2d")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-steps", type=int, default=100, help="episode length (resets are part of the loop)")
    args = ap.parse_args()

    from gwtool.env import GuidewireEnv
    from gwtool.phantom.cache import load_cached
    from gwtool.robot.virtual import VirtualRobot

    phantom = load_cached(args.phantom)
    rng = np.random.default_rng(args.seed)
    actions = rng.choice(3, size=args.steps, p=WRA)
    with VirtualRobot(phantom, seed=args.seed) as robot:
        t = time.perf_counter()
        env = GuidewireEnv(phantom=args.phantom, stage="proximal", seed=args.seed, max_steps=args.max_steps, backend=robot.url,
                           robot={"safety": {"max_commands_per_s": 1e6}})
        setup_s = time.perf_counter() - t
        b = env.backend
        parts: dict[str, list[float]] = {"command": [], "frame": [], "track": []}
        timed(b.client, "move", parts["command"])
        timed(b.source, "read", parts["frame"])
        timed(b.tracker, "track", parts["track"])
        env.reset(seed=args.seed)
        for v in parts.values():
            v.clear()
        loop, raw_err, rep_err, endings, in_catheter = [], [], [], {}, 0
        for a in actions:
            t = time.perf_counter()
            _, _, term, trunc, info = env.step(int(a))
            loop.append(time.perf_counter() - t)
            truth = robot.truth_tip_px()
            tx, ty = np.round(truth).astype(int)
            if 0 <= ty < b.tracker.shape[0] and 0 <= tx < b.tracker.shape[1] and b.tracker.catheter_mask[ty, tx] \
                    or tx < 0 or ty < 0:
                in_catheter += 1  # pulled back into the catheter: not visible, reported at the ostium
            elif b.last_track.ok:
                raw_err.append(float(np.hypot(*(b.last_track.raw_tip_px - truth))))
                rep_err.append(float(np.hypot(*(info["tip_px"] - truth))))
            if term or trunc:
                endings[info["terminal_reason"]] = endings.get(info["terminal_reason"], 0) + 1
                env.reset()
        env.close()
    sim = GuidewireEnv(phantom=args.phantom, stage="proximal", seed=args.seed, max_steps=args.max_steps)
    sim.reset(seed=args.seed)
    sim_ms = []
    for a in actions:
        t = time.perf_counter()
        _, _, term, trunc, _ = sim.step(int(a))
        sim_ms.append(time.perf_counter() - t)
        if term or trunc:
            sim.reset()
    ms = lambda v, q: 1e3 * float(np.percentile(v, q))  # noqa: E731
    raw, rep = np.asarray(raw_err), np.asarray(rep_err)
    print(f"cpu: {cpu_model()} ({os.cpu_count()} logical cores); phantom {args.phantom}; {args.steps} steps; "
          f"endings {endings}; tip inside the catheter (not scored) {in_catheter}; lost {args.steps - in_catheter - len(raw)}")
    print(f"setup (status, reset, first frame, ORB+ECC registration): {setup_s:.2f} s; registration rms "
          f"{b.registration.rms_px:.2f} px over {b.registration.inliers} matches")
    print(f"tracker tip error (px): p50 {np.median(raw):.2f} p95 {np.percentile(raw, 95):.2f} max {raw.max():.2f}; "
          f"reported tip (1 px deadband): p50 {np.median(rep):.2f} p95 {np.percentile(rep, 95):.2f}")
    print(f"loop ms: p50 {ms(loop, 50):.1f} p95 {ms(loop, 95):.1f}; parts p50: command round trip incl. simulated move "
          f"{ms(parts['command'], 50):.1f}, frame (render + JPEG + TCP + decode) {ms(parts['frame'], 50):.1f}, "
          f"tracking {ms(parts['track'], 50):.1f}")
    print(f"simulator backend env step ms p50 {ms(sim_ms, 50):.2f}; robot loop / simulator = "
          f"{np.median(loop) / np.median(sim_ms):.0f}x; budget at the paper's 10 commands/s: 100 ms")
    print(f"tip_err_px_p50={np.median(raw):.2f} tip_err_px_p95={np.percentile(raw, 95):.2f} loop_ms_p50={ms(loop, 50):.1f}")


if __name__ == "__main__":
    main()
