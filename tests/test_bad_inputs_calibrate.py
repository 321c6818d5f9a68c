"""Bad input to `gwtool calibrate`, one row per case (tests/badinput.py): robot logs (unknown commands,
non-monotone steps, NaN positions), motion-statistics files (missing cells, bad counts, several models),
calibration files (bounds outside the set-up field's physical range, unknown fields, invalid starts) and
options. Each: exit 2, one error line naming the file and the field, no traceback, nothing written."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from badinput import Bad, check_bad_input
from gwtool.robot.log import LogMeta
from gwtool.rodsim.setup import SETUPS_DIR
from gwtool.stats.motion import DISPLACEMENT_BINS, WAIT_BINS, MotionStats
from gwtool.stats.motion_file import to_json

GOOD_CAL = "parameters:\n  catheter.mu_k: {low: 0.02, high: 0.09}\n"
LOG_HEADER = "episode,step,command,tip_x_px,tip_y_px,zone,status,phase,time_s\n"
LOG_ROWS = ["1,0,,10.0,20.0,proximal,ok,start,0.0", "1,1,F,11.0,20.0,proximal,ok,agent,0.1",
            "1,2,R,11.0,21.5,proximal,ok,agent,0.2", "1,3,F,12.5,21.5,proximal,ok,agent,0.3"]


def files(log_rows=None, motion=None, cal=GOOD_CAL, sidecar=True):
    """./log.csv (+ log.json), ./motion.json and ./cal.yaml; each argument edits one of them."""
    def setup(tmp: Path) -> None:
        rows = LOG_ROWS if log_rows is None else log_rows
        (tmp / "log.csv").write_text(LOG_HEADER + "\n".join(rows) + "\n")
        if sidecar:
            (tmp / "log.json").write_text(LogMeta(mm_per_px=0.25, deadband_px=1.0).model_dump_json())
        data = _motion()
        if motion is not None:
            data = motion(data)
        (tmp / "motion.json").write_text(json.dumps(data))
        (tmp / "cal.yaml").write_text(cal)
    return setup


def _motion() -> dict:
    st = MotionStats(deadband=1.0, mm_per_px=0.25, episodes=2, steps=12)
    for zone in ("all", "proximal"):
        st.displacement[zone] = {c: np.array([1, 2, 0, 0, 0]) for c in "FBR"}
    st.waits = {c: np.array([3, 0, 0, 0, 0, 0, 0]) for c in "FBR"}
    return json.loads(json.dumps(to_json({"P2": st}, 1.0)))


def drop_cell(zone, command):
    return lambda d: {**d, "displacement": [r for r in d["displacement"]
                                            if (r["zone"], r["command"]) != (zone, command)]}


def edit_row(i, **changes):
    def edit(d):
        d["displacement"][i].update(changes)
        return d
    return edit


def second_model(d):
    d["displacement"] += [{**r, "model": "P1"} for r in d["displacement"]]
    d["commands_before_move"] += [{**r, "model": "P1"} for r in d["commands_before_move"]]
    return d


def log_row(i, row):
    rows = list(LOG_ROWS)
    rows[i] = row
    return rows


BENCH = (SETUPS_DIR / "bench_jl35.yaml").read_text()
DEPTH_LINE = BENCH.splitlines().index("  depth_mm: null") + 1
ROLLERS_LINE = BENCH.splitlines().index("  rollers:") + 2  # the grip mapping, from the line after its key
SUPPORT_LINE = BENCH.splitlines().index("  support_diameter_mm: 2.5") + 1


def bad_setup(tmp: Path) -> None:
    """./bad.yaml: the bundled bench set-up with a channel depth of -1 mm."""
    (tmp / "bad.yaml").write_text(BENCH.replace("  depth_mm: null", "  depth_mm: -1.0"))


def edited_setup(old: str, new: str):
    """./bad.yaml: the bundled bench set-up with one line changed."""
    assert old in BENCH
    return lambda tmp: (tmp / "bad.yaml").write_text(BENCH.replace(old, new, 1))


def run(target="log.csv", *extra):
    return ["calibrate", target, "--params", "cal.yaml", "-o", "out", *extra]


CASES = [
    # robot logs (read by gwtool.robot.log, owned there)
    Bad("log-unknown-command", run(), "log.csv: line 3: invalid field command: Input should be",
        files(log_rows=log_row(1, "1,1,X,11.0,20.0,proximal,ok,agent,0.1"))),
    Bad("log-non-monotone-steps", run(), "log.csv: line 4: episode 1 step 3, expected step 2",
        files(log_rows=log_row(2, "1,3,R,11.0,21.5,proximal,ok,agent,0.2"))),
    Bad("log-episodes-decrease", run(), "log.csv: line 7: episode 1 after episode 2",
        files(log_rows=LOG_ROWS + ["2,0,,10.0,20.0,proximal,ok,start,0.0", "1,4,F,12.5,21.5,,ok,agent,0.4"])),
    Bad("log-nan-position", run(), "log.csv: line 3: tip_x_px must be a finite number",
        files(log_rows=log_row(1, "1,1,F,nan,20.0,proximal,ok,agent,0.1"))),
    Bad("log-no-sidecar", run(), "log.json: robot log sidecar (mm per px, deadband) not found", files(sidecar=False)),
    Bad("log-no-command", run(), "log.csv: the robot log holds no episode with a command",
        files(log_rows=LOG_ROWS[:1])),
    # motion-statistics files (gwtool.stats.motion_file)
    Bad("motion-missing-cell", run("motion.json"), "motion.json: displacement: model 'P2' lacks the cell(s) proximal/B",
        files(motion=drop_cell("proximal", "B"))),
    Bad("motion-missing-bin", run("motion.json"), "motion.json: displacement.0: missing count(s) n_>10",
        files(motion=lambda d: (d["displacement"][0].pop("n_>10"), d)[1])),
    Bad("motion-negative-count", run("motion.json"), "motion.json: displacement.1: n_0 must be a whole number >= 0",
        files(motion=edit_row(1, n_0=-1))),
    Bad("motion-n-mismatch", run("motion.json"), "motion.json: displacement.2: n = 7 but the bin counts add up to 3",
        files(motion=edit_row(2, n=7))),
    Bad("motion-bad-command", run("motion.json"), "motion.json: invalid field displacement.0.command",
        files(motion=edit_row(0, command="X"))),
    Bad("motion-negative-deadband", run("motion.json"), "motion.json: invalid field deadband_px",
        files(motion=lambda d: {**d, "deadband_px": -1})),
    Bad("motion-wrong-format", run("motion.json"), "motion.json: invalid field format",
        files(motion=lambda d: {**d, "format": "something-else"})),
    Bad("motion-several-models", run("motion.json"), "motion.json: the file holds several models (P2, P1); choose one",
        files(motion=second_model)),
    Bad("motion-unknown-model", run("motion.json", "--model", "P9"), "motion.json: no model 'P9' in the file",
        files()),
    Bad("motion-not-json", run("motion.json"), "motion.json: not a JSON motion-statistics file",
        lambda tmp: (files()(tmp), (tmp / "motion.json").write_text("{nope"))),
    Bad("target-kind", run("cal.yaml"), "cal.yaml: a calibration target is a robot log", files()),
    # calibration files: bounds against the Setup model's own field constraints
    Bad("bounds-below-physical", run(), "cal.yaml: invalid field parameters.catheter.mu_k: low -0.1 is outside the physical "
        "range of the field (>= 0 and <= 2)", files(cal="parameters:\n  catheter.mu_k: {low: -0.1, high: 0.09}\n")),
    Bad("bounds-above-physical", run(), "cal.yaml: invalid field parameters.phantom.depth_mm: high 80 is outside the physical "
        "range of the field (> 0 and <= 50)",
        files(cal="parameters:\n  phantom.depth_mm: {low: 1.0, high: 80.0, start: 3.0}\n")),
    Bad("bounds-positive-field", run(), "invalid field parameters.drive.rollers.normal_force_n: low -1 is outside",
        files(cal="parameters:\n  drive.rollers.normal_force_n: {low: -1, high: 5}\n")),
    Bad("bounds-reversed", run(), "cal.yaml: line 2: invalid field parameters.catheter.mu_k: low (0.09) "
        "must be below high (0.02)", files(cal="parameters:\n  catheter.mu_k: {low: 0.09, high: 0.02}\n")),
    Bad("bounds-log-nonpositive", run(), "invalid field parameters.catheter.mu_k: a log-scale parameter "
        "needs low > 0", files(cal="parameters:\n  catheter.mu_k: {low: 0.0, high: 0.09, log: true}\n")),
    Bad("unknown-field", run(), "cal.yaml: invalid field parameters.catheter.friction: catheter has no field 'friction'",
        files(cal="parameters:\n  catheter.friction: {low: 0.1, high: 0.2}\n")),
    Bad("not-a-number-field", run(), "cal.yaml: invalid field parameters.catheter.name: not a number field",
        files(cal="parameters:\n  catheter.name: {low: 0.1, high: 0.2}\n")),
    Bad("unset-without-start", run(), "invalid field parameters.phantom.depth_mm: the base set-up leaves it unset (null); give start",
        files(cal="parameters:\n  phantom.depth_mm: {low: 1.0, high: 5.0}\n")),
    Bad("base-outside-bounds", run(), "invalid field parameters.catheter.mu_k: the base set-up's value 0.07 lies outside",
        files(cal="parameters:\n  catheter.mu_k: {low: 0.01, high: 0.05}\n")),
    Bad("start-outside-bounds", run(), "invalid field parameters.catheter.mu_k: start (0.5) must lie within",
        files(cal="parameters:\n  catheter.mu_k: {low: 0.01, high: 0.2, start: 0.5}\n")),
    Bad("start-invalid-setup", run(), "cal.yaml: invalid field parameters: the starting values are not a valid set-up "
        "(invalid field catheter: mu_k (0.2) must not exceed mu_s (0.1))",
        files(cal="parameters:\n  catheter.mu_k: {low: 0.01, high: 0.3, start: 0.2}\n")),
    Bad("no-parameters", run(), "cal.yaml: line 1: invalid field parameters: Field required", files(cal="setup: bench_jl35\n")),
    Bad("unknown-key", run(), "cal.yaml: line 4: invalid field search.trails: Extra inputs are not permitted",
        files(cal=GOOD_CAL + "search:\n  trails: 5\n")),
    Bad("unknown-setup", run(), "cal.yaml: invalid field setup: unknown set-up preset 'nope'", files(cal="setup: nope\n" + GOOD_CAL)),
    Bad("missing-setup-file", run(), "cal.yaml: invalid field setup:", files(cal="setup: absent.yaml\n" + GOOD_CAL)),
    Bad("unknown-phantom", run(), "cal.yaml: invalid field phantom:", files(cal="phantom: nowhere\n" + GOOD_CAL)),
    Bad("steps-term-on-motion-file", run("motion.json"), "cal.yaml: invalid field loss.steps_weight: the steps-per-episode term "
        "needs a robot log target", files(cal=GOOD_CAL + "loss: {steps_weight: 1.0}\n")),
    # --setup of the commands that take a (calibrated) set-up file: checked before anything is made
    Bad("setup-option-missing-file", ["navigate", "--setup", "absent.yaml", "-o", "nav"],
        "--setup: absent.yaml: file not found"),
    Bad("setup-option-bad-field", ["demo", "script", "--setup", "bad.yaml", "-o", "demos"],
        f"--setup: bad.yaml: line {DEPTH_LINE}: invalid field phantom.depth_mm: Input should be greater than 0", bad_setup),
    # a drive that does not fit the wire: refused with the set-up, not capped or half-simulated
    Bad("setup-roller-slip-tolerance-tiny", ["demo", "script", "--setup", "bad.yaml", "-o", "demos"],
        f"--setup: bad.yaml: line {ROLLERS_LINE}: invalid field drive.rollers: the grip's slip tolerance (2 mu_s normal_force_n / axial_stiffness_n_per_m = "
        "5e-05 mm", edited_setup("    normal_force_n: 5.0", "    normal_force_n: 0.0005")),
    Bad("setup-support-narrower-than-the-wire", ["navigate", "--setup", "bad.yaml", "-o", "nav"],
        f"--setup: bad.yaml: line {SUPPORT_LINE}: invalid field drive.support_diameter_mm: 0.5 mm must be wider than the wire (0.89 mm)",
        edited_setup("  support_diameter_mm: 2.5", "  support_diameter_mm: 0.5")),
    Bad("setup-support-absurdly-wide", ["navigate", "--setup", "bad.yaml", "-o", "nav"],
        f"--setup: bad.yaml: line {SUPPORT_LINE}: invalid field drive.support_diameter_mm: 15 mm must be wider than the wire (0.89 mm) and at most 10 wire "
        "diameters (8.9 mm)", edited_setup("  support_diameter_mm: 2.5", "  support_diameter_mm: 15.0")),
    Bad("setup-option-unknown-preset", ["eval", "model.pt", "--stage", "proximal", "--setup", "nope"],
        "--setup: unknown set-up preset 'nope'"),
    Bad("setup-option-record", ["demo", "record", "--setup", "absent.yaml", "--port", "0"],
        "--setup: absent.yaml: file not found"),
    # options and the output folder
    Bad("out-is-a-file", run(), "out: output path exists and is not a folder",
        lambda tmp: (files()(tmp), (tmp / "out").write_text("x"))),
    Bad("resume-without-study", run("log.csv", "--resume"), "study.db: --resume: no calibration study here", files()),
    Bad("workers-zero", run("log.csv", "--workers", "0"), "--workers must be at least 1", files()),
]


@pytest.mark.parametrize("case", CASES, ids=str)
def test_bad_calibrate_input(case, tmp_path, monkeypatch):
    check_bad_input(case, tmp_path, monkeypatch)


def test_bins_match_the_stats_module():
    """The table's rows count the bins stats motion defines (a change there must show up here)."""
    row = _motion()["displacement"][0]
    assert [k for k in row if k.startswith("n_")] == [f"n_{b}" for b in DISPLACEMENT_BINS]
    assert len(_motion()["commands_before_move"][0]) == 3 + len(WAIT_BINS)
