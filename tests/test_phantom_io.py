"""phantom.yaml round trip and rebuild after edits, the bundled lad2d against the paper's layout, and
every bad-input case of `gwtool phantom import|build|show` (exit 2, one line naming the file, the
output folder untouched)."""

from __future__ import annotations

import sys

import cv2
import numpy as np
import pytest
import yaml

from gwtool.phantom import Phantom, import_image, list_bundled
from gwtool.phantom.generate import rasterise, sample_tree, tree_truth
from gwtool.phantom.lad2d import Lad2dParams, lad2d_specs
from gwtool.phantom.render import coverage_from_supersampled, render_photo
from gwtool.phantom.topology import compare_topology


@pytest.fixture(scope="module")
def lad():
    return Phantom.load("lad2d")


def test_bundled_lad2d_matches_the_paper_layout(lad):
    assert "lad2d" in list_bundled()
    assert lad.mm_per_px == 0.25 and lad.depth_mm == 3.0 and lad.catheter_inner_diameter_mm == 1.8
    assert set(lad.targets) == {"prox-main", "prox-side", "med-main", "med-side", "dist-main"}
    assert lad.stages == {"proximal": ["prox-main", "prox-side"], "medial": ["med-main", "med-side"],
                          "distal": ["dist-main", "med-side", "prox-side"]}
    mm = {n: t.path_length_px * lad.mm_per_px for n, t in lad.targets.items()}
    assert 22 < mm["prox-main"] < 30 and 22 < mm["prox-side"] < 30
    assert 2.6 < mm["med-main"] / mm["prox-main"] < 3.4 and 2.6 < mm["med-side"] / mm["prox-side"] < 3.4
    assert 105 < mm["dist-main"] < 116
    assert all(lad.targets[n].zone == z for n, z in (("prox-main", "proximal"), ("med-side", "medial"),
                                                      ("dist-main", "distal")))
    # entry at the ostium near the top-left border; catheter straight back >= 300 mm, ending at the entry
    assert lad.entry_px[0] < 25 and lad.entry_px[1] < 100
    cp = lad.catheter_path_px
    assert np.allclose(cp[-1], lad.entry_px)
    assert np.linalg.norm(cp[0] - cp[-1]) * lad.mm_per_px >= 300 - 0.01  # stored to 0.01 px
    # lesions: stenosis between prox-main and prox-side, narrowed med-side ostium, distal obstruction
    p = Lad2dParams()
    main = lad.vessels[0]
    def min_radius_near(vessel, lo_mm, hi_mm):
        rs = []
        for u, v in vessel.edges:
            d = lad.graph.edges[u, v]
            s = lad.graph.nodes[u]["dist_px"] + np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(d["polyline"], axis=0), axis=1))])
            sel = (s >= lo_mm / 0.25) & (s <= hi_mm / 0.25)
            rs += list(d["radii"][sel])
        return min(rs)
    assert min_radius_near(main, 12, 18) == pytest.approx(p.stenosis_diameter_mm / 2 / 0.25, abs=1.0)
    assert min_radius_near(main, 96, 104) == pytest.approx(p.distal_obstruction_mm / 2 / 0.25, abs=1.0)
    assert min_radius_near(main, 30, 90) > 4.0  # no other narrowing on the main vessel
    d2 = lad.vessels[lad.targets["med-side"].vessel]
    assert min_radius_near(d2, 60, 66) == pytest.approx(p.med_side_ostium_mm / 2 / 0.25, abs=1.0)
    # the septal branch opposite prox-side carries a terminal signal for prox-main
    assert len(lad.targets["prox-main"].terminals_px) == 2


def test_committed_lad2d_image_is_reproducible_and_reimports(lad, tmp_path):
    p = Lad2dParams()
    specs = lad2d_specs(p)
    tree = sample_tree(specs)
    photo = render_photo(coverage_from_supersampled(rasterise(tree, p.size_px, p.mm_per_px, 4), 4), seed=0)
    committed = cv2.imread(str(lad.folder / "image.png"))[..., ::-1]
    assert np.array_equal(photo, committed)
    ph = import_image(lad.folder / "image.png", write=False, mm_per_px=p.mm_per_px)
    rep = compare_topology(ph, tree_truth(specs, tree, p.mm_per_px))
    assert rep.ok, rep.text()
    assert np.array_equal(ph.mask, lad.mask)


def test_yaml_round_trip_is_exact(lad, tmp_path):
    out = lad.save(tmp_path / "copy")
    again = Phantom.load(out)
    assert again.hash == Phantom.load(out).hash
    text1 = (out / "phantom.yaml").read_bytes()
    again.save(tmp_path / "copy2")
    assert (tmp_path / "copy2" / "phantom.yaml").read_bytes() == text1
    assert set(again.targets) == set(lad.targets) and again.stages == lad.stages
    for n, t in lad.targets.items():
        u = again.targets[n]
        assert np.allclose(u.position_px, t.position_px, atol=0.01)
        assert np.allclose(u.subgoals_px, t.subgoals_px, atol=0.01)
        assert np.allclose(u.terminals_px, t.terminals_px, atol=0.01)
        assert u.zone == t.zone and u.path_length_px == pytest.approx(t.path_length_px, abs=0.01)
    assert again.graph.number_of_edges() == lad.graph.number_of_edges()
    assert np.array_equal(again.mask, lad.mask)
    q = np.array([[60.0, 80.0], [200.0, 210.0]])
    assert np.allclose(again.distance_to_goal_px(q, "med-main"), lad.distance_to_goal_px(q, "med-main"), atol=0.05)
    data = yaml.safe_load(text1)
    assert data["format"] == "gwtool-phantom" and data["version"] == 1


def test_edit_then_build_recomputes(lad, tmp_path):
    out = lad.save(tmp_path / "edit")
    data = yaml.safe_load((out / "phantom.yaml").read_text())
    data["targets"]["first"] = data["targets"].pop("prox-main")
    data["targets"]["first"]["position_px"] = [float(v) for v in lad.targets["prox-main"].path_px[-60]]
    data["params"]["subgoal_spacing_px"] = 10.0
    data["stages"] = {"proximal": ["first", "prox-side"]}
    (out / "phantom.yaml").write_text(yaml.safe_dump(data))
    ph = Phantom.build(out)
    assert "first" in ph.targets and "prox-main" not in ph.targets
    assert ph.targets["first"].path_length_px == pytest.approx(lad.targets["prox-main"].path_length_px - 60, abs=3)
    assert len(ph.targets["med-main"].subgoals_px) > 1.7 * len(lad.targets["med-main"].subgoals_px)
    assert ph.stages == {"proximal": ["first", "prox-side"]}
    # move the entry to the far end of the first diagonal: the tree is re-oriented from there
    d1_end = lad.graph.nodes[lad.vessels[1].edges[-1][1]]["xy"]
    data = yaml.safe_load((out / "phantom.yaml").read_text())
    data["entry_px"] = [float(d1_end[0]) - 2.0, float(d1_end[1])]
    del data["zones"]
    (out / "phantom.yaml").write_text(yaml.safe_dump(data))
    moved = Phantom.build(out)
    assert np.linalg.norm(moved.entry_px - d1_end) < 1.0
    assert np.allclose(moved.catheter_path_px[-1], moved.entry_px)
    d1 = lad.vessels[1]
    into_d1 = lad.targets["prox-side"].path_length_px - lad.graph.nodes[d1.origin]["dist_px"]
    assert moved.targets["prox-side"].path_length_px == pytest.approx(d1.length_px - into_d1, abs=5.0)


# ----- bad input -----------------------------------------------------------------------------

def _cli(monkeypatch, capsys, *args) -> tuple[int, str]:
    from gwtool.cli.main import main

    monkeypatch.setattr(sys, "argv", ["gwtool", *args])
    with pytest.raises(SystemExit) as exc:
        main()
    return exc.value.code, capsys.readouterr().err


def _good_image(tmp_path):
    p = Lad2dParams(size_px=(160, 160))
    from gwtool.phantom.generate import VesselSpec

    tree = sample_tree([VesselSpec(name="m", points_mm=[(0, 10), (20, 20), (38, 36)], length_mm=40, diameter_mm=(3, 2.5)),
                        VesselSpec(name="b", parent="m", origin_mm=15, angle_deg=50, length_mm=15, diameter_mm=(2, 2))])
    img = rasterise(tree, p.size_px, p.mm_per_px) * 200 + 30
    return img.astype(np.uint8)


def _bad_images(tmp_path):
    cases = {}
    (tmp_path / "corrupt.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"garbage" * 50)
    cases["corrupt"] = (tmp_path / "corrupt.png", [], "cannot decode")
    (tmp_path / "notes.gif").write_bytes(b"GIF89a")
    cases["suffix"] = (tmp_path / "notes.gif", [], "unsupported image type")
    cases["missing"] = (tmp_path / "nothere.png", [], "no such image file")
    cv2.imwrite(str(tmp_path / "uniform.png"), np.full((200, 200), 128, np.uint8))
    cases["uniform"] = (tmp_path / "uniform.png", [], "uniform")
    cv2.imwrite(str(tmp_path / "black.tif"), np.zeros((200, 200), np.uint16))
    cases["empty"] = (tmp_path / "black.tif", [], "uniform")
    speck = np.full((200, 200), 220, np.uint8)
    speck[100:104, 100:104] = 40
    cv2.imwrite(str(tmp_path / "speck.png"), speck)
    cases["no-vessel"] = (tmp_path / "speck.png", [], "no vessel found")
    blob = np.full((200, 200), 230, np.uint8)
    cv2.circle(blob, (100, 100), 40, 30, -1)
    cv2.imwrite(str(tmp_path / "blob.png"), blob)
    cases["blob"] = (tmp_path / "blob.png", [], "no vessel found")
    good = _good_image(tmp_path)
    cv2.imwrite(str(tmp_path / "good.png"), good)
    cases["entry-outside-lumen"] = (tmp_path / "good.png", ["--entry", "150,150"], "outside the lumen")
    cases["entry-outside-image"] = (tmp_path / "good.png", ["--entry", "900,10"], "outside the image")
    cases["entry-format"] = (tmp_path / "good.png", ["--entry", "12;40"], "--entry must be X,Y")
    cases["scale"] = (tmp_path / "good.png", ["--scale", "-1"], "scale (mm_per_px) must be")
    cases["polarity"] = (tmp_path / "good.png", ["--polarity", "sideways"], "polarity must be")
    cv2.imwrite(str(tmp_path / "tiny.png"), good[:40, :40])
    cases["tiny"] = (tmp_path / "tiny.png", [], "under the 64 px")
    cv2.imwrite(str(tmp_path / "huge.png"), np.zeros((7100, 7100), np.uint8))
    cases["huge"] = (tmp_path / "huge.png", [], "megapixel limit")
    return cases


def test_output_path_that_is_a_file(tmp_path, monkeypatch, capsys):
    cv2.imwrite(str(tmp_path / "good.png"), _good_image(tmp_path))
    (tmp_path / "taken").write_text("x")
    code, err = _cli(monkeypatch, capsys, "phantom", "import", str(tmp_path / "good.png"), "-o", str(tmp_path / "taken"))
    assert code == 2 and "not a folder" in err and "taken" in err
    assert (tmp_path / "taken").read_text() == "x"


def test_bad_images_exit_2_one_line_and_leave_output_untouched(tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("user file")
    fresh = tmp_path / "fresh"
    for name, (img, extra, msg) in _bad_images(tmp_path).items():
        for target in (out, fresh):
            code, err = _cli(monkeypatch, capsys, "phantom", "import", str(img), "-o", str(target), *extra)
            assert code == 2, (name, err)
            assert len(err.strip().splitlines()) == 1 and msg in err, (name, err)
            if name not in ("entry-format",):
                assert img.name in err, (name, err)
            assert "Traceback" not in err
        assert sorted(p.name for p in out.iterdir()) == ["keep.txt"], name
        assert (out / "keep.txt").read_text() == "user file"
        assert not fresh.exists(), name
        assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out.") or p.name.startswith(".fresh.")]


def test_disconnected_trees_keep_the_entry_tree_and_warn(tmp_path, monkeypatch, capsys):
    img = _good_image(tmp_path)
    img[146:151, 10:70] = 230  # a second, vessel-like structure away from the tree
    path = tmp_path / "two.png"
    cv2.imwrite(str(path), img)
    code, _ = _cli(monkeypatch, capsys, "phantom", "import", str(path), "-o", str(tmp_path / "two"), "--scale", "0.25")
    assert code == 0
    ph = Phantom.load(tmp_path / "two")
    assert any("disconnected" in w for w in import_image(path, write=False, mm_per_px=0.25).warnings)
    assert not ph.mask[148, 40] and ph.mask.sum() > 500 and ph.entry_px[0] < 12
    assert (tmp_path / "two" / "preview.png").stat().st_size > 1000 and (tmp_path / "two" / "image.png").is_file()


def _bad_yaml_cases(folder):
    base = (folder / "phantom.yaml").read_text()
    data = yaml.safe_load(base)
    cases = {"not-yaml": ("name: [unclosed\n", "not valid YAML"),
             "not-mapping": ("- 1\n- 2\n", "must be a mapping")}
    d = dict(data, mm_per_px="wide")
    cases["bad-type"] = (yaml.safe_dump(d), "invalid field mm_per_px")
    d = dict(data, colour="red")
    cases["unknown-key"] = (yaml.safe_dump(d), "invalid field colour")
    d = dict(data, stages={"proximal": ["nowhere"]})
    cases["unknown-target"] = (yaml.safe_dump(d), "unknown target(s) nowhere")
    d = dict(data, params=dict(data["params"], zone_fractions=[0.8, 0.2]))
    cases["zone-order"] = (yaml.safe_dump(d), "zone_fractions")
    d = dict(data, mask="gone.png")
    cases["missing-mask"] = (yaml.safe_dump(d), "mask file missing")
    return cases


def test_bad_phantom_yaml_for_build_and_show(lad, tmp_path, monkeypatch, capsys):
    folder = lad.save(tmp_path / "p")
    for name, (text, msg) in _bad_yaml_cases(folder).items():
        (folder / "phantom.yaml").write_text(text)
        for cmd in ("build", "show"):
            code, err = _cli(monkeypatch, capsys, "phantom", cmd, str(folder))
            assert code == 2 and len(err.strip().splitlines()) == 1 and msg in err, (name, cmd, err)
    code, err = _cli(monkeypatch, capsys, "phantom", "show", str(tmp_path / "nope"))
    assert code == 2 and "no such phantom" in err


def test_cli_list_show_and_build_from_a_minimal_yaml(lad, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["gwtool", "phantom", "list"])
    from gwtool.cli.main import main

    with pytest.raises(SystemExit) as exc:
        main()
    listing = capsys.readouterr().out
    assert exc.value.code == 0 and "lad2d\t2D\t5 targets" in listing and "rca3d\t3D\t6 targets" in listing
    # a hand-written phantom: a mask and four lines of YAML; build derives the rest
    folder = tmp_path / "mine"
    folder.mkdir()
    cv2.imwrite(str(folder / "mask.png"), lad.mask.astype(np.uint8) * 255)
    (folder / "phantom.yaml").write_text("name: mine\nmm_per_px: 0.25\nentry_px: [20, 64]\n"
                                         "targets:\n  goal: {position_px: [330, 350]}\n")
    code, err = _cli(monkeypatch, capsys, "phantom", "show", str(folder))
    assert code == 2 and "run `gwtool phantom build`" in err
    monkeypatch.setattr(sys, "argv", ["gwtool", "phantom", "build", str(folder)])
    with pytest.raises(SystemExit) as exc:
        main()
    shown = capsys.readouterr().out
    assert exc.value.code == 0 and "goal" in shown and (folder / "preview.png").is_file()
    ph = Phantom.load(folder)
    assert ph.targets["goal"].zone == "distal" and ph.stages["distal"] == ["goal"]
    assert ph.targets["goal"].path_length_px == pytest.approx(lad.targets["dist-main"].path_length_px, abs=25)
