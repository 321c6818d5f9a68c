"""The per-episode demonstration format: round trip, validation, truncation and version errors."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from gwtool.demo.format import (
    DemoEpisode,
    episode_paths,
    load_episode,
    load_folder,
    next_episode_path,
    save_episode,
)
from gwtool.errors import GwtoolError


def _episode(t: int = 5, **kw) -> DemoEpisode:
    rng = np.random.default_rng(0)
    return DemoEpisode(
        frames=rng.integers(0, 255, (t + 1, 84, 84), dtype=np.uint8),
        actions=rng.integers(0, 3, t),
        rewards=np.full(t, -0.001),
        tip_px=rng.random((t + 1, 2)) * 100,
        key_times=np.arange(t) * 0.25,
        target="prox-main",
        **kw,
    )


def test_round_trip_keeps_arrays_and_meta(tmp_path):
    ep = _episode(success=True, terminated=True, operator="op1", source="human")
    path = save_episode(tmp_path / "episode_00001.npz", ep)
    back = load_episode(path)
    np.testing.assert_array_equal(back.frames, ep.frames)
    np.testing.assert_array_equal(back.actions, ep.actions)
    np.testing.assert_allclose(back.rewards, ep.rewards)
    np.testing.assert_allclose(back.tip_px, ep.tip_px.astype(np.float32))
    assert (back.target, back.operator, back.source, back.success, back.steps) == ("prox-main", "op1", "human", True, 5)
    assert not list(tmp_path.glob(".*tmp"))


def test_inconsistent_lengths_rejected():
    with pytest.raises(ValueError, match="rewards length"):
        DemoEpisode(np.zeros((4, 84, 84)), [0, 1, 2], [0.0], np.zeros((4, 2)), [0, 1, 2], target="t")
    with pytest.raises(ValueError, match="actions outside"):
        DemoEpisode(np.zeros((2, 84, 84)), [5], [0.0], np.zeros((2, 2)), [0.0], target="t")


def test_truncated_file_is_a_clear_error(tmp_path):
    path = save_episode(tmp_path / "episode_00001.npz", _episode())
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(GwtoolError, match="truncated or corrupt") as err:
        load_episode(path)
    assert str(path) in str(err.value)


def test_other_version_is_refused(tmp_path):
    path = tmp_path / "episode_00001.npz"
    save_episode(path, _episode())
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    meta["format_version"] = 99
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)
    with pytest.raises(GwtoolError, match="version 99 is not supported"):
        load_episode(path)


def test_not_a_demo_file(tmp_path):
    path = tmp_path / "episode_00001.npz"
    np.savez(path, x=np.zeros(3))
    with pytest.raises(GwtoolError, match="missing"):
        load_episode(path)
    assert zipfile.is_zipfile(path)


def test_numbering_and_aborted_kept_apart(tmp_path):
    save_episode(next_episode_path(tmp_path), _episode())
    save_episode(next_episode_path(tmp_path, aborted=True), _episode(aborted=True))
    third = next_episode_path(tmp_path)
    assert third.name == "episode_00003.npz"
    save_episode(third, _episode())
    assert [p.name for p in episode_paths(tmp_path)] == ["episode_00001.npz", "episode_00003.npz"]
    assert len(load_folder(tmp_path, include_aborted=True)) == 3
    with pytest.raises(GwtoolError, match="does not exist"):
        episode_paths(tmp_path / "nope")


def test_atomic_files_follow_the_umask(tmp_path):
    import os

    from gwtool.fileio import atomic_write_text

    old = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "a.txt", "x")
    finally:
        os.umask(old)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o644


def test_stray_files_are_not_episodes(tmp_path):
    d = tmp_path / "demos"
    save_episode(d / "episode_00002.npz", _episode())
    save_episode(d / "episode_00010.npz", _episode())
    (d / "episode_abc.npz").write_bytes(b"whatever")
    (d / "episode_00003.npz.tmp").write_bytes(b"")
    assert [p.name for p in episode_paths(d)] == ["episode_00002.npz", "episode_00010.npz"]
    assert next_episode_path(d).name == "episode_00011.npz"


def test_demo_script_beside_a_stray_file_keeps_its_episode(tmp_path):
    """The hostile test's case: `demo script` recorded, then crashed on episode_abc.npz and lost the episode."""
    from typer.testing import CliRunner

    from gwtool.cli.main import app

    d = tmp_path / "demos"
    d.mkdir()
    (d / "episode_abc.npz").write_bytes(b"not mine")
    res = CliRunner().invoke(app, ["demo", "script", "--targets", "prox-main", "--episodes", "1", "-o", str(d)])
    assert res.exit_code == 0, res.output
    eps = load_folder(d)
    assert len(eps) == 1 and eps[0].success and (d / "episode_00001.npz").is_file()
    assert (d / "episode_abc.npz").read_bytes() == b"not mine"
