"""Bad input of issue 10 to training and evaluation (run configs, run folders, checkpoints, model files,
options), as one table in the shape of tests/test_bad_inputs.py (the coordinator merges the two). Each
row: exit 2, one error line naming the file and the field or option, no traceback, nothing written or
changed (tests/badinput.py)."""

from __future__ import annotations

import functools
import os
import shutil
import tempfile
from pathlib import Path

import pytest
import torch
import yaml

from badinput import Bad, check_bad_input


# ---- setups -------------------------------------------------------------------------------------
def files(**texts: str):
    """Files of the test folder, by name (`c_yaml` writes c.yaml)."""
    def setup(tmp: Path) -> None:
        for name, text in texts.items():
            (tmp / name.replace("_", ".")).write_text(text)
    return setup


TOY = ("env_id: gwtool/ToyGoalSide-v0\nepisodes: 2\nmax_steps: 20\nfill: {steps: 40}\n"
       "agent: {buffer_size: 500, hidden: 32, precision: fp32, batch_size: 8}\n")


class RunsCommand:
    """An object whose unpickling runs a shell command (what a hostile checkpoint holds)."""

    def __reduce__(self):
        return (os.system, ("touch pwned",))


@functools.lru_cache(maxsize=None)
def _toy_run() -> Path:
    """A finished two-episode toy run and an untrained lad2d model, made once per test session."""
    from gwtool.agent import AgentConfig, RainbowAgent
    from gwtool.train.loop import train
    from gwtool.train.presets import compose_config

    root = Path(tempfile.mkdtemp(prefix="gwtool-bad-train-"))
    train(compose_config(None, yaml.safe_load(TOY)), root / "r", progress=False)
    agent = RainbowAgent(AgentConfig(hidden=32, buffer_size=100, precision="fp32"), with_replay=False)
    agent.save(root / "m.pt", extra={"model_format": "gwtool-model", "phantom": "lad2d", "phantom_hash": "", "model": "m"})
    return root


def run_folder(edit=None):
    """./r: a copy of the toy run, its checkpoint's state changed by `edit(state)` (returning what to save)."""
    def setup(tmp: Path) -> None:
        shutil.copytree(_toy_run() / "r", tmp / "r")
        if edit is not None:
            path = tmp / "r" / "checkpoints" / "last.pt"
            torch.save(edit(torch.load(path, weights_only=True)), path)
    return setup


def model(edit=None, name="m.pt"):
    """./m.pt: an untrained lad2d model (hidden 32), its saved state changed by `edit(state)`."""
    def setup(tmp: Path) -> None:
        state = torch.load(_toy_run() / "m.pt", weights_only=True)
        torch.save(edit(state) if edit is not None else state, tmp / name)
    return setup


def both(*setups):
    def setup(tmp: Path) -> None:
        for s in setups:
            s(tmp)
    return setup


def changed(**changes):
    """edit: the state with entries replaced (a key path "a.b" replaces state["a"]["b"]; None deletes)."""
    def edit(state):
        for key, value in changes.items():
            *parents, last = key.split("__")
            node = state
            for k in parents:
                node = node[k]
            if value is None:
                del node[last]
            else:
                node[last] = value(node[last]) if callable(value) else value
        return state
    return edit


def nan_first(weights):
    name = next(iter(weights))
    weights[name] = torch.full_like(weights[name], float("nan"))
    return weights


def wrong_shape(weights):
    name = "value_out.weight_mu"
    weights[name] = torch.zeros(7, 5)
    return weights


# the bench set-up with a NaN in the catheter's first bend direction
SETUP_NAN = (Path(__file__).resolve().parents[1] / "python/gwtool/rodsim/setups/bench_jl35.yaml").read_text().replace(
    "toward: [0.0, 0.0, 1.0]", "toward: [.nan, 0.0, 1.0]", 1)
TRAIN = ["train", "--config", "c.yaml", "--out", "r", "--no-progress"]
RESUME = ["train", "--out", "r", "--resume", "--no-progress"]
EVAL = ["eval", "m.pt", "--stage", "proximal", "--episodes", "1", "--out", "ev", "--no-progress"]
CKPT = "r/checkpoints/last.pt"

TABLE = [
    # a run config is a file people share: it names a registered environment, never code to import
    Bad("env-id-import-path", TRAIN, "c.yaml: invalid field env_id: 'os:system' is not a gwtool environment id",
        files(c_yaml='env_id: "os:system"\nenv: {command: "touch pwned"}\n')),
    Bad("env-id-module-class", TRAIN, "c.yaml: invalid field env_id: 'gwtool.agent.toy:ToyGoalSideEnv' is not a gwtool",
        files(c_yaml='env_id: "gwtool.agent.toy:ToyGoalSideEnv"\n')),
    Bad("env-id-unregistered", TRAIN, "c.yaml: invalid field env_id: 'gwtool/Nope-v0' is not a registered environment",
        files(c_yaml="env_id: gwtool/Nope-v0\n")),
    # run folders are exchanged: a checkpoint is read with weights_only, never unpickling code
    Bad("resume-checkpoint-runs-code", RESUME, f"{CKPT}: unreadable checkpoint (UnpicklingError)",
        run_folder(lambda state: {"format": "gwtool-train-state", "format_version": 1, "x": RunsCommand()})),
    Bad("resume-checkpoint-version-string", RESUME, f"{CKPT}: checkpoint format version '1' is not supported",
        run_folder(changed(format_version="1"))),
    Bad("resume-checkpoint-no-counters", RESUME, f"{CKPT}: checkpoint has no 'counters' entry",
        run_folder(changed(counters=None))),
    Bad("resume-checkpoint-counter-type", RESUME, f"{CKPT}: checkpoint counter 'episode' is '2'",
        run_folder(changed(counters__episode="2"))),
    Bad("resume-checkpoint-no-online", RESUME, f"{CKPT}: checkpoint has no 'online' entry",
        run_folder(changed(agent__online=None))),
    Bad("resume-checkpoint-nan-weights", RESUME, f"{CKPT}: checkpoint tensor online.features.0.weight holds NaN",
        run_folder(changed(agent__online=nan_first))),
    Bad("resume-checkpoint-wrong-shape", RESUME,
        f"{CKPT}: checkpoint tensor target.value_out.weight_mu has shape (7, 5), this network (51, 32)",
        run_folder(changed(agent__target=wrong_shape))),
    Bad("resume-checkpoint-replay-shape", RESUME, f"{CKPT}: checkpoint replay array 'frames'",
        run_folder(changed(agent__replay__frames=lambda t: t[:10]))),
    Bad("resume-episodes-negative", RESUME + ["--episodes", "-1"],
        "--episodes: invalid field episodes: Input should be greater than or equal to 1", run_folder()),
    Bad("resume-episodes-fewer-than-done", RESUME + ["--episodes", "1"],
        "r: --episodes 1 is fewer than the 2 episodes the run has trained", run_folder()),
    # model.pt: every key the loader uses is checked, tensors against the network, weights finite
    Bad("eval-model-no-config", EVAL, "m.pt: checkpoint has no 'config' entry", model(changed(config=None))),
    Bad("eval-model-no-online", EVAL, "m.pt: checkpoint has no 'online' entry", model(changed(online=None))),
    Bad("eval-model-version-string", EVAL, "m.pt: checkpoint format version '1' is not an integer",
        model(changed(meta__format_version="1"))),
    Bad("eval-model-observation-not-dict", EVAL, "m.pt: checkpoint observation spec [4, 84, 84] is not",
        model(changed(meta__observation=[4, 84, 84]))),
    Bad("eval-model-wrong-shape", EVAL,
        "m.pt: checkpoint tensor online.value_out.weight_mu has shape (7, 5), this network (51, 32)",
        model(changed(online=wrong_shape))),
    Bad("eval-model-nan-weights", EVAL, "m.pt: checkpoint tensor online.features.0.weight holds NaN or infinite",
        model(changed(online=nan_first))),
    Bad("eval-model-huge-network", EVAL, "m.pt: checkpoint config: hidden 1000000000 / atoms 51 needs about",
        model(changed(config__hidden=10**9, meta__hidden=10**9))),
    Bad("train-init-nan-weights", TRAIN + ["--init", "m.pt"], "m.pt: checkpoint tensor online.features.0.weight",
        both(files(c_yaml=TOY), model(changed(online=nan_first, meta__phantom="gwtool/ToyGoalSide-v0")))),
    # sizes from a file are bounded by what the machine has
    Bad("threads-beyond-cores", TRAIN, "c.yaml: invalid field threads: 100000 threads, but this machine gives",
        files(c_yaml=TOY + "threads: 100000\n")),
    Bad("buffer-beyond-memory", TRAIN, "c.yaml: invalid field agent: buffer_size 100000000000 needs about",
        files(c_yaml=TOY.replace("buffer_size: 500", "buffer_size: 100000000000"))),
    Bad("buffer-not-an-integer", TRAIN, "c.yaml: invalid field agent.buffer_size: Input should be a valid integer",
        files(c_yaml=TOY.replace("buffer_size: 500", "buffer_size: 1e11"))),  # YAML 1.1 reads 1e11 as a string
    Bad("hidden-beyond-memory", TRAIN, "c.yaml: invalid field agent: hidden 10000000000 / atoms 51 needs about",
        files(c_yaml=TOY.replace("hidden: 32", "hidden: 10000000000"))),
    Bad("batch-beyond-memory", TRAIN, "c.yaml: invalid field agent: batch_size 10000000000 needs about",
        files(c_yaml=TOY.replace("batch_size: 8", "batch_size: 10000000000"))),
    Bad("wire-travel-beyond-bound", TRAIN,
        "c.yaml: invalid field env.wire: invalid WireConfig: travel_mm must be in [1, 2000], got 1000000000.0",
        files(c_yaml="env: {wire: {travel_mm: 1.0e9}}\n")),
    Bad("wire-travel-shorter-than-an-episode", TRAIN,
        "wire.travel_mm (200 mm) is shorter than an episode can insert (max_steps x advance_mm = 240 mm): raise wire.travel_mm",
        files(c_yaml="env: {max_steps: 600}\n")),
    Bad("wire-settle-commands-beyond-bound", TRAIN,
        "c.yaml: invalid field env.wire: invalid WireConfig: settle_commands must be a whole number in [0, 100]",
        files(c_yaml="env: {wire: {settle_commands: 100000000}}\n")),
    Bad("setup-nan-direction", TRAIN, "setup: s.yaml: line 41: invalid field catheter.segments.1.arc.toward.0: Input should be a finite number",
        files(c_yaml="env: {setup: s.yaml}\n", s_yaml=SETUP_NAN)),
    Bad("wra-nan-in-config", TRAIN, "c.yaml: invalid field fill.wra: must be three non-negative probabilities",
        files(c_yaml=TOY + "fill: {steps: 40, wra: [.nan, 0, 1]}\n")),
    # options
    Bad("train-seed-negative", TRAIN + ["--seed", "-1"], "--seed must be between 0 and 4294967295, got -1",
        files(c_yaml=TOY)),
    Bad("train-seed-24-digits", TRAIN + ["--seed", "123456789012345678901234"],
        "--seed must be between 0 and 4294967295, got 123456789012345678901234", files(c_yaml=TOY)),
    Bad("train-seed-in-config", TRAIN, "c.yaml: invalid field seed: Input should be less than or equal to 4294967295",
        files(c_yaml=TOY + "seed: 123456789012345678901234\n")),
    Bad("train-out-is-a-file", TRAIN, "r: output path exists and is not a folder", files(c_yaml=TOY, r="taken\n")),
    Bad("resume-out-is-a-file", RESUME, "r: output path exists and is not a folder", files(r="taken\n")),
    Bad("train-wra-nan", TRAIN + ["--wra", "nan,0,1"], "--wra wants three comma-separated finite probabilities",
        files(c_yaml=TOY)),
    Bad("train-resume-episodes-negative-no-run", RESUME + ["--episodes", "-1"], "r: cannot resume: run folder does not"),
    Bad("eval-seed-negative", EVAL + ["--seed", "-1"], "--seed must be between 0 and 4294967295, got -1", model()),
    Bad("eval-out-is-a-file", EVAL, "ev: output path exists and is not a folder", both(model(), files(ev="taken\n"))),
    Bad("eval-episodes-zero", EVAL[:5] + ["0"] + EVAL[6:], "--episodes must be at least 1, got 0", model()),
    Bad("navigate-seed-negative", ["navigate", "--target", "prox-main", "-o", "nav", "--seed", "-1"],
        "--seed must be between 0 and 4294967295, got -1"),
    Bad("navigate-seed-24-digits", ["navigate", "--target", "prox-main", "-o", "nav", "--seed",
                                    "123456789012345678901234"], "--seed must be between 0 and 4294967295"),
]


@pytest.mark.parametrize("case", TABLE, ids=str)
def test_bad_input(case, tmp_path, monkeypatch):
    check_bad_input(case, tmp_path, monkeypatch)


def test_a_checkpoint_holding_code_does_not_run_it(tmp_path, monkeypatch):
    """The hostile last.pt of the table: its command would create ./pwned; the error is one line naming it."""
    case = next(c for c in TABLE if c.id == "resume-checkpoint-runs-code")
    line = check_bad_input(case, tmp_path, monkeypatch)
    assert not (tmp_path / "pwned").exists() and "r/checkpoints/last.pt" in line


def test_table_ids_are_unique():
    ids = [c.id for c in TABLE]
    assert len(ids) == len(set(ids))
