"""Bad input from the hostile test of issue 10, as one table: phantom folders (paths out of the folder,
unbounded sizes, values the simulator cannot run), YAML bombs, demonstration files (declared sizes,
metadata types), run folders, and command options. Each row: exit 2, one error line naming the file
and the field or option, no traceback, nothing written (tests/badinput.py)."""

from __future__ import annotations

import io
import json
import shutil
import struct
import zipfile
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from badinput import Bad, check_bad_input
from gwtool.demo.format import DemoEpisode, save_episode
from gwtool.phantom.bundled import bundled_root
from gwtool.runs import EPISODE_COLUMNS

LAD = bundled_root() / "lad2d"

# "billion laughs": 9 levels of 9 aliases, a 1 kB file that expands to 9^9 strings
LAUGHS = 'a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]\n' + "".join(
    f"{b}: &{b} [{', '.join(['*' + a] * 9)}]\n" for a, b in zip("abcdefgh", "bcdefghi"))


# ---- setups -------------------------------------------------------------------------------------
def phantom(edit=None, mask=None, name="p"):
    """A copy of lad2d at ./p with phantom.yaml text edited (`edit(text, tmp) -> text`) and/or another mask."""
    def setup(tmp: Path) -> None:
        shutil.copytree(LAD, tmp / name)
        yml = tmp / name / "phantom.yaml"
        if edit is not None:
            yml.write_text(edit(yml.read_text(), tmp))
        if mask is not None:
            cv2.imwrite(str(tmp / name / "mask.png"), mask(cv2.imread(str(LAD / "mask.png"), cv2.IMREAD_GRAYSCALE)))
    return setup


def replace(old: str, new: str):
    def edit(text: str, tmp: Path) -> str:
        assert old in text, old
        return text.replace(old, new.replace("{tmp}", str(tmp)), 1)
    return edit


def move_prox(x: float, y: float):
    """prox-main moved to (x, y) (lad2d's first target)."""
    return replace("position_px: [118.77, 95.32]", f"position_px: [{x}, {y}]")


def _png_header_only(width: int, height: int) -> bytes:
    """A PNG that declares width x height pixels and holds one compressed row: tiny on disk."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    row = chunk(b"IDAT", zlib.compress(b"\0" * (width + 1)))
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + row + chunk(b"IEND", b"")


def _huge_mask_png(tmp: Path) -> None:
    phantom()(tmp)
    (tmp / "p" / "mask.png").write_bytes(_png_header_only(30_000, 30_000))


def _episode() -> DemoEpisode:
    t = 3
    return DemoEpisode(frames=np.full((t + 1, 84, 84), 7, np.uint8), actions=[0, 2, 1], rewards=[-0.1] * t,
                       tip_px=np.zeros((t + 1, 2)), key_times=[0.1, 0.2, 0.3], target="prox-main",
                       phantom="lad2d", phantom_hash="abc", seed=1)


def demos(meta_edit=None, huge=False):
    """./d/episode_00001.npz: a good episode, its meta edited (`meta_edit(dict) -> JSON value`), or one
    whose frames header declares 95 GB."""
    def setup(tmp: Path) -> None:
        path = tmp / "d" / "episode_00001.npz"
        save_episode(path, _episode())
        if meta_edit is not None:
            with np.load(path) as z:
                arrays = {k: z[k] for k in z.files}
            arrays["meta"] = np.array(json.dumps(meta_edit(json.loads(str(arrays["meta"])))))
            np.savez_compressed(path, **arrays)
        if huge:
            with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
                zf.writestr("frames.npy", _npy_header((13_500_000, 84, 84)) + bytes(1 << 16))
    return setup


def _npy_header(shape) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "|u1", "fortran_order": False, "shape": shape})
    return buf.getvalue()


def with_meta(**changes):
    return demos(meta_edit=lambda m: {**m, **changes})


def run_folder(config: str):
    """./run with a valid one-episode episodes.csv and the given config.yaml text."""
    def setup(tmp: Path) -> None:
        (tmp / "run").mkdir()
        row = {"episode": 1, "target": "t", "success": 1, "steps": 5, "operating_time_s": 0.5, "wall_time_s": 1,
               "total_reward": -0.1, "max_wall_force_n": 0.01, "terminal_reason": "goal"}
        (tmp / "run" / "episodes.csv").write_text(",".join(EPISODE_COLUMNS) + "\n"
                                                  + ",".join(str(row[c]) for c in EPISODE_COLUMNS) + "\n")
        (tmp / "run" / "config.yaml").write_text(config)
    return setup


def files(**contents):
    """Plain files (str text or bytes) and folders (None) at the given names."""
    def setup(tmp: Path) -> None:
        for name, data in contents.items():
            p = tmp / name.replace("__", ".")
            if data is None:
                p.mkdir(parents=True)
            elif isinstance(data, bytes):
                p.write_bytes(data)
            else:
                p.write_text(data)
    return setup


def photo(tmp: Path) -> None:
    shutil.copy(LAD / "image.png", tmp / "photo.png")


def both(*setups):
    def setup(tmp: Path) -> None:
        for s in setups:
            s(tmp)
    return setup


def _empty(m):
    return np.zeros_like(m)


def _full(m):
    return np.full_like(m, 255)


def _with_bar(m):
    """A second, vessel-like structure not connected to the tree (rows 440-446, columns 260-440)."""
    m = m.copy()
    m[440:447, 260:441] = 255
    return m


# ---- the table ----------------------------------------------------------------------------------
YML = "p/phantom.yaml"
TABLE = [
    # phantom.yaml: file names stay inside the folder
    Bad("mask-parent", ["phantom", "build", "p"], f"{YML}: line 9: invalid field mask: must be a file "
        "name inside the phantom folder", phantom(replace("mask: mask.png", "mask: ../victim.png"))),
    Bad("mask-absolute", ["phantom", "build", "p"], f"{YML}: line 9: invalid field mask",
        phantom(replace("mask: mask.png", "mask: {tmp}/victim.png"))),
    Bad("image-parent", ["phantom", "build", "p"], f"{YML}: line 8: invalid field image",
        phantom(replace("image: image.png", "image: ../../etc/passwd"))),
    Bad("mask-subfolder", ["phantom", "show", "p"], f"{YML}: line 9: invalid field mask",
        phantom(replace("mask: mask.png", "mask: sub/mask.png"))),
    # phantom.yaml: sizes and values
    Bad("subgoal-spacing-tiny", ["phantom", "build", "p"], f"{YML}: line 80: invalid field params.subgoal_spacing_px: "
        "Input should be greater than or equal to 1",
        phantom(replace("subgoal_spacing_px: 20.0", "subgoal_spacing_px: 1.0e-06"))),
    Bad("depth-inf", ["phantom", "build", "p"],
        f"{YML}: line 11: invalid field depth_mm: Input should be a finite number",
        phantom(replace("depth_mm: 3.0", "depth_mm: .inf"))),
    Bad("depth-inf-load", ["navigate", "--phantom", "p", "-o", "nav"], f"{YML}: line 11: invalid field depth_mm",
        phantom(replace("depth_mm: 3.0", "depth_mm: .inf"))),
    Bad("scale-inf", ["phantom", "build", "p"],
        f"{YML}: line 10: invalid field mm_per_px: Input should be a finite number",
        phantom(replace("mm_per_px: 0.25", "mm_per_px: .inf"))),
    Bad("scale-nan-load", ["navigate", "--phantom", "p", "-o", "nav"], f"{YML}: line 10: invalid field mm_per_px",
        phantom(replace("mm_per_px: 0.25", "mm_per_px: .nan"))),
    Bad("goal-radius-huge", ["phantom", "build", "p"], f"{YML}: line 81: invalid field params.goal_radius_px: "
        "Input should be less than or equal to 42", phantom(replace("goal_radius_px: 6.0", "goal_radius_px: 1.0e+6"))),
    Bad("catheter-length-huge", ["phantom", "build", "p"], f"{YML}: line 16: invalid field catheter.length_mm",
        phantom(replace("length_mm: 300.0", "length_mm: 1.0e+12"))),
    Bad("too-many-targets", ["phantom", "show", "p"], f"{YML}: line 95: invalid field targets: Dictionary should have "
        "at most 256 items", phantom(replace("targets:\n", "targets:\n" + "".join(
            f"  t{i}: {{position_px: [100, 100]}}\n" for i in range(300))))),
    Bad("zone-reversed", ["phantom", "build", "p"], f"{YML}: line 91: invalid field zones: zone proximal",
        phantom(replace("proximal: [0.0, 144.0]", "proximal: [144.0, 0.0]"))),
    Bad("mask-empty-build", ["phantom", "build", "p"], f"{YML}: mask: no lumen pixels", phantom(mask=_empty)),
    Bad("mask-empty-load", ["navigate", "--phantom", "p", "-o", "nav"], "p/mask.png: mask: no lumen pixels",
        phantom(mask=_empty)),
    Bad("mask-all-lumen-build", ["phantom", "build", "p"], f"{YML}: mask: every pixel is lumen", phantom(mask=_full)),
    Bad("mask-all-lumen-load", ["navigate", "--phantom", "p", "-o", "nav"], "p/mask.png: mask: every pixel is lumen",
        phantom(mask=_full)),
    Bad("mask-gigapixel", ["phantom", "show", "p"], "p/mask.png: mask is 30000x30000 px, over the 50 megapixel limit",
        _huge_mask_png),
    Bad("target-outside-lumen-build", ["phantom", "build", "p"], f"{YML}: targets.prox-main.position_px (5, 400) is "
        "outside the lumen", phantom(move_prox(5, 400))),
    Bad("target-off-image-build", ["phantom", "build", "p"], f"{YML}: targets.prox-main.position_px (900, 10) is off "
        "the 480x480 px image", phantom(move_prox(900, 10))),
    Bad("target-in-other-structure-build", ["phantom", "build", "p"], f"{YML}: targets.prox-main.position_px (350, "
        "443) is", phantom(move_prox(350, 443), mask=_with_bar)),
    Bad("target-outside-lumen-load", ["navigate", "--phantom", "p", "-o", "nav"], f"{YML}: targets.prox-main."
        "position_px (5, 400) is outside the lumen", phantom(move_prox(5, 400))),
    Bad("target-at-entry-load", ["navigate", "--phantom", "p", "-o", "nav"], f"{YML}: targets.prox-main.position_px: "
        "the entry is within params.goal_radius_px", phantom(move_prox(20, 64))),
    # YAML bombs and malformed YAML
    Bad("phantom-billion-laughs", ["phantom", "build", "p"], f"{YML}: line 1: YAML anchors and aliases",
        files(p=None, **{"p/phantom__yaml": LAUGHS})),
    Bad("phantom-deep", ["phantom", "show", "p"], f"{YML}: line 1: nested more than 32 levels deep",
        files(p=None, **{"p/phantom__yaml": "a: " + "[" * 5000 + "]" * 5000 + "\n"})),
    Bad("phantom-oversized", ["phantom", "show", "p"], f"{YML}: file is larger than 16 MiB",
        files(p=None, **{"p/phantom__yaml": "# " + "x" * (17 << 20) + "\n"})),
    Bad("config-billion-laughs-plot", ["stats", "plot", "run", "-o", "figs"], "run/config.yaml: line 1: YAML anchors "
        "and aliases", run_folder(LAUGHS + "model: x\n")),
    Bad("config-billion-laughs-motion", ["stats", "motion", "run"], "run/config.yaml: line 1: YAML anchors and aliases",
        run_folder(LAUGHS + "model: x\n")),
    Bad("config-billion-laughs-summary", ["stats", "summary", "run"],
        "run/config.yaml: line 1: YAML anchors and aliases",
        run_folder(LAUGHS)),
    Bad("config-unclosed", ["stats", "summary", "run"], "run/config.yaml: line 2: not valid YAML",
        run_folder("model: [x\n")),
    # demonstration files
    Bad("demo-95GB-list", ["demo", "list", "d"],
        "d/episode_00001.npz: array 'frames' declares shape (13500000, 84, 84) "
        "of uint8 (88.7 GiB)", demos(huge=True)),
    Bad("demo-95GB-replay", ["demo", "replay", "d/1", "-o", "r.gif"], "d/episode_00001.npz: array 'frames' declares",
        demos(huge=True)),
    Bad("demo-95GB-export", ["demo", "export", "d", "--minari", "x-v0", "--root", "mroot"],
        "d/episode_00001.npz: array 'frames' declares", demos(huge=True)),
    Bad("demo-meta-list", ["demo", "list", "d"], "d/episode_00001.npz: not a gwtool demonstration episode (meta is "
        "not a gwtool-demo JSON object)", demos(meta_edit=lambda m: [m])),
    Bad("demo-meta-int", ["demo", "replay", "d/1", "-o", "r.gif"], "d/episode_00001.npz: not a gwtool demonstration",
        demos(meta_edit=lambda m: 7)),
    Bad("demo-version-string", ["demo", "list", "d"], "d/episode_00001.npz: demonstration format version '1' is not "
        "supported", with_meta(format_version="1")),
    Bad("demo-version-bool", ["demo", "list", "d"], "d/episode_00001.npz: demonstration format version True",
        with_meta(format_version=True)),
    Bad("demo-target-int", ["demo", "export", "d", "--minari", "x-v0", "--root", "mroot"],
        "d/episode_00001.npz: invalid field target: Input should be a valid string", with_meta(target=5)),
    Bad("demo-success-string", ["demo", "list", "d"], "d/episode_00001.npz: invalid field success: Input should be "
        "a valid boolean", with_meta(success="yes")),
    Bad("demo-seed-string", ["demo", "replay", "d/1", "-o", "r.gif"], "d/episode_00001.npz: invalid field seed",
        with_meta(seed="3")),
    # options
    Bad("import-scale-tiny", ["phantom", "import", "photo.png", "-o", "ph", "--scale", "1e-9"], "photo.png: scale "
        "(mm_per_px) must be a finite number from 0.001 to 10 mm/px, not 1e-09", photo),
    Bad("import-scale-nan", ["phantom", "import", "photo.png", "-o", "ph", "--scale", "nan"], "photo.png: scale "
        "(mm_per_px) must be a finite number", photo),
    Bad("import-entry-nan", ["phantom", "import", "photo.png", "-o", "ph", "--entry", "nan,nan"],
        "--entry must be finite X,Y pixel coordinates, not 'nan,nan'", photo),
    Bad("replay-fps-nan", ["demo", "replay", "d/1", "-o", "r.gif", "--fps", "nan"], "fps must be a number in (0, 50]",
        demos()),
    Bad("replay-fps-zero", ["demo", "replay", "d/1", "-o", "r.gif", "--fps", "0"], "fps must be a number in (0, 50]",
        demos()),
    Bad("replay-scale-huge", ["demo", "replay", "d/1", "-o", "r.gif", "--scale", "100000"],
        "scale must be from 1 to 16",
        demos()),
    Bad("replay-out-folder", ["demo", "replay", "d/1", "-o", "d"], "d: output is a folder; give the GIF's file name",
        demos()),
    Bad("export-root-file", ["demo", "export", "d", "--minari", "x-v0", "--root", "mroot"],
        "mroot: Minari datasets root exists and is not a folder", both(demos(), files(mroot="a file"))),
    Bad("navigate-out-file", ["navigate", "--target", "prox-main", "-o", "taken"], "taken: output path exists and is "
        "not a folder", files(taken="a file")),
    Bad("script-out-file", ["demo", "script", "--targets", "prox-main", "--episodes", "1", "-o", "taken"],
        "taken: output path exists and is not a folder", files(taken="a file")),
    Bad("plot-window-0", ["stats", "plot", "run", "-o", "figs", "--window", "0"],
        "success-rate window must be >= 1 episode, got 0",
        run_folder("model: x\n")),
    Bad("summary-window-0", ["stats", "summary", "run", "--window", "0", "-o", "out"],
        "success-rate window must be >= 1 episode, got 0",
        run_folder("model: x\n")),
    Bad("plot-out-file", ["stats", "plot", "run", "-o", "taken"], "taken: output path exists and is not a folder",
        both(run_folder("model: x\n"), files(taken="x"))),
    Bad("motion-deadband-nan", ["stats", "motion", "run", "--deadband", "nan", "-o", "m"],
        "deadband must be >= 0 px and finite, got nan", run_folder("model: x\n")),
    Bad("motion-deadband-negative", ["stats", "motion", "run", "--deadband", "-1"],
        "deadband must be >= 0 px and finite, got -1",
        run_folder("model: x\n")),
]


@pytest.mark.parametrize("case", TABLE, ids=str)
def test_bad_input(case, tmp_path, monkeypatch):
    check_bad_input(case, tmp_path, monkeypatch)


def test_table_ids_are_unique():
    ids = [c.id for c in TABLE]
    assert len(ids) == len(set(ids))
