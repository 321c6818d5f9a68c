"""The robot log (the calibration input of issue 13): written row by row, read back validated; every kind of
bad log is a one-line error naming the file, the line and the field."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gwtool.errors import GwtoolError
from gwtool.robot.log import COLUMNS, LogMeta, RobotLogWriter, meta_path, read_log

META = LogMeta(mm_per_px=0.25, deadband_px=1.0, camera_mm_per_px=0.29, phantom="lad2d", phantom_hash="abc",
               robot="robot://127.0.0.1:5005")


def _write(path, episodes):
    w = RobotLogWriter(path, META)
    for ep in episodes:
        w.start_episode()
        for step, (cmd, tip, status, phase) in enumerate(ep):
            w.row(step, cmd, tip, status, phase, "proximal" if tip is not None else "")
    w.close()


def test_round_trip_and_episodes(tmp_path):
    path = tmp_path / "robot_log.csv"
    ep1 = [("", (18, 64), "ok", "start"), ("F", (18.5, 64.2), "ok", "init"), ("R", (18.5, 64.2), "ok", "agent"),
           ("F", (20.25, 65.5), "ok", "agent"), ("F", None, "lost", "agent")]
    ep2 = [("", (18, 64), "ok", "start"), ("B", (17.9, 63.8), "ok", "agent")]
    _write(path, [ep1, ep2])
    assert path.read_text().splitlines()[0] == ",".join(COLUMNS)
    assert json.loads(meta_path(path).read_text())["deadband_px"] == 1.0
    log = read_log(path)
    assert log.meta == META and len(log.rows) == 7
    eps = log.episodes()
    assert [e.episode for e in eps] == [1, 2]
    # episode 1 is cut at the lost tip: 3 commands with 4 positions
    assert list(eps[0].commands) == ["F", "R", "F"] and list(eps[0].actions) == [0, 2, 0] and eps[0].ended == "lost"
    assert np.allclose(eps[0].tip_px[-1], (20.25, 65.5)) and eps[0].tip_px.shape == (4, 2)
    assert list(eps[0].zone) == ["proximal"] * 4
    assert eps[1].ended == "ok" and list(eps[1].actions) == [1]
    # Continuing the same setup numbers the episodes on; a different setup is refused.
    w = RobotLogWriter(path, META)
    assert w.start_episode() == 3
    w.row(0, "", (18, 64), "ok", "start")
    w.close()
    assert read_log(path).rows[-1].episode == 3
    with pytest.raises(GwtoolError, match="another setup"):
        RobotLogWriter(path, META.model_copy(update={"deadband_px": 2.0}))


def test_a_row_cut_by_a_crash_is_ignored(tmp_path):
    path = tmp_path / "log.csv"
    _write(path, [[("", (18, 64), "ok", "start"), ("F", (19, 64), "ok", "agent")]])
    with open(path, "a") as fh:
        fh.write("1,2,F,20.0")  # no newline: the process died mid-row
    assert len(read_log(path).rows) == 2


def _bad(tmp_path, body: str, meta: dict | None = None):
    path = tmp_path / "bad.csv"
    path.write_text(body)
    meta_path(path).write_text(json.dumps(META.model_dump() if meta is None else meta))
    return path


@pytest.mark.parametrize("rows,match", [
    ("1,0,,18,64\n1,1,X,19,64\n", r"line 3: invalid field command"),
    ("1,0,,18,64\n1,2,F,19,64\n", r"line 3: episode 1 step 2, expected step 1"),
    ("1,0,,18,64\n1,1,F,19,64\n1,1,F,20,64\n", r"line 4: .*expected step 2"),
    ("1,0,,18,64\n1,1,F,nan,64\n", r"line 3: tip_x_px must be a finite number"),
    ("1,0,,18,64\n1,1,F,,64\n", r"line 3: .*tip_x_px must be a finite"),
    ("1,0,F,18,64\n", r"line 2: .*step 0 \(the start position\) has an empty command"),
    ("2,0,,18,64\n1,0,,18,64\n", r"line 3: episode 1 after episode 2"),
    ("1,0,,18\n", r"line 2: 4 fields, the header has 5"),
    ("0,0,,18,64\n", r"line 2: invalid field episode"),
])
def test_bad_rows(tmp_path, rows, match):
    path = _bad(tmp_path, "episode,step,command,tip_x_px,tip_y_px\n" + rows)
    with pytest.raises(GwtoolError, match=match) as info:
        read_log(path)
    assert str(path) in str(info.value)


def test_bad_headers_and_sidecars(tmp_path):
    with pytest.raises(GwtoolError, match="missing \\['tip_y_px'\\]"):
        read_log(_bad(tmp_path, "episode,step,command,tip_x_px\n"))
    with pytest.raises(GwtoolError, match="unknown \\['force'\\]"):
        read_log(_bad(tmp_path, "episode,step,command,tip_x_px,tip_y_px,force\n"))
    with pytest.raises(GwtoolError, match="field mm_per_px"):
        read_log(_bad(tmp_path, "episode,step,command,tip_x_px,tip_y_px\n", {"mm_per_px": -1, "deadband_px": 1}))
    with pytest.raises(GwtoolError, match="field deadband_px"):
        read_log(_bad(tmp_path, "episode,step,command,tip_x_px,tip_y_px\n", {"mm_per_px": 0.25}))
    path = tmp_path / "alone.csv"
    path.write_text("episode,step,command,tip_x_px,tip_y_px\n")
    with pytest.raises(GwtoolError, match="sidecar .* not found"):
        read_log(path)
    meta_path(tmp_path / "m.csv").write_text(json.dumps(META.model_dump()))
    with pytest.raises(GwtoolError, match="robot log not found"):
        read_log(tmp_path / "m.csv")
