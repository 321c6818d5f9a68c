"""`gwtool demo export --minari`: demo folders round-trip through a Minari dataset read back with minari."""

from __future__ import annotations

import json

import numpy as np
import pytest

minari = pytest.importorskip("minari")
pytest.importorskip("h5py")

from typer.testing import CliRunner  # noqa: E402

from gwtool.cli.main import app  # noqa: E402
from gwtool.demo.format import DemoEpisode, save_episode  # noqa: E402
from gwtool.demo.minari_export import export_minari, stack_frames  # noqa: E402

# (steps, terminated, truncated, aborted, target)
EPISODES = [(5, True, False, False, "prox-main"), (2, False, True, False, "prox-side"), (7, True, False, False, "prox-main")]


def _frames(k: int, t: int) -> np.ndarray:
    """Frame j of episode k: value 40k + 5j with a bright pixel at (j, k), so each frame is unique."""
    f = np.empty((t + 1, 84, 84), np.uint8)
    for j in range(t + 1):
        f[j] = 40 * k + 5 * j
        f[j, j, k] = 255
    return f


def _episode(k: int, t: int, terminated: bool, truncated: bool, aborted: bool, target: str) -> DemoEpisode:
    rng = np.random.default_rng(k)
    return DemoEpisode(
        frames=_frames(k, t),
        actions=rng.integers(0, 3, t),
        rewards=rng.normal(-0.1, 0.05, t).astype(np.float32),
        tip_px=np.column_stack([np.arange(t + 1) + 100.0 * k, np.arange(t + 1) * 2.0]),
        key_times=np.arange(t) * 0.5,
        target=target, source="script", phantom="lad2d", phantom_hash="abc123",
        success=terminated, terminated=terminated, truncated=truncated, aborted=aborted,
        terminal_reason="goal" if terminated else ("max_steps" if truncated else "operator-abort"), seed=10 + k,
    )


@pytest.fixture()
def demo_dir(tmp_path):
    d = tmp_path / "demos"
    episodes = [_episode(k, *spec) for k, spec in enumerate(EPISODES)]
    for k, ep in enumerate(episodes, start=1):
        save_episode(d / f"episode_{k:05d}.npz", ep)
    aborted = _episode(3, 3, False, False, True, "prox-side")
    save_episode(d / "aborted" / "episode_00004.npz", aborted)
    return d, episodes, aborted


@pytest.fixture()
def root(tmp_path, monkeypatch):
    r = tmp_path / "minari"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(r))  # minari.load_dataset reads the same root
    return r


def test_stack_frames_matches_env_stacking():
    frames = np.arange(5)[:, None, None] * np.ones((1, 2, 2), np.uint8)
    obs = stack_frames(frames)
    assert obs.shape == (5, 4, 2, 2)
    assert obs[0, :, 0, 0].tolist() == [0, 0, 0, 0]
    assert obs[2, :, 0, 0].tolist() == [0, 0, 1, 2]
    assert obs[4, :, 0, 0].tolist() == [1, 2, 3, 4]


def test_export_round_trip(demo_dir, root):
    d, episodes, _ = demo_dir
    path = export_minari(d, "gwtool/lad2d-test-v0", root=root)
    assert path == root / "gwtool" / "lad2d-test-v0"
    assert not [p for p in root.iterdir() if p.name.startswith(".gwtool-export-")]
    ds = minari.load_dataset("gwtool/lad2d-test-v0")
    assert ds.total_episodes == 3
    assert ds.total_steps == 5 + 2 + 7
    assert ds.observation_space.shape == (4, 84, 84) and ds.observation_space.dtype == np.uint8
    assert ds.action_space.n == 3
    meta = ds.storage.metadata
    assert meta["author"] == {"gwtool"}
    assert (meta["phantom"], meta["phantom_hash"], meta["source"]) == ("lad2d", "abc123", "script")
    assert meta["targets"] == ["prox-main", "prox-side"]
    for ep, src, (t, term, trunc, _, _) in zip(ds.iterate_episodes(), episodes, EPISODES):
        assert ep.observations.shape == (t + 1, 4, 84, 84)
        np.testing.assert_array_equal(ep.observations, stack_frames(src.frames))
        np.testing.assert_array_equal(ep.actions, src.actions)
        np.testing.assert_allclose(ep.rewards, src.rewards, rtol=1e-6)
        np.testing.assert_allclose(ep.infos["tip_px"], src.tip_px)
        assert ep.terminations.tolist() == [False] * (t - 1) + [term]
        assert ep.truncations.tolist() == [False] * (t - 1) + [trunc]
    # episode 2 (k=2, 7 steps), observation at t=1: frames 0, 0, 0, 1 newest last
    ep2 = list(ds.iterate_episodes([2]))[0]
    obs = ep2.observations[1]
    assert obs[:, 50, 50].tolist() == [80, 80, 80, 85]
    assert obs[3, 1, 2] == 255 and obs[2, 0, 2] == 255
    ep_meta = list(ds.storage.get_episode_metadata([0, 1]))
    assert ep_meta[0]["demo_file"] == "episode_00001.npz" and ep_meta[1]["target"] == "prox-side"
    assert ep_meta[0]["seed"] == 10


def test_include_aborted_is_truncated(demo_dir, root):
    d, _, aborted = demo_dir
    export_minari(d, "ab-v1", root=root, include_aborted=True)
    ds = minari.load_dataset("ab-v1")
    assert ds.total_episodes == 4 and ds.total_steps == 5 + 2 + 7 + 3
    last = list(ds.iterate_episodes([3]))[0]
    np.testing.assert_array_equal(last.actions, aborted.actions)
    assert last.terminations.tolist() == [False, False, False]
    assert last.truncations.tolist() == [False, False, True]
    last_meta = list(ds.storage.get_episode_metadata([3]))[0]
    assert last_meta["aborted"] == True  # noqa: E712 (numpy bool from h5py attrs)
    assert last_meta["demo_file"] == "aborted/episode_00004.npz"


def test_cli_export_and_errors(demo_dir, root, tmp_path):
    d, _, _ = demo_dir
    runner = CliRunner()
    args = ["demo", "export", str(d), "--minari", "cli-test-v0", "--root", str(root)]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "cli-test-v0" in res.output
    meta = json.loads((root / "cli-test-v0" / "data" / "metadata.json").read_text())
    assert meta["total_episodes"] == 3

    res = runner.invoke(app, args)  # the same id again
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "already exists" in lines[0] and "--force" in lines[0]

    # --force replaces it, here with the aborted episode too
    res = runner.invoke(app, args + ["--force", "--include-aborted"])
    assert res.exit_code == 0, res.output
    assert json.loads((root / "cli-test-v0" / "data" / "metadata.json").read_text())["total_episodes"] == 4

    empty = tmp_path / "empty"
    empty.mkdir()
    res = runner.invoke(app, ["demo", "export", str(empty), "--minari", "empty-v0", "--root", str(root)])
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "no demonstration episodes" in lines[0] and str(empty) in lines[0]
    assert not (root / "empty-v0").exists()

    res = runner.invoke(app, ["demo", "export", str(d), "--minari", "no version", "--root", str(root)])
    assert res.exit_code == 2 and "malformed Minari dataset id" in res.output


def test_corrupt_episode_writes_nothing(demo_dir, root):
    d, _, _ = demo_dir
    (d / "episode_00002.npz").write_bytes(b"not a zip")
    res = CliRunner().invoke(app, ["demo", "export", str(d), "--minari", "bad-v0", "--root", str(root)])
    assert res.exit_code == 2
    assert "episode_00002.npz" in res.output and "corrupt" in res.output
    assert not (root / "bad-v0").exists()


def test_mixed_phantoms_rejected(demo_dir, root):
    d, _, _ = demo_dir
    other = _episode(5, 2, True, False, False, "prox-main")
    other.phantom_hash = "ffff"
    save_episode(d / "episode_00009.npz", other)
    res = CliRunner().invoke(app, ["demo", "export", str(d), "--minari", "mixed-v0", "--root", str(root)])
    assert res.exit_code == 2 and "episode_00009.npz" in res.output and "one phantom per dataset" in res.output


def test_observations_equal_the_environments(tmp_path, root):
    """A few real GuidewireEnv steps: the exported observations are exactly what the env returned."""
    pytest.importorskip("gwtool._rodsim")
    from gwtool.env.env import GuidewireEnv

    env = GuidewireEnv(phantom="lad2d", stage="proximal", max_steps=6, seed=0)
    obs, info = env.reset(seed=3, options={"target": "prox-main"})
    observations, frames, tips, actions, rewards = [obs], [env.last_frame.copy()], [info["tip_px"]], [], []
    for a in (0, 0, 2, 0, 1, 0):
        obs, r, terminated, truncated, info = env.step(a)
        observations.append(obs)
        frames.append(env.last_frame.copy())
        tips.append(info["tip_px"])
        actions.append(a)
        rewards.append(r)
        if terminated or truncated:
            break
    demo = DemoEpisode(frames=np.stack(frames), actions=actions, rewards=rewards, tip_px=np.stack(tips),
                       key_times=np.zeros(len(actions)), target="prox-main", phantom=str(env.phantom.id),
                       phantom_hash=str(env.phantom.hash), terminated=terminated, truncated=truncated)
    save_episode(tmp_path / "real" / "episode_00001.npz", demo)
    export_minari(tmp_path / "real", "real-v0", root=root)
    ep = next(minari.load_dataset("real-v0").iterate_episodes())
    np.testing.assert_array_equal(ep.observations, np.stack(observations))
    assert ep.truncations[-1] == truncated and ep.terminations[-1] == terminated


@pytest.mark.parametrize("dataset_id", ["rel-v0", "gwtool/rel-v0"])
def test_relative_root_and_exporting_twice(demo_dir, tmp_path, monkeypatch, dataset_id):
    """`--root mroot` relative to the working folder (once joined twice), then the same id again."""
    d, _, _ = demo_dir
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "mroot"))
    runner = CliRunner()
    args = ["demo", "export", str(d), "--minari", dataset_id, "--root", "mroot"]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert minari.load_dataset(dataset_id).total_episodes == 3
    assert not [p for p in (tmp_path / "mroot").iterdir() if p.name.startswith(".gwtool-export-")]

    res = runner.invoke(app, args)  # the same id again: refused, the dataset kept
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2 and len(lines) == 1 and "already exists" in lines[0] and "--force" in lines[0]
    assert minari.load_dataset(dataset_id).total_episodes == 3

    res = runner.invoke(app, args + ["--force", "--include-aborted"])  # replaced, nothing left behind
    assert res.exit_code == 0, res.output
    assert minari.load_dataset(dataset_id).total_episodes == 4
    assert not [p for p in (tmp_path / "mroot").rglob(".gwtool-export-*")]
