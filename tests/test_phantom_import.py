"""Import accuracy on synthetic images of known geometry (Y bifurcations, a tree), rendered as a clean
mask, a colour camera photo (JPEG), a grey unevenly lit photo, an inverted 16-bit TIFF and an
angiogram-like image: topology exact, path lengths within 3 %, radii within 1 px, angles within 4 deg."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from gwtool.phantom import import_image
from gwtool.phantom.generate import Narrowing, VesselSpec, rasterise, sample_tree, tree_truth
from gwtool.phantom.render import coverage_from_supersampled, render_variant
from gwtool.phantom.topology import compare_topology

KINDS = [("mask", ".png"), ("photo", ".jpg"), ("grey", ".bmp"), ("inverted", ".tif"), ("angiogram", ".png")]


def _write(tmp_path, specs, shape, kind, ext, seed=0):
    tree = sample_tree(specs, step_mm=0.05)
    cov = coverage_from_supersampled(rasterise(tree, shape, 1.0, 4), 4)
    img = render_variant(cov, kind, seed)
    path = tmp_path / f"{kind}{ext}"
    assert cv2.imwrite(str(path), img[..., ::-1] if img.ndim == 3 else img)
    return path, tree, tree_truth(specs, tree, 1.0)


def y_specs(angle_deg: float) -> list[VesselSpec]:
    """A straight main vessel entering at the left border, a straight side branch at `angle_deg`."""
    return [
        VesselSpec(name="main", points_mm=[(0.0, 110.0), (150.0, 160.0), (300.0, 210.0)], length_mm=280.0,
                   diameter_mm=(14.0, 12.0)),
        VesselSpec(name="side", parent="main", origin_mm=120.0, angle_deg=angle_deg, length_mm=150.0,
                   diameter_mm=(10.0, 8.0)),
    ]


def _chord_direction(poly: np.ndarray, a: float, b: float) -> np.ndarray:
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])
    sel = poly[(s >= a) & (s <= b)]
    d = sel[-1] - sel[0]
    return d / np.linalg.norm(d)


@pytest.mark.parametrize("kind,ext", KINDS)
@pytest.mark.parametrize("angle", [35.0, -65.0])
def test_y_bifurcation_geometry(tmp_path, kind, ext, angle):
    path, tree, truth = _write(tmp_path, y_specs(angle), (320, 320), kind, ext, seed=int(abs(angle)))
    ph = import_image(path, write=False, mm_per_px=1.0)
    rep = compare_topology(ph, truth)
    assert rep.ok, rep.text()
    assert len(ph.vessels) == 2
    t = ph.graph
    (bif,) = [n for n in t if t.out_degree(n) == 2]
    ends = {v.id: v.edges[-1][1] for v in ph.vessels}
    # path lengths from the entry to each vessel end (the quantity targets and rewards use)
    assert t.nodes[ends[0]]["dist_px"] == pytest.approx(280.0, rel=0.03)
    assert t.nodes[ends[1]]["dist_px"] == pytest.approx(120.0 + 150.0, rel=0.03)
    # the bifurcation angle between the daughters, measured away from the junction
    r = t.nodes[bif]["radius"]
    kids = {t.edges[bif, c]["vessel"]: t.edges[bif, c]["polyline"] for c in t.successors(bif)}
    d_main, d_side = (_chord_direction(kids[k], 3 * r, 10 * r) for k in (0, 1))
    measured = np.degrees(np.arccos(np.clip(d_main @ d_side, -1, 1)))
    assert measured == pytest.approx(abs(angle), abs=4.0)
    # radii along every edge, away from junctions and ends, against the drawn diameter / 2
    for u, v, d in t.edges(data=True):
        s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(d["polyline"], axis=0), axis=1))])
        margin = 2.5 * max(t.nodes[u]["radius"], t.nodes[v]["radius"], float(np.median(d["radii"]))) + 3
        keep = (s > margin) & (s < s[-1] - margin)
        truth_v = tree["main" if d["vessel"] == 0 else "side"]
        idx = np.argmin(np.linalg.norm(d["polyline"][keep][:, None] - truth_v.points_mm[None, ::20], axis=2), axis=1)
        err = d["radii"][keep] - truth_v.diameter_mm[::20][idx] / 2
        assert keep.sum() > 50
        assert np.abs(err).max() <= 1.0, (kind, u, v, np.abs(err).max())


def tree_specs() -> list[VesselSpec]:
    """A curved main vessel with three side branches, one of which branches again: 4 bifurcations, 5 ends."""
    return [
        VesselSpec(name="main", points_mm=[(0.0, 60.0), (120.0, 90.0), (230.0, 170.0), (300.0, 300.0)],
                   length_mm=360.0, diameter_mm=(14.0, 9.0),
                   narrowings=[Narrowing(s_mm=200.0, diameter_mm=6.0, length_mm=20.0)]),
        VesselSpec(name="a", parent="main", origin_mm=70.0, angle_deg=-50.0, bend_deg=25.0, length_mm=120.0,
                   diameter_mm=(9.0, 7.0)),
        VesselSpec(name="b", parent="main", origin_mm=140.0, angle_deg=55.0, bend_deg=-20.0, length_mm=130.0,
                   diameter_mm=(9.0, 6.0)),
        VesselSpec(name="c", parent="main", origin_mm=260.0, angle_deg=-45.0, length_mm=70.0, diameter_mm=(7.0, 6.0)),
        VesselSpec(name="b1", parent="b", origin_mm=60.0, angle_deg=-45.0, length_mm=60.0, diameter_mm=(7.0, 6.0)),
    ]


@pytest.mark.parametrize("kind,ext", KINDS)
def test_tree_branch_count_and_main_vessel(tmp_path, kind, ext):
    path, tree, truth = _write(tmp_path, tree_specs(), (360, 360), kind, ext, seed=3)
    ph = import_image(path, write=False, mm_per_px=1.0)
    rep = compare_topology(ph, truth)
    assert rep.ok, rep.text()
    assert rep.bifurcations == (4, 4) and rep.ends == (5, 5)
    assert len(ph.vessels) == 5
    main_end = ph.graph.nodes[ph.vessels[0].edges[-1][1]]["xy"]
    assert np.linalg.norm(main_end - tree["main"].points_mm[-1]) < 4.0
    assert ph.vessels[0].length_px == pytest.approx(360.0, rel=0.03)
    # path length from the entry to every vessel end, against the parametric tree
    spec = {v.name: v for v in tree_specs()}

    def truth_path(name: str) -> float:
        v = spec[name]
        return v.length_mm + (0.0 if v.parent is None else truth_path(v.parent) - spec[v.parent].length_mm + v.origin_mm)

    for name, v in tree.items():
        end = min((n for n in ph.graph if ph.graph.out_degree(n) == 0),
                  key=lambda n: np.linalg.norm(ph.graph.nodes[n]["xy"] - v.points_mm[-1]))
        assert ph.graph.nodes[end]["dist_px"] == pytest.approx(truth_path(name), rel=0.03), name
    # the sub-branch hangs off side vessel b, not off the main vessel
    parents = sorted(v.parent for v in ph.vessels[1:])
    assert parents.count(0) == 3 and len([p for p in parents if p not in (0, None)]) == 1


def test_entry_found_on_border_and_given_entry(tmp_path):
    path, tree, truth = _write(tmp_path, tree_specs(), (360, 360), "photo", ".png")
    auto = import_image(path, write=False, mm_per_px=1.0)
    # the vessel is cut by the border: the skeleton end retracts by up to one radius (7 px)
    assert np.linalg.norm(auto.entry_px - truth.entry_px) < 7.0
    assert auto.entry_px[0] < 8.0
    # an entry given at the distal end of branch a turns the tree around
    a_end = tree["a"].points_mm[-1] - 8.0 * (tree["a"].points_mm[-1] - tree["a"].points_mm[-20]) / np.linalg.norm(
        tree["a"].points_mm[-1] - tree["a"].points_mm[-20])
    given = import_image(path, write=False, mm_per_px=1.0, entry_px=tuple(a_end))
    assert np.linalg.norm(given.entry_px - tree["a"].points_mm[-1]) < 10.0
    assert given.catheter_path_px[-1] == pytest.approx(given.entry_px)



def test_photo_with_reflections_and_clutter(tmp_path):
    """Specular highlights inside the channels (holes in the dark lumen) and printed clutter on the plate."""
    tree = sample_tree(tree_specs(), step_mm=0.05)
    cov = coverage_from_supersampled(rasterise(tree, (360, 360), 1.0, 4), 4)
    img = np.ascontiguousarray(render_variant(cov, "photo", seed=5))
    rng = np.random.default_rng(5)
    main = tree["main"].points_mm
    for i in rng.choice(np.arange(200, len(main) - 200, 50), 8, replace=False):  # glints on the main vessel
        c = tuple(int(v) for v in main[i])
        cv2.ellipse(img, c, (3, 1), float(rng.uniform(0, 180)), 0, 360, (250, 250, 245), -1)
    cv2.putText(img, "PCI TRAINER 2D", (150, 340), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (60, 60, 70), 1)
    cv2.rectangle(img, (300, 10), (350, 40), (90, 90, 200), 2)  # a sticker outline
    path = tmp_path / "glints.png"
    cv2.imwrite(str(path), img[..., ::-1])
    ph = import_image(path, write=False, mm_per_px=1.0)
    rep = compare_topology(ph, tree_truth(tree_specs(), tree, 1.0))
    assert rep.ok, rep.text()
    assert any("disconnected" in w for w in ph.warnings)


def test_loop_is_reported_and_cut(tmp_path):
    """A collateral joining two branches makes a cycle: imported as a spanning tree from the entry, with a warning."""
    specs = y_specs(60.0)
    tree = sample_tree(specs, step_mm=0.05)
    mask = rasterise(tree, (320, 320), 1.0)
    a, b = tree["main"].points_mm[int(230 / 0.05)], tree["side"].points_mm[int(130 / 0.05)]
    cv2.line(mask, tuple(int(v) for v in a), tuple(int(v) for v in b), 1, 7)
    path = tmp_path / "loop.png"
    cv2.imwrite(str(path), mask * 255)
    ph = import_image(path, write=False, mm_per_px=1.0)
    assert any("loop" in w for w in ph.warnings)
    assert ph.graph.number_of_edges() == ph.graph.number_of_nodes() - 1


def test_entry_in_mid_vessel_splits_it(tmp_path):
    path, tree, truth = _write(tmp_path, y_specs(50.0), (320, 320), "mask", ".png")
    mid = tree["main"].points_mm[int(60 / 0.05)]  # 60 px downstream of the border end
    ph = import_image(path, write=False, mm_per_px=1.0, entry_px=tuple(mid + [0.5, -0.5]))
    assert np.linalg.norm(ph.entry_px - mid) < 2.0
    assert any("mid-vessel" in w for w in ph.notes)
    # the long way downstream is the main vessel; the 60 px stub back to the border is a side vessel
    assert ph.vessels[0].length_px == pytest.approx(220.0, rel=0.03)
    assert sorted(round(v.length_px / 10) for v in ph.vessels[1:]) == [6, 15]
    # the catheter is laid back along the stub's direction, i.e. against the main vessel's direction
    d = ph.entry_direction
    main_dir = tree["main"].points_mm[-1] - tree["main"].points_mm[0]
    assert d @ main_dir / np.linalg.norm(main_dir) > 0.99


def test_large_photo_uses_a_working_copy_for_illumination(tmp_path):
    """A 1440 px photo (illumination estimated at half size): same topology, lengths scale with the pixels."""
    specs = tree_specs()
    tree = sample_tree(specs, step_mm=0.05)
    cov = coverage_from_supersampled(rasterise(tree, (1440, 1440), 0.25, 2), 2)
    path = tmp_path / "large.jpg"
    assert cv2.imwrite(str(path), render_variant(cov, "photo", seed=9)[..., ::-1])
    ph = import_image(path, write=False, mm_per_px=0.25)
    rep = compare_topology(ph, tree_truth(specs, tree, 0.25))
    assert rep.ok, rep.text()
    assert ph.vessels[0].length_px * 0.25 == pytest.approx(360.0, rel=0.03)


def test_sixteen_bit_colour_and_float_images(tmp_path):
    """A 16-bit RGB PNG and a float TIFF with a NaN patch import like the 8-bit photo."""
    specs = y_specs(40.0)
    tree = sample_tree(specs, step_mm=0.05)
    cov = coverage_from_supersampled(rasterise(tree, (320, 320), 1.0, 4), 4)
    rgb = render_variant(cov, "photo", seed=2).astype(np.uint16) * 257
    cv2.imwrite(str(tmp_path / "c16.png"), rgb[..., ::-1])
    grey = render_variant(cov, "grey", seed=2).astype(np.float32) / 255 * 7.5
    grey[300:310, 300:310] = np.nan
    cv2.imwrite(str(tmp_path / "f32.tif"), grey)
    for name in ("c16.png", "f32.tif"):
        ph = import_image(tmp_path / name, write=False, mm_per_px=1.0)
        rep = compare_topology(ph, tree_truth(specs, tree, 1.0))
        assert rep.ok, (name, rep.text())


def test_large_dark_clutter_is_not_taken_for_the_tree(tmp_path):
    """A dark object with more area than the vessel tree (a shadow): broader than any vessel, so the
    illumination correction makes it background; a compact lumen-like blob loses to the elongated tree."""
    from gwtool.phantom.segment import SegmentParams, keep_entry_tree

    specs = y_specs(45.0)
    tree = sample_tree(specs, step_mm=0.05)
    cov = coverage_from_supersampled(rasterise(tree, (320, 320), 1.0, 4), 4)
    img = np.ascontiguousarray(render_variant(cov, "photo", seed=4))
    cv2.circle(img, (245, 60), 42, (70, 40, 40), -1)  # ~5500 px, more than the tree's ~5000 px
    path = tmp_path / "shadow.png"
    cv2.imwrite(str(path), img[..., ::-1])
    ph = import_image(path, write=False, mm_per_px=1.0)
    assert compare_topology(ph, tree_truth(specs, tree, 1.0)).ok
    assert not ph.mask[60, 245]
    # component choice without an entry: a 100x60 px blob (6000 px) against the tree (~5000 px)
    mask = cov >= 0.5
    mask[10:70, 200:300] = True
    assert mask[10:70, 200:300].sum() > (cov >= 0.5).sum()
    seg = keep_entry_tree(mask, None, SegmentParams(), path)
    assert not seg.mask[40, 250] and seg.mask.sum() == (cov >= 0.5).sum()
    assert "disconnected" in seg.warnings[0]
