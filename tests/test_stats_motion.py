"""Tip motion per command (Figure 6c/d) on constructed trajectories with known displacements."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gwtool.errors import GwtoolError
from gwtool.stats.motion import (DISPLACEMENT_BINS, WAIT_BINS, commands_before_move, displacement_bin,
                                 motion_stats, visible_displacements)
from gwtool.runs import Trajectory, list_trajectories, load_trajectory


def path_from_steps(steps_px, angle=0.3) -> np.ndarray:
    """Tip positions moving the given distances along a fixed direction, starting at (100, 50)."""
    u = np.array([np.cos(angle), np.sin(angle)])
    return np.array([100.0, 50.0]) + np.concatenate([[0.0], np.cumsum(steps_px)])[:, None] * u


def traj(steps_px, actions, zone=None, episode=0) -> Trajectory:
    return Trajectory(episode, path_from_steps(steps_px), np.asarray(actions), "main",
                      None if zone is None else np.asarray(zone), Path(f"episode_{episode:05d}.npz"))


def test_bins_on_rounded_pixels():
    d = np.array([0.0, 0.49, 0.5, 1.4, 2.49, 2.5, 5.4, 5.5, 10.4, 10.5, 30.0])
    assert [DISPLACEMENT_BINS[i] for i in displacement_bin(d)] == [
        "0", "0", "1-2", "1-2", "1-2", "3-5", "3-5", "6-10", "6-10", ">10", ">10"]


def test_counts_per_command_and_zone():
    steps = [0.0, 1.4, 2.6, 10.4, 10.6, 0.0, 0.2, 5.0]
    actions = [0, 0, 1, 0, 2, 2, 1, 0]
    zone = ["proximal"] * 5 + ["medial"] * 4  # per position; command t takes the zone before it
    st = motion_stats([traj(steps, actions, zone)])
    f = st.displacement["all"]["F"]
    assert f.tolist() == [1, 1, 1, 1, 0]  # F moves 0.0 -> 0, 1.4 -> 1-2, 10.4 -> 6-10, 5.0 -> 3-5
    assert st.displacement["proximal"]["F"].tolist() == [1, 1, 0, 1, 0]
    assert st.displacement["medial"]["F"].tolist() == [0, 0, 1, 0, 0]
    assert st.displacement["all"]["B"].tolist() == [1, 0, 1, 0, 0]  # 2.6 -> 3, 0.2 -> 0
    assert st.displacement["medial"]["R"].tolist() == [1, 0, 0, 0, 0]
    assert st.displacement["proximal"]["R"].tolist() == [0, 0, 0, 0, 1]
    rows = {(r["zone"], r["command"]): r for r in st.rows("P2")}
    assert rows[("all", "F")]["n"] == 4 and rows[("all", "F")]["p_3-5"] == pytest.approx(0.25)
    assert rows[("all", "B")]["p_0"] == pytest.approx(0.5)


def test_deadband_accumulates_small_moves():
    tip = path_from_steps([0.6] * 4)
    assert np.allclose(visible_displacements(tip), 0.6)
    assert np.allclose(visible_displacements(tip, deadband=1.0), [0, 1.2, 0, 1.2])
    assert np.allclose(visible_displacements(tip, deadband=3.0), 0.0)
    st0, st1 = motion_stats([traj([0.6] * 4, [0] * 4)]), motion_stats([traj([0.6] * 4, [0] * 4)], deadband=1.0)
    assert st0.displacement["all"]["F"].tolist() == [0, 4, 0, 0, 0]
    assert st1.displacement["all"]["F"].tolist() == [2, 2, 0, 0, 0]
    with pytest.raises(GwtoolError, match="deadband must be >= 0"):
        visible_displacements(tip, deadband=-1)


def test_commands_before_move_and_censoring():
    disp = np.array([0, 0, 0, 3, 0, 5, 0, 0.2])
    waits, censored = commands_before_move(disp, np.array([0, 0, 0, 0, 2, 1, 0, 0]))
    assert waits == [(0, 4), (1, 2)] and censored == 2
    st = motion_stats([traj([0, 0, 0, 3, 0, 5, 0, 0.2], [0, 0, 0, 0, 2, 1, 0, 0]),
                       traj([1] + [0] * 11 + [4], [2] * 13, episode=1)])
    assert st.waits["F"].tolist() == [0, 0, 0, 1, 0, 0, 0]
    assert st.waits["B"].tolist() == [0, 1, 0, 0, 0, 0, 0]
    assert st.waits["R"].tolist() == [1, 0, 0, 0, 0, 0, 1]  # 1 command, then 12 (> 10)
    assert st.censored == 2 and st.episodes == 2
    assert [r["moves"] for r in st.wait_rows("m")] == [1, 1, 2] and len(WAIT_BINS) == 7


def test_trajectory_files_and_errors(tmp_path):
    folder = tmp_path / "trajectories"
    folder.mkdir()
    np.savez(folder / "episode_00010.npz", tip_px=path_from_steps([1.0, 2.0]), actions=np.array([0, 2]),
             target=np.array("prox-main"), zone=np.array(["proximal"] * 3))
    np.savez(folder / "episode_00002.npz", tip_px=np.zeros((3, 2)), actions=np.array([0, 1]), target=np.array("a"))
    (folder / "notes.txt").write_text("x")
    files = list_trajectories(folder)
    assert [p.name for p in files] == ["episode_00002.npz", "episode_00010.npz"]
    tr = load_trajectory(files[1])
    assert tr.episode == 10 and tr.target == "prox-main" and tr.zone.tolist() == ["proximal"] * 3
    bad = {
        "episode_00003.npz": (dict(tip_px=np.zeros((2, 2)), actions=np.array([0, 1])), "tip_px has shape (2, 2), expected (3, 2)"),
        "episode_00004.npz": (dict(tip_px=np.zeros((3, 2)), actions=np.array([0, 5])), "actions must be integers 0"),
        "episode_00005.npz": (dict(actions=np.array([0])), "missing array(s) tip_px"),
        "episode_00006.npz": (dict(tip_px=np.zeros((3, 2)), actions=np.array([0, 1]), zone=np.array(["a"])), "zone has length 1"),
    }
    for name, (arrays, msg) in bad.items():
        np.savez(folder / name, **arrays)
        with pytest.raises(GwtoolError, match=msg.replace("(", r"\(").replace(")", r"\)")) as exc:
            load_trajectory(folder / name)
        assert name in str(exc.value)
    (folder / "episode_00007.npz").write_bytes(b"not a zip")
    with pytest.raises(GwtoolError, match="truncated or corrupt trajectory file"):
        load_trajectory(folder / "episode_00007.npz")


def test_zones_from_the_phantom_when_the_file_has_none(tmp_path):
    pytest.importorskip("gwtool.phantom")
    from gwtool.phantom import Phantom
    from gwtool.stats.motion import motion_by_model
    from gwtool.runs import EPISODE_COLUMNS, load_run

    try:
        ph = Phantom.load("lad2d")
    except GwtoolError as exc:
        pytest.skip(f"bundled phantom unavailable: {exc}")
    path = np.asarray(ph.targets["dist-main"].path_px, float)[::3]  # entry -> distal target along the main vessel
    run = tmp_path / "D2-s0"
    (run / "trajectories").mkdir(parents=True)
    (run / "episodes.csv").write_text(",".join(EPISODE_COLUMNS) + "\n1,dist-main,1,10,1,1,0,0,goal\n")
    (run / "config.yaml").write_text("model: D2\nphantom: lad2d\n")
    np.savez(run / "trajectories" / "episode_00001.npz", tip_px=path, actions=np.zeros(len(path) - 1, int),
             target=np.array("dist-main"))
    st = motion_by_model([load_run(run)], progress=False)["D2"]
    counts = {z: int(t["F"].sum()) for z, t in st.displacement.items()}
    assert set(counts) == {"all", "proximal", "medial", "distal"}
    assert counts["proximal"] + counts["medial"] + counts["distal"] == counts["all"] == len(path) - 1
    assert min(counts["proximal"], counts["medial"], counts["distal"]) > 3


def test_four_forward_runs_and_camera_scale():
    from gwtool.stats.motion import still_four_forward

    # F F F F F (no visible move until the fifth) R F F F F with moves on the last.
    disp = np.array([0, 0, 0, 0, 4, 0, 0, 0, 0, 6.0])
    actions = np.array([0, 0, 0, 0, 0, 2, 0, 0, 0, 0])
    assert still_four_forward(disp, actions) == (3, 1)  # windows 0-3 (still), 1-4 (moved), 6-9 (moved)
    # 0.4 mm per forward on a 0.25 mm/px phantom is 1.6 px; a 0.17 mm/px camera sees 2.35 px per command.
    steps = [1.6] * 8
    st = motion_stats([traj(steps, [0] * 8)], deadband=4.0)
    assert st.displacement["all"]["F"].tolist() == [6, 0, 2, 0, 0]  # every third command reports 4.8 px
    cam = motion_stats([traj(steps, [0] * 8)], deadband=4.0, px_scale=0.25 / 0.17)
    assert cam.displacement["all"]["F"].tolist() == [4, 0, 4, 0, 0]  # every second reports 4.7 px
    assert cam.ffff_runs == 5 and cam.ffff_still == 0
    s = cam.summary()
    assert s["p_visible_F"] == pytest.approx(0.5) and np.isnan(s["p_visible_R"]) and s["ffff_still"] == 0.0
