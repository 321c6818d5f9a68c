"""Figures 4, 5 and 6c/d: valid PNG and SVG files with the expected axes and lines."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from gwtool.stats.motion import motion_stats
from gwtool.stats.plots import (moving_average, phase_episodes, plot_learning_curves, plot_motion,
                                plot_success_by_target, plot_trajectories)
from gwtool.runs import EPISODE_COLUMNS, load_run, load_runs
from gwtool.runs import load_trajectory

SVG_NS = "{http://www.w3.org/2000/svg}"


def write_run(folder: Path, n: int, model: str, seed: int, phantom: str | None = None, n_traj: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True)
    lines = [",".join(EPISODE_COLUMNS)]
    for i in range(n):
        s = int(rng.random() < i / n)
        lines.append(f"{i + 1},{'a' if i % 2 else 'b'},{s},{rng.integers(20, 200)},1.5,0.2,-0.1,0.05,x")
    (folder / "episodes.csv").write_text("\n".join(lines) + "\n")
    cfg = f"model: {model}\nseed: {seed}\n" + (f"phantom: {phantom}\n" if phantom else "")
    (folder / "config.yaml").write_text(cfg)
    if n_traj:
        (folder / "trajectories").mkdir()
        for k in range(n_traj):
            tip = np.cumsum(rng.normal(0, 2, (31, 2)), axis=0) + [60, 40]
            np.savez(folder / "trajectories" / f"episode_{1 + 10 * k:05d}.npz", tip_px=tip,
                     actions=rng.integers(0, 3, 30), target=np.array("a" if k % 2 else "b"))
    return folder


def svg_ids(path: Path) -> list[str]:
    return [el.get("id") for el in ET.parse(path).getroot().iter() if el.get("id")]


def assert_png(path: Path) -> tuple[int, int]:
    import matplotlib.image as mpimg

    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    return img.shape[:2]


def test_moving_average_and_phases():
    assert np.allclose(moving_average(np.arange(1.0, 7.0), 3)[2:], [2, 3, 4, 5])
    assert np.isnan(moving_average(np.arange(1.0, 7.0), 3)[:2]).all()
    files = [Path(f"episode_{i:05d}.npz") for i in range(30)]
    picks = phase_episodes(files, 4)
    assert [p.name for p in picks["early"]] == [f"episode_{i:05d}.npz" for i in range(4)]
    assert [p.name for p in picks["middle"]] == [f"episode_{i:05d}.npz" for i in range(13, 17)]
    assert [p.name for p in picks["late"]] == [f"episode_{i:05d}.npz" for i in range(26, 30)]
    assert {len(v) for v in phase_episodes(files[:2], 5).values()} == {1}
    assert phase_episodes([], 5) == {"early": [], "middle": [], "late": []}


def test_learning_curves_one_line_per_model(tmp_path):
    runs = load_runs([write_run(tmp_path / "P1-s0", 250, "P1", 0), write_run(tmp_path / "P1-s1", 240, "P1", 1),
                      write_run(tmp_path / "P2-s0", 250, "P2", 2)])
    paths = plot_learning_curves(runs, tmp_path / "out", window=50)
    assert [p.name for p in paths] == ["learning_curves.png", "learning_curves.svg"]
    assert_png(paths[0])
    ids = svg_ids(paths[1])
    assert sum(i.startswith("axes_") for i in ids) == 3
    for panel in ("success", "steps", "reward"):
        assert sorted(i for i in ids if i.startswith(f"{panel}-")) == [f"{panel}-P1", f"{panel}-P2"]


def test_success_by_target_one_panel_per_model_one_line_per_target(tmp_path):
    runs = load_runs([write_run(tmp_path / "P1-s0", 250, "P1", 0), write_run(tmp_path / "P1-s1", 240, "P1", 1),
                      write_run(tmp_path / "P2-s0", 250, "P2", 2)])
    png, svg = plot_success_by_target(runs, tmp_path / "out", window=50)
    assert_png(png)
    ids = svg_ids(svg)
    assert sum(i.startswith("axes_") for i in ids) == 2
    assert sorted(i for i in ids if i.startswith("target-")) == [
        "target-P1-a", "target-P1-b", "target-P2-a", "target-P2-b"]


def test_trajectories_on_plain_background_without_phantom(tmp_path):
    run = load_run(write_run(tmp_path / "r", 100, "P2", 0, phantom="no-such-phantom", n_traj=12))
    paths, note = plot_trajectories(run, tmp_path / "out", per_phase=3)
    assert "no-such-phantom" in note and "not available" in note
    assert_png(paths[0])
    ids = svg_ids(paths[1])
    assert sum(i.startswith("axes_") for i in ids) == 3
    assert sorted(i for i in ids if i.startswith("traj-early-")) == ["traj-early-1", "traj-early-11", "traj-early-21"]
    assert sorted(i for i in ids if i.startswith("traj-late-")) == ["traj-late-101", "traj-late-111", "traj-late-91"]
    assert len([i for i in ids if i.startswith("traj-middle-")]) == 3
    assert not list(ET.parse(paths[1]).getroot().iter(f"{SVG_NS}image"))


def test_trajectories_over_the_phantom_mask(tmp_path):
    run = load_run(write_run(tmp_path / "r", 100, "P2", 0, phantom="lad2d", n_traj=6))
    paths, note = plot_trajectories(run, tmp_path / "out")
    assert note == ""
    assert len(list(ET.parse(paths[1]).getroot().iter(f"{SVG_NS}image"))) == 3  # the mask under each phase


def test_motion_figure(tmp_path):
    folder = write_run(tmp_path / "r", 10, "P2", 0, n_traj=4)
    stats = {"P2": motion_stats([load_trajectory(p) for p in sorted((folder / "trajectories").iterdir())])}
    paths = plot_motion(stats, tmp_path / "out")
    assert_png(paths[0])
    assert sum(i.startswith("axes_") for i in svg_ids(paths[1])) == 2  # zone "all" + commands-before-move
    stats["P3"] = motion_stats([load_trajectory(p) for p in sorted((folder / "trajectories").iterdir())])
    stats["P3"].displacement["medial"] = stats["P3"].displacement["all"]
    assert sum(i.startswith("axes_") for i in svg_ids(plot_motion(stats, tmp_path / "o2")[1])) == 3
    assert stats["P2"].displacement["all"]["F"].sum() + stats["P2"].displacement["all"]["B"].sum() \
        + stats["P2"].displacement["all"]["R"].sum() == 4 * 30
