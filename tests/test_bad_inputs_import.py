"""Bad input to `gwtool phantom import`, one row per case: exit 2, one line naming the file and the problem,
no traceback, nothing written. Rows: (name, make(tmp_path) -> input path, extra CLI args, message)."""

from __future__ import annotations

import sys

import cv2
import numpy as np
import pytest

from gwtool.phantom.generate import VesselSpec, rasterise, sample_tree


def _good_png(tmp_path):
    tree = sample_tree([VesselSpec(name="m", points_mm=[(0, 10), (20, 20), (38, 36)], length_mm=40, diameter_mm=(3, 2.5)),
                        VesselSpec(name="b", parent="m", origin_mm=15, angle_deg=50, length_mm=15, diameter_mm=(2, 2))])
    path = tmp_path / "good.png"
    cv2.imwrite(str(path), (rasterise(tree, (160, 160), 0.25) * 200 + 30).astype(np.uint8))
    return path


def _dicom(tmp_path, frames=3, rows=96):
    from test_phantom_dicom import write_xa

    path = tmp_path / "run.dcm"
    write_xa(path, np.full((frames, rows, rows), 2000, np.uint16))
    return path


def _write(name: str, data: bytes):
    def make(tmp_path):
        (tmp_path / name).write_bytes(data)
        return tmp_path / name
    return make


def _open_sheet(tmp_path):
    import trimesh

    path = tmp_path / "sheet.stl"
    trimesh.Trimesh([[0, 0, 0], [10, 0, 0], [0, 10, 0], [10, 10, 0]], [[0, 1, 2], [1, 3, 2]]).export(path)
    return path


def _bubble(tmp_path):
    import trimesh

    path = tmp_path / "ball.stl"
    trimesh.creation.icosphere(subdivisions=1, radius=0.2).export(path)
    return path


CASES = [
    ("roi-format", _good_png, ["--roi", "1,2,3"], "--roi must be X,Y,W,H"),
    ("roi-outside", _good_png, ["--roi", "100,100,200,50"], "is not inside the 160x160 px image"),
    ("roi-tiny", _good_png, ["--roi", "0,0,8,8"], "too small"),
    ("frame-not-dicom", _good_png, ["--frame", "2"], "--frame applies to DICOM"),
    ("vessel-mm-format", _good_png, ["--vessel-mm", "3"], "--vessel-mm must be MIN,MAX"),
    ("vessel-mm-order", _good_png, ["--vessel-mm", "3,1"], "0 < MIN <= MAX"),
    ("method", _good_png, ["--method", "magic"], "method must be"),
    ("dicom-garbage", _write("junk.dcm", b"\0" * 200), [], "not a readable DICOM file"),
    ("dicom-no-pixels", lambda p: _strip_pixels(_dicom(p)), [], "no image"),
    ("dicom-frame-range", _dicom, ["--frame", "7"], "--frame 7 is out of range: the file has 3 frame(s)"),
    ("dicom-tiny", lambda p: _dicom(p, rows=32), [], "under the 64 px minimum"),
    ("dicom-uniform", _dicom, [], "uniform"),
    ("mesh-garbage", _write("junk.stl", b"solid x\nfacet normal oops\n"), [], "surface model"),
    ("mesh-missing", lambda p: p / "none.obj", [], "no such surface model file"),
    ("mesh-open-sheet", _open_sheet, [], "surface model"),
    ("mesh-speck", _bubble, [], "surface model"),
    ("mesh-entry-format", _bubble, ["--entry", "1,2"], "--entry must be X,Y,Z in mm"),
    ("mesh-with-roi", _bubble, ["--roi", "0,0,20,20"], "--roi and --frame apply to images"),
]


def _strip_pixels(path):
    import pydicom

    ds = pydicom.dcmread(path)
    del ds.PixelData
    ds.save_as(path)
    return path


@pytest.mark.parametrize("name,make,extra,msg", CASES, ids=[c[0] for c in CASES])
def test_bad_import_input(tmp_path, monkeypatch, capsys, name, make, extra, msg):
    from gwtool.cli.main import main

    src = make(tmp_path)
    out = tmp_path / "out"
    monkeypatch.setattr(sys, "argv", ["gwtool", "phantom", "import", str(src), "-o", str(out), *extra])
    with pytest.raises(SystemExit) as exc:
        main()
    err = capsys.readouterr().err
    assert exc.value.code == 2, (name, err)
    assert len(err.strip().splitlines()) == 1 and msg in err, (name, err)
    assert "Traceback" not in err
    if not extra or not extra[0].startswith("--") or name.startswith(("roi-outside", "roi-tiny", "dicom", "mesh-with")):
        assert src.name in err, (name, err)
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".out.")]
