"""The training loop end to end on the learner's toy env: fill and replay composition, demonstrations,
mixed fill by zone, determinism, Ctrl-C + resume, evaluation, checkpoint errors through the CLI."""

from __future__ import annotations

import csv
import os
import signal
from dataclasses import asdict

import gymnasium as gym
import numpy as np
import pytest
import torch

from gwtool.agent.toy import ToyGoalSideEnv
from gwtool.errors import GwtoolError
from gwtool.train.config import TaskConfig
from gwtool.train.loop import Trainer, resume_config, train
from gwtool.train.presets import compose_config
from gwtool.runs import EPISODE_COLUMNS, RunFolder
from conftest import subprocess_env

torch.set_num_threads(1)
TOY = "gwtool/ToyGoalSide-v0"
SMALL_AGENT = {"buffer_size": 2000, "hidden": 32, "precision": "fp32", "batch_size": 16, "pretrain_steps": 20}


def tiny(**over):
    base = {"env_id": TOY, "episodes": 8, "max_steps": 20, "fill": {"steps": 60}, "agent": dict(SMALL_AGENT),
            "checkpoint_every": 1000, "trajectory_every": 1}
    return compose_config(over.pop("preset", None), {**base, **over.pop("yaml", {})}, **over)


def rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


class ZoneToy(ToyGoalSideEnv):
    """Toy env that reports a zone (cells < 3 'proximal', else 'medial') and a tip position, and records
    the zone of every state an action was taken from."""

    zones_seen: list[str] = []

    def _info(self, info):
        info = dict(info)
        info["zone"] = "proximal" if self.pos < 3 else "medial"
        info["tip_px"] = np.array([12.0 + self.pos * self._cell_px, 42.0])
        self._last_zone = info["zone"]
        return info

    def reset(self, *, seed=None, options=None):
        obs, info = super().reset(seed=seed, options=options)
        return obs, self._info(info)

    def step(self, action):
        ZoneToy.zones_seen.append(self._last_zone)
        obs, r, term, trunc, info = super().step(action)
        return obs, r, term, trunc, self._info(info)


class InterruptingToy(ToyGoalSideEnv):
    """Sends the process a real SIGINT (Ctrl-C) at its `at`-th step."""

    at = 10**9
    count = 0

    def step(self, action):
        InterruptingToy.count += 1
        if InterruptingToy.count == InterruptingToy.at:
            os.kill(os.getpid(), signal.SIGINT)
        return super().step(action)


for _id, _cls in (("gwtool/TestZoneToy-v0", ZoneToy), ("gwtool/TestInterruptingToy-v0", InterruptingToy)):
    if _id not in gym.registry:
        gym.register(_id, entry_point=_cls)


def test_tiny_run_end_to_end(tmp_path):
    cfg = tiny()
    trainer = Trainer(cfg, RunFolder(tmp_path / "r"), progress=False)
    RunFolder(tmp_path / "r").write_config(cfg.to_dict())
    result = trainer.run()
    c = result.counters
    assert not result.interrupted and c.phase == "done" and c.episode == 8
    # replay composition: exactly the fill, all by WRA, then every training step; no demonstrations
    assert (c.fill_steps, c.fill_wra_steps, c.fill_policy_steps, c.demo_transitions) == (60, 60, 0, 0)
    assert trainer.agent.replay.agent_steps == 60 + c.train_steps
    assert trainer.agent.replay.demo_transitions == 0
    # updates only after the fill, one per 4 steps
    assert c.updates == c.train_steps // 4 == trainer.agent.updates
    table = rows(tmp_path / "r" / "episodes.csv")
    assert [r["episode"] for r in table] == [str(i) for i in range(1, 9)]
    assert tuple(table[0]) == EPISODE_COLUMNS
    assert sum(int(r["steps"]) for r in table) == c.train_steps
    for r in table:  # toy rewards: -0.05 per step except the goal step
        steps, success = int(r["steps"]), r["success"] == "1"
        assert float(r["total_reward"]) == pytest.approx(-0.05 * (steps - success), abs=1e-4)
    assert list((tmp_path / "r" / "tb").glob("events.out.tfevents.*"))
    from gwtool.agent import read_checkpoint

    meta = read_checkpoint(tmp_path / "r" / "model.pt")["meta"]
    assert meta["architecture"] == "rainbow-dueling-c51-noisy-v1" and meta["observation"]["shape"] == [4, 84, 84]
    assert (meta["stage"], meta["phantom"], meta["episodes_trained"], meta["model"]) == ("proximal", TOY, 8, "custom")


def test_same_seed_same_episodes(tmp_path):
    def table(name, seed):
        train(tiny(seed=seed, episodes=6), tmp_path / name, progress=False)
        return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows(tmp_path / name / "episodes.csv")]

    a, b, c = table("a", 1), table("b", 1), table("c", 2)
    assert a == b
    assert a != c


def _write_demos(folder, n=3):
    from gwtool.demo.format import DemoEpisode, save_episode

    env = ToyGoalSideEnv()
    total = 0
    for k in range(n):
        obs, info = env.reset(seed=100 + k)
        frames, actions, rewards = [env.last_frame.copy()], [], []
        done = False
        while not done:
            a = env.expert_action()
            obs, r, term, trunc, info = env.step(a)
            frames.append(env.last_frame.copy()), actions.append(a), rewards.append(r)
            done = term or trunc
        save_episode(folder / f"episode_{k + 1:05d}.npz",
                     DemoEpisode(np.stack(frames), actions, rewards, np.zeros((len(frames), 2)),
                                 np.arange(len(actions), dtype=float), target=str(info["goal"]),
                                 success=True, terminated=True))
        total += len(actions)
    return total


def test_p1_demonstrations_pretraining_and_fill(tmp_path):
    demos = tmp_path / "demos"
    n_demo = _write_demos(demos)
    cfg = tiny(preset="P1", demos=str(demos), episodes=2, yaml={"fill": {"steps": 40}})
    assert (cfg.model, cfg.fill.method) == ("P1", "wra")
    folder = RunFolder(tmp_path / "p1")
    trainer = Trainer(cfg, folder, progress=False)
    folder.write_config(cfg.to_dict())
    c = trainer.run().counters
    replay = trainer.agent.replay
    # demo slots present and permanent: every demonstration transition is still flagged and sampleable
    assert (c.demo_episodes, c.demo_transitions) == (3, n_demo)
    assert replay.demo_transitions == n_demo and int((replay.demo & replay.active).sum()) == n_demo
    assert c.pretrain_updates == 20  # the preset's 1,000 scaled down by the test config
    assert (c.fill_steps, c.fill_wra_steps) == (40, 40)
    assert trainer.agent.updates == 20 + c.updates


def test_demos_from_another_phantom_rejected(tmp_path):
    from gwtool.demo.format import load_episode, save_episode

    demos = tmp_path / "demos"
    _write_demos(demos, 1)
    ep = load_episode(demos / "episode_00001.npz")
    ep.phantom = "rca3d"
    save_episode(demos / "episode_00001.npz", ep)
    cfg = compose_config("P1", {"agent": SMALL_AGENT}, demos=str(demos)).model_copy(update={"env_id": TOY})
    trainer = Trainer(cfg.model_copy(update={"demos": None}), RunFolder(tmp_path / "x"), progress=False)
    trainer.cfg = cfg.model_copy(update={"env_id": "gwtool/Guidewire-v0"})  # pretend: the phantom check applies
    with pytest.raises(GwtoolError, match="recorded on phantom 'rca3d'"):
        trainer._load_demos()


def test_bad_demonstration_folder_writes_nothing(tmp_path):
    (tmp_path / "demos").mkdir()
    (tmp_path / "demos" / "episode_00001.npz").write_bytes(b"not a zip")
    with pytest.raises(GwtoolError, match="episode_00001.npz: truncated or corrupt"):
        train(tiny(preset="P1", demos=str(tmp_path / "demos")), tmp_path / "r", progress=False)
    assert not (tmp_path / "r").exists()


def _fresh_model(tmp_path, env_id):
    """A model.pt of an untrained agent with run metadata (the `--init` source)."""
    from gwtool.train.agent_io import build_agent, save_model

    cfg = tiny(env_id=env_id)
    return save_model(build_agent(cfg), tmp_path / "init.pt", cfg, env_id, "", episodes=0)


def test_mixed_fill_by_zone(tmp_path):
    env_id = "gwtool/TestZoneToy-v0"
    init = _fresh_model(tmp_path, env_id)
    cfg = tiny(env_id=env_id, init=str(init), fill_method="mixed", fill_steps=80, stage="medial", episodes=1)
    assert cfg.fill.policy_zones == ["proximal"]
    ZoneToy.zones_seen = []
    folder = RunFolder(tmp_path / "m3")
    trainer = Trainer(cfg, folder, progress=False)
    folder.write_config(cfg.to_dict())
    c = trainer.run().counters
    fill_zones = ZoneToy.zones_seen[:80]
    assert c.fill_steps == 80 and c.fill_policy_steps + c.fill_wra_steps == 80
    assert c.fill_policy_steps == fill_zones.count("proximal") > 0
    assert c.fill_wra_steps == fill_zones.count("medial") > 0
    assert trainer.agent.replay.agent_steps == 80 + c.train_steps
    traj = np.load(tmp_path / "m3" / "trajectories" / "episode_00001.npz")
    assert traj["tip_px"].shape == (len(traj["actions"]) + 1, 2)


def test_ctrl_c_then_resume_continues_with_identical_counters(tmp_path):
    out = tmp_path / "run"
    InterruptingToy.count, InterruptingToy.at = 0, 60 + 25  # during the training episodes, after the fill
    cfg = tiny(env_id="gwtool/TestInterruptingToy-v0", episodes=10)
    first = train(cfg, out, progress=False)
    assert first.interrupted and first.counters.phase == "train" and 0 < first.counters.episode < 10
    assert len(rows(out / "episodes.csv")) == first.counters.episode
    # the episode in progress at Ctrl-C ran to its end: every training step is in a logged episode
    assert sum(int(r["steps"]) for r in rows(out / "episodes.csv")) == first.counters.train_steps
    InterruptingToy.at = 10**9
    folder = RunFolder(out)
    resumed = Trainer(resume_config(folder), folder, resume=True, progress=False)
    assert asdict(resumed.counters) == asdict(first.counters)
    assert resumed.agent.updates == first.counters.updates
    assert resumed.agent.replay.agent_steps == 60 + first.counters.train_steps
    final = resumed.run()
    assert not final.interrupted and final.counters.episode == 10
    assert [int(r["episode"]) for r in rows(out / "episodes.csv")] == list(range(1, 11))
    assert final.counters.updates == final.counters.train_steps // 4


@pytest.mark.parametrize("at", [60 + 25, 30], ids=["in-a-training-episode", "in-a-fill-episode"])
def test_ctrl_c_then_resume_is_identical_to_an_uninterrupted_run(tmp_path, at):
    """Issue 10: after Ctrl-C the resumed run kept the unfinished episode's transitions and updates, so
    most later episodes differed from an uninterrupted run. The episode in progress now ends first and
    the checkpoint is at that boundary: every episode and every weight is the same."""
    strip = (lambda t: [{k: v for k, v in r.items() if k != "wall_time_s"} for r in t])
    InterruptingToy.at = 10**9
    train(tiny(env_id="gwtool/TestInterruptingToy-v0", episodes=10), tmp_path / "whole", progress=False)
    InterruptingToy.count, InterruptingToy.at = 0, at
    first = train(tiny(env_id="gwtool/TestInterruptingToy-v0", episodes=10), tmp_path / "parts", progress=False)
    assert first.interrupted
    InterruptingToy.at = 10**9
    train(None, tmp_path / "parts", resume=True, progress=False)
    assert strip(rows(tmp_path / "parts" / "episodes.csv")) == strip(rows(tmp_path / "whole" / "episodes.csv"))
    from gwtool.agent import read_checkpoint

    whole, parts = (read_checkpoint(tmp_path / n / "model.pt") for n in ("whole", "parts"))
    assert whole["updates"] == parts["updates"] > 0
    for name, tensor in whole["online"].items():
        assert torch.equal(tensor, parts["online"][name]), name


def test_temp_files_of_killed_checkpoint_writes_are_removed(tmp_path):
    """kill -9 during a checkpoint or model.pt write leaves its temp file (hundreds of MB in a default run);
    the next write of that file removes such leftovers of its own name pattern, and nothing else."""
    train(tiny(episodes=2), tmp_path / "r", progress=False)
    ckpt, model = tmp_path / "r" / "checkpoints", tmp_path / "r"
    stale = [ckpt / ".last.pt.k9x2ab_q.tmp", ckpt / ".last.pt.0000aaaa.tmp", model / ".model.pt.zz31kk00.tmp"]
    kept = [ckpt / "last.pt.tmp", ckpt / ".last.pt.bak", ckpt / ".other.pt.abcdefgh.tmp", model / "notes.tmp"]
    for f in stale + kept:
        f.write_bytes(b"\0" * 1000)
    train(None, tmp_path / "r", resume=True, episodes=3, progress=False)
    assert not any(f.exists() for f in stale)
    assert all(f.exists() for f in kept)


def test_ctrl_c_during_fill_resumes_the_fill(tmp_path):
    out = tmp_path / "run"
    InterruptingToy.count, InterruptingToy.at = 0, 30
    first = train(tiny(env_id="gwtool/TestInterruptingToy-v0", episodes=2), out, progress=False)
    # the fill episode in progress at step 30 runs to its end (or the fill budget of 60) before saving
    assert first.interrupted and first.counters.phase == "fill" and 30 <= first.counters.fill_steps < 60
    InterruptingToy.at = 10**9
    final = train(None, out, resume=True, progress=False)
    assert final.counters.fill_steps == 60 and final.counters.episode == 2


def test_resume_missing_run_errors(tmp_path):
    with pytest.raises(GwtoolError, match="cannot resume: run folder does not exist"):
        train(None, tmp_path / "nope", resume=True)


def test_new_run_refuses_existing_run(tmp_path):
    train(tiny(episodes=1), tmp_path / "r", progress=False)
    with pytest.raises(GwtoolError, match="already holds a run"):
        train(tiny(episodes=1), tmp_path / "r", progress=False)


def test_eval_writes_episodes_csv(tmp_path):
    from gwtool.train.evaluate import evaluate

    train(tiny(episodes=2), tmp_path / "r", progress=False)
    summary = evaluate(tmp_path / "r" / "model.pt", tmp_path / "ev", TaskConfig(env_id=TOY, max_steps=20), episodes=5,
                       progress=False)
    table = rows(tmp_path / "ev" / "episodes.csv")
    assert len(table) == 5 and summary.episodes == 5
    assert summary.success_rate == pytest.approx(np.mean([r["success"] == "1" for r in table]))
    assert (tmp_path / "ev" / "summary.json").is_file()


def test_eval_rejects_model_of_another_phantom(tmp_path):
    from gwtool.train.evaluate import evaluate

    init = _fresh_model(tmp_path, "gwtool/TestZoneToy-v0")
    with pytest.raises(GwtoolError, match="trained on phantom 'gwtool/TestZoneToy-v0'"):
        evaluate(init, tmp_path / "ev", TaskConfig(env_id=TOY), episodes=1, progress=False)


def test_checkpoint_mismatch_exits_2_through_cli(tmp_path):
    from typer.testing import CliRunner

    from gwtool.cli.main import app

    init = _fresh_model(tmp_path, TOY)  # hidden 32
    yaml_path = tmp_path / "c.yaml"
    yaml_path.write_text(f"env_id: '{TOY}'\nepisodes: 1\nfill: {{steps: 10}}\nagent: {{hidden: 64, precision: fp32}}\n")
    res = CliRunner().invoke(app, ["train", "--config", str(yaml_path), "--init", str(init), "--out",
                                   str(tmp_path / "run"), "--no-progress"])
    assert res.exit_code == 2, res.output
    assert "hidden 32 does not match this agent's 64" in res.output and str(init) in res.output
    assert not (tmp_path / "run").exists()  # nothing written
    res = CliRunner().invoke(app, ["train", "--out", str(tmp_path / "nope"), "--resume"])
    assert res.exit_code == 2 and "cannot resume" in res.output
    bad = tmp_path / "bad.yaml"
    bad.write_text("episodes: many\n")
    res = CliRunner().invoke(app, ["train", "--config", str(bad)])
    assert res.exit_code == 2 and "invalid field episodes" in res.output and str(bad) in res.output


def test_finished_run_extended_by_resume(tmp_path):
    train(tiny(episodes=3), tmp_path / "r", progress=False)
    more = train(None, tmp_path / "r", resume=True, episodes=5, progress=False)
    assert more.counters.episode == 5 and more.counters.phase == "done"
    assert [int(r["episode"]) for r in rows(tmp_path / "r" / "episodes.csv")] == [1, 2, 3, 4, 5]
    from gwtool.train.config import load_config

    assert load_config(tmp_path / "r" / "config.yaml").episodes == 5


def test_init_of_another_observation_spec_rejected(tmp_path):
    from gwtool.agent import AgentConfig, RainbowAgent

    other = RainbowAgent(AgentConfig(hidden=32, buffer_size=100), obs_shape=(4, 64, 64), with_replay=False)
    path = other.save(tmp_path / "other.pt", extra={"phantom": TOY, "phantom_hash": ""})
    with pytest.raises(GwtoolError, match="observation"):
        train(tiny(init=str(path)), tmp_path / "r", progress=False)
    assert not (tmp_path / "r").exists()


def test_tensorboard_scalars(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    demos = tmp_path / "demos"
    _write_demos(demos, 2)
    train(tiny(preset="P1", demos=str(demos), episodes=4, yaml={"log_every": 5}), tmp_path / "r", progress=False)
    acc = EventAccumulator(str(tmp_path / "r" / "tb"))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    for phase in ("pretrain", "train"):
        for term in ("ce_1", "ce_n", "margin", "mean_q", "priority", "max_priority", "beta"):
            assert f"{phase}/{term}" in tags
    layers = {"value_hidden", "value_out", "adv_hidden", "adv_out"}
    assert {f"noise/{n}" for n in layers} <= tags
    assert {"episode/success_rate", "episode/steps", "episode/updates_per_s"} <= tags
    pre = acc.Scalars("pretrain/margin")
    assert [e.step for e in pre] == [5, 10, 15, 20]  # 20 pre-training updates, a point per 5
    # the margin loss is on demonstration rows only: positive in pre-training (all rows are demos)
    assert all(e.value > 0 for e in pre)
    assert len(acc.Scalars("episode/steps")) == 4


def test_resumed_run_reproduces_the_uninterrupted_one(tmp_path):
    """Stopping at an episode boundary and resuming gives exactly the episodes of one continuous run:
    networks, optimiser, replay, noise and sampling RNGs, WRA RNG and counters all come back."""
    agent = {**SMALL_AGENT, "beta_steps": 500}
    strip = (lambda t: [{k: v for k, v in r.items() if k != "wall_time_s"} for r in t])
    train(tiny(episodes=8, yaml={"agent": agent}), tmp_path / "whole", progress=False)
    train(tiny(episodes=4, yaml={"agent": agent}), tmp_path / "parts", progress=False)
    train(None, tmp_path / "parts", resume=True, episodes=8, progress=False)
    assert strip(rows(tmp_path / "parts" / "episodes.csv")) == strip(rows(tmp_path / "whole" / "episodes.csv"))
    from gwtool.agent import read_checkpoint

    whole, parts = (read_checkpoint(tmp_path / n / "model.pt") for n in ("whole", "parts"))
    assert whole["updates"] == parts["updates"] > 0
    for name, tensor in whole["online"].items():  # bit-identical networks after the same updates
        assert torch.equal(tensor, parts["online"][name]), name


@pytest.mark.slow
def test_cli_ctrl_c_saves_exits_130_and_resumes(tmp_path):
    """A real SIGINT to `gwtool train` in a subprocess: checkpoint + model.pt, exit 130; resuming finishes."""
    import subprocess
    import sys
    import time
    from pathlib import Path

    yaml_path = tmp_path / "c.yaml"
    yaml_path.write_text(f"env_id: '{TOY}'\nepisodes: 100000\nmax_steps: 20\nfill: {{steps: 40}}\n"
                         "agent: {hidden: 32, buffer_size: 2000, precision: fp32, batch_size: 8}\n")
    out = tmp_path / "run"
    env = subprocess_env()
    cmd = [sys.executable, "-m", "gwtool", "train", "--config", str(yaml_path), "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and not (out / "episodes.csv").exists():  # a first training episode is done
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    output, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130, output
    assert "interrupted" in output
    done = len(rows(out / "episodes.csv"))
    assert (out / "model.pt").is_file() and done >= 1
    final = train(None, out, resume=True, episodes=done + 2, progress=False)  # resume in-process: one startup less
    assert not final.interrupted and final.counters.episode == done + 2
    assert [int(r["episode"]) for r in rows(out / "episodes.csv")] == list(range(1, done + 3))


def test_transfer_starts_the_target_from_the_online_network(tmp_path):
    """--init transfers the source's online network into online and target; the source's own target (lagging by
    the soft update) is not what a new stage bootstraps from, and no optimiser state or update count comes along."""
    from gwtool.agent import read_checkpoint
    from gwtool.train.agent_io import build_agent, save_model

    cfg = tiny()
    source_agent = build_agent(cfg)
    with torch.no_grad():
        for p in source_agent.target.parameters():
            p.add_(0.05)  # a lagging target, as a trained model.pt has one
    init = save_model(source_agent, tmp_path / "init.pt", cfg, TOY, "", episodes=3)
    saved = read_checkpoint(init)
    assert not torch.equal(saved["online"]["value_out.weight_mu"], saved["target"]["value_out.weight_mu"])
    agent = Trainer(tiny(init=str(init), episodes=1), RunFolder(tmp_path / "m3"), progress=False).agent
    online, target = agent.online.state_dict(), agent.target.state_dict()
    params = [k for k in saved["online"] if "eps" not in k]
    assert all(torch.equal(online[k], saved["online"][k]) for k in params)
    assert all(torch.equal(target[k], saved["online"][k]) for k in params)
    assert agent.updates == 0 and not agent.optimizer.state and len(agent.replay) == 0
    x = torch.zeros((2, *agent.obs_shape), dtype=torch.uint8)
    assert torch.equal(agent.online(x, noisy=False), agent.target(x, noisy=False))


def test_policy_fill_and_transfer_with_head_reset(tmp_path):
    """M2-style fill by the transferred policy only; D2-style --reset-head re-initialises just the final layers."""
    from gwtool.agent import read_checkpoint
    from gwtool.train.envs import OBS_SHAPE

    init = _fresh_model(tmp_path, TOY)
    source = read_checkpoint(init)["online"]
    cfg = tiny(init=str(init), fill_method="policy", episodes=1)
    trainer = Trainer(cfg, RunFolder(tmp_path / "m2"), progress=False)
    online = trainer.agent.online.state_dict()
    assert all(torch.equal(online[k], source[k]) for k in source)  # transfer: identical networks
    RunFolder(tmp_path / "m2").write_config(cfg.to_dict())
    c = trainer.run().counters
    assert (c.fill_policy_steps, c.fill_wra_steps) == (60, 0)

    # D2: the fill acts with the transferred network (Table 1: M3's policy), the head is re-initialised after it.
    folder = RunFolder(tmp_path / "d2")
    reset = Trainer(tiny(init=str(init), reset_head=True, fill_method="policy", episodes=1), folder, progress=False)
    heads = [k for k in source if k.startswith(("value_out.", "adv_out.")) and k.endswith("_mu")]
    bodies = [k for k in source if k.startswith(("features.", "value_hidden.", "adv_hidden.")) and "eps" not in k]
    assert heads and bodies
    fill_heads_equal = []
    act = reset._act

    def recording_act(obs, info):
        online = reset.agent.online.state_dict()
        fill_heads_equal.append(all(torch.equal(online[k], source[k]) for k in heads))
        return act(obs, info)

    reset._act = recording_act
    reset._train = lambda: None  # the fill and the phase change only: no update touches the weights
    folder.write_config(reset.cfg.to_dict())
    reset.run()
    assert len(fill_heads_equal) == 60 and all(fill_heads_equal)
    online = reset.agent.online.state_dict()
    assert all(not torch.equal(online[k], source[k]) for k in heads)
    assert all(torch.equal(online[k], source[k]) for k in bodies)
    assert reset.agent.online(torch.zeros((1, *OBS_SHAPE), dtype=torch.uint8)).shape == (1, 3, 51)


def test_transfer_with_noise_reset(tmp_path):
    """--reset-noise: the transferred network's learned NoisyNet sigma goes back to std_init / sqrt(p) in
    online and target before the fill; every mean weight stays the source's; a resumed run keeps the option."""
    import math

    from gwtool.agent import read_checkpoint
    from gwtool.train.agent_io import build_agent, save_model

    cfg = tiny()
    source_agent = build_agent(cfg)
    with torch.no_grad():
        for net in (source_agent.online, source_agent.target):
            for layer in net.noisy_layers().values():
                layer.weight_sigma.mul_(0.4)  # what a trained run's noise shrank to
                layer.bias_sigma.mul_(0.4)
    init = save_model(source_agent, tmp_path / "init.pt", cfg, TOY, "", episodes=3)
    source = read_checkpoint(init)["online"]
    kept = Trainer(tiny(init=str(init), episodes=1), RunFolder(tmp_path / "m3"), progress=False).agent
    agent = Trainer(tiny(init=str(init), reset_noise=True, episodes=1), RunFolder(tmp_path / "m3n"),
                    progress=False).agent
    for net_kept, net in ((kept.online, agent.online), (kept.target, agent.target)):
        for name, layer in net.noisy_layers().items():
            w0, b0 = layer.std_init / math.sqrt(layer.in_features), layer.std_init / math.sqrt(layer.out_features)
            assert torch.all(layer.weight_sigma == w0) and torch.all(layer.bias_sigma == b0), name
            assert layer.noise_scale() == pytest.approx(net_kept.noisy_layers()[name].noise_scale() / 0.4, rel=1e-5)
            assert torch.equal(layer.weight_mu, source[f"{name}.weight_mu"])
            assert torch.equal(layer.bias_mu, source[f"{name}.bias_mu"])
    convs = [k for k in source if k.startswith("features.")]
    assert convs and all(torch.equal(agent.online.state_dict()[k], source[k]) for k in convs)
    from typer.testing import CliRunner

    from gwtool.cli.main import app

    yaml_path = tmp_path / "c.yaml"
    yaml_path.write_text(f"env_id: '{TOY}'\nepisodes: 1\nmax_steps: 20\nfill: {{steps: 10}}\nagent: {{hidden: 32}}\n")
    run = ["train", "--config", str(yaml_path), "--out", str(tmp_path / "cli"), "--no-progress", "--reset-noise"]
    res = CliRunner().invoke(app, run)
    assert res.exit_code == 2 and "reset_noise needs init" in res.output, res.output
    res = CliRunner().invoke(app, run + ["--init", str(init)])
    assert res.exit_code == 0, res.output
    assert "reset_noise: true" in (tmp_path / "cli" / "config.yaml").read_text()
