"""`gwtool demo list` and `gwtool demo replay` on demonstration folders of known content, and their bad input."""

from __future__ import annotations

import json

import imageio.v3 as iio
import numpy as np
import pytest
from typer.testing import CliRunner

from gwtool.cli.main import app
from gwtool.demo.format import DemoEpisode, save_episode
from gwtool.errors import GwtoolError
from gwtool.recorder.listing import format_steps, summarise_folder
from gwtool.recorder.replay import annotated_frames, render_gif, resolve_episode_path


def _episode(steps: int, target: str, success: bool = True, aborted: bool = False, seed: int = 0) -> DemoEpisode:
    rng = np.random.default_rng(seed)
    frames = np.zeros((steps + 1, 84, 84), np.uint8)
    for t in range(steps + 1):  # a bright column that moves one pixel per step: every frame differs
        frames[t, :, t % 84] = 255
    return DemoEpisode(
        frames=frames,
        actions=rng.integers(0, 3, steps),
        rewards=np.full(steps, -0.001),
        tip_px=np.cumsum(rng.random((steps + 1, 2)), axis=0),
        key_times=np.arange(steps) * 0.3,
        target=target,
        source="human",
        phantom="lad2d",
        phantom_hash="h" * 16,
        success=success,
        aborted=aborted,
        terminal_reason="goal" if success else "terminal_signal",
        operator="op7",
    )


@pytest.fixture()
def folder(tmp_path):
    d = tmp_path / "demos"
    for i, (steps, target, ok) in enumerate([(50, "prox-main", True), (82, "prox-main", True),
                                             (120, "prox-side", True), (40, "prox-side", False)], start=1):
        save_episode(d / f"episode_{i:05d}.npz", _episode(steps, target, ok, seed=i))
    save_episode(d / "aborted" / "episode_00005.npz", _episode(7, "prox-main", False, aborted=True))
    return d


def test_summary_counts_and_steps_mean_sd(folder):
    s = summarise_folder(folder)
    rows = {r.target: r for r in s.targets}
    assert (rows["prox-main"].episodes, rows["prox-main"].successes) == (2, 2)
    assert (rows["prox-side"].episodes, rows["prox-side"].successes) == (2, 1)
    assert rows["prox-main"].steps_mean == pytest.approx(66.0)
    assert rows["prox-main"].steps_sd == pytest.approx(np.std([50, 82], ddof=1))
    assert s.overall.steps_mean == pytest.approx(73.0)
    assert s.overall.steps_sd == pytest.approx(np.std([50, 82, 120, 40], ddof=1))
    assert (s.aborted, s.transitions) == (1, 292)
    assert format_steps(s.overall) == f"73.0 ± {np.std([50, 82, 120, 40], ddof=1):.1f}"
    assert rows["prox-side"].operators == ("op7",)


def test_cli_list_prints_table(folder):
    res = CliRunner().invoke(app, ["demo", "list", str(folder)])
    assert res.exit_code == 0, res.output
    assert "prox-main" in res.output and "prox-side" in res.output
    assert "66.0 ± 22.6" in res.output  # sd of (50, 82) with ddof=1 is 22.63
    assert "292 transitions; 1 aborted" in res.output


def test_list_truncated_file_is_a_clear_error(folder):
    p = folder / "episode_00002.npz"
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    with pytest.raises(GwtoolError, match="episode_00002.npz: truncated or corrupt"):
        summarise_folder(folder)
    res = CliRunner().invoke(app, ["demo", "list", str(folder)])
    assert res.exit_code == 2
    assert "truncated or corrupt" in res.output


def test_list_newer_format_version_is_a_clear_error(folder):
    p = folder / "episode_00003.npz"
    with np.load(p) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["meta"]))
    meta["format_version"] = 99
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(p, **arrays)
    res = CliRunner().invoke(app, ["demo", "list", str(folder)])
    assert res.exit_code == 2
    assert "format version 99 is not supported" in res.output


def test_list_missing_folder(tmp_path):
    res = CliRunner().invoke(app, ["demo", "list", str(tmp_path / "nope")])
    assert res.exit_code == 2 and "does not exist" in res.output


def test_replay_gif_has_one_annotated_frame_per_state(folder, tmp_path):
    out = tmp_path / "ep.gif"
    res = CliRunner().invoke(app, ["demo", "replay", str(folder / "episode_00001"), "-o", str(out), "--scale", "3"])
    assert res.exit_code == 0, res.output
    gif = iio.imread(out, index=None)
    assert gif.shape[0] == 51  # 50 steps + the frame after reset
    assert gif.shape[1:3] == (84 * 3 + 40, 84 * 3)
    # the bright column of frame t sits at x = 3t..3t+2 below the banner
    body = gif[..., 40:, :, 0].astype(int)
    assert body[10, :, 30:33].mean() > 200 and body[10, :, 60:63].mean() < 30
    assert not np.array_equal(gif[0, :40], gif[1, :40])  # the banner's step counter changes


def test_replay_annotations_name_the_action(folder):
    from gwtool.demo.format import load_episode

    ep = load_episode(folder / "episode_00004.npz")
    frames = annotated_frames(ep, scale=2)
    assert len(frames) == ep.steps + 1 and frames[0].shape == (40 + 168, 168, 3)
    assert resolve_episode_path(folder / "4") == folder / "episode_00004.npz"


def test_replay_of_truncated_file_keeps_old_output(folder, tmp_path):
    p = folder / "episode_00001.npz"
    p.write_bytes(p.read_bytes()[:100])
    out = tmp_path / "old.gif"
    out.write_bytes(b"previous")
    with pytest.raises(GwtoolError, match="truncated or corrupt"):
        render_gif(p, out)
    res = CliRunner().invoke(app, ["demo", "replay", str(p), "-o", str(out)])
    assert res.exit_code == 2
    assert out.read_bytes() == b"previous"
    res = CliRunner().invoke(app, ["demo", "replay", str(folder / "episode_00042.npz"), "-o", str(out)])
    assert res.exit_code == 2 and "no such demonstration episode" in res.output
