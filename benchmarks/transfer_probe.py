"""What a transfer (--init) brings to a new stage: the source model's values and behaviour on the stage's targets.

For each target of the stage, the scripted expert's episode gives probe states every --every steps and
the discounted return the expert obtains from each (the env's own rewards, the agent's gamma). At each
probe the source model's expected Q (mean weights) is printed beside that return, with the
advantage of forward over the best other action, the spread of Q under NoisyNet noise and how often
a noise sample changes the greedy action (the exploration the transferred network still has), and
the gap between its online and target networks. Then the source acts on the stage, greedily and
with noise: where its episodes end (reason, subgoals reached, farthest point along the main vessel)
and its forward/backward/rotate shares.

Used for issue 14 (M3 from P2): a P2 model values the states just beyond its own goal as if a
terminal signal were near (Q about -0.29 where the expert's return is -0.07) and dithers there.
Last line: probes=<n> mean_abs_q_error=<Q(best) - expert return> noise_flip_share=<share>
greedy_success=<share> greedy_max_main_px=<median>
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from cpu import cpu_info  # benchmarks/ is on sys.path when run as a script


def expert_probes(env, target: str, every: int, gamma: float, seed: int):
    """Observations every `every` expert steps, their main-vessel distance and the expert's discounted return."""
    obs, info = env.reset(seed=seed, options={"target": target})
    frames, dist, rewards, at = [], [], [], []
    phantom = env.phantom
    while True:
        if len(rewards) % every == 0:
            frames.append(obs.copy())
            dist.append(phantom.main_distance_px(info["tip_px"]))
            at.append(len(rewards))
        obs, r, terminated, truncated, info = env.step(env.expert_action())
        rewards.append(r)
        if terminated or truncated:
            break
    r = np.asarray(rewards)
    returns = [float(np.sum(r[t:] * gamma ** np.arange(len(r) - t))) for t in at]
    return np.stack(frames), np.asarray(dist), np.asarray(returns), info


def noise_stats(agent, obs: np.ndarray, samples: int) -> tuple[np.ndarray, np.ndarray]:
    """Std of expected Q over noise samples (per probe, best action) and the share of samples whose argmax differs
    from the greedy one."""
    greedy = agent.q_values(obs).argmax(1)
    qs = []
    for _ in range(samples):
        agent.resample_noise()
        qs.append(agent.q_values(obs, noisy=True))
    qs = np.stack(qs)
    return qs.max(2).std(0), (qs.argmax(2) != greedy[None, :]).mean(0)


def rollouts(env, agent, target: str, episodes: int, noisy: bool, seed: int) -> list[dict]:
    out = []
    for k in range(episodes):
        obs, info = env.reset(seed=seed + k, options={"target": target})
        agent.resample_noise()
        acts, far = [], 0.0
        while True:
            a = agent.act(obs) if noisy else agent.act_greedy(obs)
            obs, r, terminated, truncated, info = env.step(a)
            acts.append(a)
            far = max(far, env.phantom.main_distance_px(info["tip_px"]))
            if terminated or truncated:
                break
        out.append({"end": info["terminal_reason"], "steps": len(acts), "subgoals": info["subgoals_reached"],
                    "of": len(env.task_spec.subgoals_px), "max_main_px": far,
                    "shares": np.bincount(acts, minlength=3) / len(acts), "success": bool(info["success"])})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--init", required=True, help="model.pt of the source run")
    parser.add_argument("--phantom", default="lad2d")
    parser.add_argument("--stage", default="medial")
    parser.add_argument("--every", type=int, default=20, help="expert steps between probe states")
    parser.add_argument("--episodes", type=int, default=2, help="greedy and noisy episodes per target")
    parser.add_argument("--noise-samples", type=int, default=20)
    parser.add_argument("--wire-length-mm", type=float, default=None, help="the distal-wire model (default: whole wire)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    from gwtool.agent.loss import expected_q
    from gwtool.env import GuidewireEnv
    from gwtool.train.agent_io import load_model

    torch.set_num_threads(1)
    print(f"cpu: {cpu_info().describe()}")
    t0 = time.perf_counter()
    agent, meta = load_model(args.init)
    gamma = agent.config.gamma
    config = {} if args.wire_length_mm is None else {"wire": {"length_mm": args.wire_length_mm}}
    env = GuidewireEnv(args.phantom, stage=args.stage, config=config, seed=args.seed)
    scales = ", ".join(f"{name.split('/')[-1]} {v:.4f}" for name, v in agent.noise_scales().items())
    print(f"source: {meta.get('model')} trained {meta.get('episodes_trained')} episodes on {meta.get('stage')}; "
          f"noise scales {scales}")
    errors, flips, greedy_success, greedy_far = [], [], [], []
    for target in env.target_names:
        obs, dist, ret, info = expert_probes(env, target, args.every, gamma, args.seed)
        q = agent.q_values(obs)
        with torch.no_grad():
            x = torch.as_tensor(obs)
            q_target = expected_q(agent.target(x, noisy=False), agent.z).numpy()
        spread, flip = noise_stats(agent, obs, args.noise_samples)
        errors.extend(np.abs(q.max(1) - ret))
        flips.extend(flip)
        print(f"\n{target}: expert {info['terminal_reason']} in {info['steps']} steps; probes every {args.every} steps")
        print("  main_px  expert_G   Q(F)    Q(B)    Q(R)  F-adv  noiseQ_sd  flip  online-target")
        for i in range(len(obs)):
            print(f"  {dist[i]:6.0f}  {ret[i]:8.3f}  {q[i, 0]:6.3f}  {q[i, 1]:6.3f}  {q[i, 2]:6.3f}  "
                  f"{q[i, 0] - q[i, 1:].max():+.3f}  {spread[i]:8.4f}  {flip[i]:4.2f}  {np.abs(q[i] - q_target[i]).max():8.3f}")
        for noisy in (False, True):
            for r in rollouts(env, agent, target, args.episodes, noisy, args.seed + 100):
                if not noisy:
                    greedy_success.append(r["success"])
                    greedy_far.append(r["max_main_px"])
                f, b, rot = r["shares"]
                print(f"  {'noisy ' if noisy else 'greedy'}: {r['end']:15s} {r['steps']:3d} steps, subgoals "
                      f"{r['subgoals']}/{r['of']}, farthest {r['max_main_px']:.0f} px, F/B/R {f:.2f}/{b:.2f}/{rot:.2f}")
    print(f"\nwall {time.perf_counter() - t0:.0f} s")
    print(f"probes={len(errors)} mean_abs_q_error={np.mean(errors):.3f} noise_flip_share={np.mean(flips):.3f} "
          f"greedy_success={np.mean(greedy_success):.2f} greedy_max_main_px={np.median(greedy_far):.0f}")


if __name__ == "__main__":
    main()
