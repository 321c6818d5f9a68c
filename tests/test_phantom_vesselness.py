"""Vesselness segmentation: a real fundus photograph (tests/data/retina.jpg, CC0), circular-field and
crossing cases of known geometry, the region of interest, and the vesselness method on rendered photos."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from gwtool.phantom import import_image
from gwtool.phantom.fov import field_of_view
from gwtool.phantom.generate import VesselSpec, rasterise, sample_tree, tree_truth
from gwtool.phantom.image_io import read_image
from gwtool.phantom.render import coverage_from_supersampled, render_variant
from gwtool.phantom.topology import compare_topology

DATA = Path(__file__).parent / "data"
RETINA_ENTRY = (97.0, 348.0)  # on the inferior arcade where it leaves the optic disc


@pytest.fixture(scope="module")
def retina():
    return import_image(DATA / "retina.jpg", write=False, entry_px=RETINA_ENTRY)


def test_real_fundus_photograph_gives_a_vessel_tree_inside_the_field(retina):
    ph = retina
    assert "vesselness" in ph.doc.description and "dark vessels" in ph.doc.description
    assert "green channel" in ph.doc.description  # the red channel of a fundus photo is nearly saturated
    assert any("field of view" in n for n in ph.notes)
    # the inferior arcade and its branches: a tree from the entry with many branches
    assert len(ph.vessels) >= 10
    assert sum(1 for n in ph.graph if ph.graph.out_degree(n) >= 2) >= 8
    assert np.linalg.norm(ph.entry_px - RETINA_ENTRY) < 8.0
    assert ph.vessels[0].length_px > 300.0
    # radii: retinal vessels at this size are 1-6 px in radius (the widest veins near the disc ~6 px)
    radii = np.concatenate([d["radii"] for _, _, d in ph.graph.edges(data=True)])
    assert 1.0 < np.median(radii) < 3.5 and radii.max() < 8.0
    # nothing outside the circular field of view (its rim excluded), and the field is the circle
    grey = read_image(DATA / "retina.jpg").mean(axis=2)
    fov = field_of_view(grey)
    assert fov is not None and 0.7 < fov.mean() < 0.8
    assert not (ph.mask & ~fov).any()
    assert 0.005 < ph.mask.mean() < 0.08
    assert any("disconnected" in w for w in ph.warnings)  # the other arcades, cut off by the blown-out disc
    assert ph.graph.number_of_edges() == ph.graph.number_of_nodes() - 1


def _specs() -> list[VesselSpec]:
    return [VesselSpec(name="main", points_mm=[(40.0, 70.0), (160.0, 120.0), (300.0, 250.0)], length_mm=260.0,
                       diameter_mm=(10.0, 7.0)),
            VesselSpec(name="a", parent="main", origin_mm=90.0, angle_deg=-50.0, bend_deg=20.0, length_mm=110.0,
                       diameter_mm=(7.0, 5.0)),
            VesselSpec(name="b", parent="main", origin_mm=170.0, angle_deg=50.0, length_mm=80.0,
                       diameter_mm=(6.0, 5.0))]


def test_circular_noisy_angiogram_of_known_geometry(tmp_path):
    """An X-ray-like image inside a circular field (black surround): vesselness finds the tree, nothing outside."""
    specs = _specs()
    specs[0].points_mm[0] = (60.0, 90.0)  # well inside the circle
    tree = sample_tree(specs, step_mm=0.05)
    cov = coverage_from_supersampled(rasterise(tree, (340, 340), 1.0, 4), 4)
    img = render_variant(cov, "angiogram", seed=7).astype(np.float32)
    yy, xx = np.mgrid[0:340, 0:340]
    img[(xx - 170) ** 2 + (yy - 170) ** 2 > 165 ** 2] = 4.0  # the image intensifier's dark surround
    path = tmp_path / "circ.png"
    cv2.imwrite(str(path), img.astype(np.uint8))
    truth = tree_truth(specs, tree, 1.0)
    ph = import_image(path, write=False, mm_per_px=1.0, entry_px=tuple(truth.entry_px))
    assert "vesselness" in ph.doc.description
    rep = compare_topology(ph, truth)
    assert rep.ok, rep.text()
    fov = field_of_view(read_image(path))
    assert not (ph.mask & ~fov).any()
    gt = cov >= 0.5
    assert (ph.mask & gt).sum() / (ph.mask | gt).sum() > 0.8


def test_crossing_vessels_are_kept_as_a_tree_with_a_warning(tmp_path):
    """A vessel crossing the main one (an X in projection): a 4-way junction, warned, the main goes straight on."""
    specs = [VesselSpec(name="main", points_mm=[(0.0, 150.0), (150.0, 150.0), (300.0, 150.0)], length_mm=300.0,
                        diameter_mm=(12.0, 10.0))]
    tree = sample_tree(specs, step_mm=0.05)
    mask = rasterise(tree, (300, 300), 1.0)
    cv2.line(mask, (60, 40), (240, 260), 1, 9)  # the crossing vessel, disconnected from the ostium otherwise
    path = tmp_path / "cross.png"
    cv2.imwrite(str(path), mask * 255)
    ph = import_image(path, write=False, mm_per_px=1.0, entry_px=(2.0, 150.0))
    assert any("crossing" in w for w in ph.warnings), ph.warnings
    main = np.vstack([ph.graph.edges[e]["polyline"] for e in ph.vessels[0].edges])
    assert np.abs(main[:, 1] - 150.0).max() < 3.0 and main[:, 0].max() > 290.0  # straight through the X
    assert len(ph.vessels) == 3 and ph.graph.number_of_edges() == ph.graph.number_of_nodes() - 1


def test_region_of_interest_crops_and_keeps_full_image_coordinates_for_the_entry(tmp_path):
    specs = _specs()
    tree = sample_tree(specs, step_mm=0.05)
    cov = coverage_from_supersampled(rasterise(tree, (340, 340), 1.0, 4), 4)
    img = render_variant(cov, "photo", seed=2)
    cv2.rectangle(img, (250, 10), (330, 60), (40, 40, 50), -1)  # a dark label outside the region
    path = tmp_path / "roi.png"
    cv2.imwrite(str(path), img[..., ::-1])
    truth = tree_truth(specs, tree, 1.0)
    ph = import_image(path, tmp_path / "out", mm_per_px=1.0, roi=(20, 50, 300, 260), entry_px=tuple(truth.entry_px))
    assert ph.mask.shape == (260, 300)
    assert np.linalg.norm(ph.entry_px + (20, 50) - truth.entry_px) < 7.0
    assert any("region of interest" in n for n in ph.notes)
    assert cv2.imread(str(tmp_path / "out" / "image.png"), cv2.IMREAD_UNCHANGED).shape[:2] == (260, 300)
    assert len(ph.vessels) == 3


@pytest.mark.parametrize("kind,ext", [("mask", ".png"), ("photo", ".jpg"), ("angiogram", ".png")])
def test_vesselness_method_on_rendered_images_of_known_geometry(tmp_path, kind, ext):
    specs = _specs()
    tree = sample_tree(specs, step_mm=0.05)
    cov = coverage_from_supersampled(rasterise(tree, (340, 340), 1.0, 4), 4)
    img = render_variant(cov, kind, seed=4)
    path = tmp_path / f"{kind}{ext}"
    cv2.imwrite(str(path), img[..., ::-1] if img.ndim == 3 else img)
    truth = tree_truth(specs, tree, 1.0)
    ph = import_image(path, write=False, mm_per_px=1.0, method="vesselness", entry_px=tuple(truth.entry_px))
    rep = compare_topology(ph, truth)
    assert rep.ok, rep.text()
    t = ph.graph
    for u, v, d in t.edges(data=True):  # radii away from junctions and ends within 1 px of the drawn ones
        s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(d["polyline"], axis=0), axis=1))])
        keep = (s > 15) & (s < s[-1] - 15)
        name = ["main", "a", "b"][d["vessel"]] if d["vessel"] < 3 else "main"
        tv = tree[name]
        idx = np.argmin(np.linalg.norm(d["polyline"][keep][:, None] - tv.points_mm[None, ::20], axis=2), axis=1)
        err = d["radii"][keep] - tv.diameter_mm[::20][idx] / 2
        assert np.abs(np.median(err)) <= 1.0, (kind, u, v, np.median(err))


def _noisy_dim_corner(cov: np.ndarray, noise: float, seed: int) -> np.ndarray:
    """Dark vessels (35 % contrast) under light falling to 20 % toward one corner, blur 2.5 px, white noise."""
    h, w = cov.shape
    yy, xx = np.mgrid[0:h, 0:w] / max(h, w)
    img = 0.8 * (1.0 - 0.35 * cov.astype(np.float32)) * (1.0 - 0.8 * np.clip(0.6 * xx + 0.8 * yy, 0, 1.4) / 1.4)
    img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), 2.5) + np.random.default_rng(seed).normal(0, noise, (h, w))
    return np.clip(img, 0, 1).astype(np.float32)


@pytest.mark.parametrize("noise", [0.01, 0.12])
def test_dark_vessels_under_a_dim_noisy_corner(noise):
    """A dim corner amplifies the relative noise 5x: the polarity, centrelines and lumen follow the local noise.

    Before, `--polarity auto` chose bright (the corner's noise outvoted the vessels) and the import
    failed. At low noise the lumen's half-width is within 0.4 px of the truth.
    """
    from gwtool.phantom.segment import SegmentParams, segment_lumen

    tree = sample_tree(_specs(), step_mm=0.05)
    cov = coverage_from_supersampled(rasterise(tree, (340, 340), 1.0, 4), 4)
    entry = tuple(float(v) for v in tree["main"].points_mm[0])
    seg = segment_lumen(_noisy_dim_corner(cov, noise, seed=3), entry_px=entry, params=SegmentParams(method="vesselness"))
    assert seg.polarity == "dark"
    gt = cov >= 0.5
    inter = (seg.mask & gt).sum()
    precision, recall = inter / seg.mask.sum(), inter / gt.sum()
    assert precision > (0.85 if noise < 0.05 else 0.6), precision
    assert recall > (0.85 if noise < 0.05 else 0.3), recall
    if noise < 0.05:  # the lumen's half-width along the true centreline, against the truth's
        from scipy import ndimage as ndi
        from skimage.morphology import skeletonize

        skel = skeletonize(gt)
        half_width = np.median(ndi.distance_transform_edt(seg.mask)[skel])
        assert abs(half_width - np.median(ndi.distance_transform_edt(gt)[skel])) < 0.4, half_width
