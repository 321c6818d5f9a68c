"""Device spec: presets load, stiffness follows the section formulas, discretisation is right, bad input is named."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from gwtool.errors import GwtoolError
from gwtool.rodsim.device import Device, DeviceError, Segment, list_presets

NITINOL = dict(E_GPa=50.0, nu=0.33, core_density=6450.0, mu_s=0.1, mu_k=0.1)


def test_presets_listed_and_loadable():
    names = list_presets()
    assert {"radifocus_035_angled", "radifocus_035_straight", "uniform_nitinol_089"} <= set(names)
    for name in names:
        assert Device.preset(name).name == name


def test_uniform_wire_matches_physics_md_numbers():
    a = Device.preset("uniform_nitinol_089").discretise_arrays()
    # physics.md: 0.89 mm, E = 50 GPa, nu = 0.33 -> EI = 1.540e-3, GJ = 1.158e-3 N m^2.
    np.testing.assert_allclose(a["EI"], 1.540e-3, rtol=1e-3)
    np.testing.assert_allclose(a["GJ"], 1.158e-3, rtol=1e-3)
    np.testing.assert_allclose(a["EA"], 50e9 * math.pi * 0.445e-3**2, rtol=1e-12)
    np.testing.assert_allclose(a["density"], 6450.0)


def test_default_device_discretisation():
    dev = Device.default()
    assert dev.name == "radifocus_035_angled"
    a = dev.discretise_arrays(length_mm=200.0)
    x = a["rest_positions_mm"]
    n = x.shape[0]
    assert 50 <= n <= 70
    edges = np.linalg.norm(np.diff(x, axis=0), axis=1)
    for key in ("radius_mm", "EI", "GJ", "EA", "density", "mu_s", "mu_k"):
        assert a[key].shape == (n - 1,), key
    np.testing.assert_allclose(a["radius_mm"], 0.445)
    # Node 0 proximal at the origin, shaft along +x, straight up to the bend.
    np.testing.assert_allclose(x[0], 0.0)
    assert np.all(x[:, 2] == 0.0)
    assert np.all(np.diff(x[:, 0]) > 0)
    # 1 mm edges over the distal 25 mm (chords on the bend are a hair shorter), coarse shaft.
    tip_edges = edges[-25:]
    np.testing.assert_allclose(tip_edges, 1.0, atol=5e-3)
    assert edges[1 : n // 2].min() >= 4.9 and edges[0] >= 2.5  # the trimmed proximal edge
    # Grading: neighbouring edges differ by at most the growth factor (bar the trimmed proximal one).
    ratio = edges[1:-1] / edges[2:]
    assert ratio.max() <= dev.growth + 1e-9
    # Angled tip: the final tangent makes tip_angle_deg with +x, bent towards +y in the x-y plane.
    t = x[-1] - x[-2]
    angle = math.degrees(math.atan2(t[1], t[0]))
    assert angle == pytest.approx(45.0, abs=1e-6)
    # Floppy tip far softer than the shaft; stiffness never decreases towards the robot.
    assert a["EI"][0] / a["EI"][-1] > 30.0
    assert np.all(np.diff(a["EI"]) <= 1e-15)
    assert np.all(a["mu_s"] >= a["mu_k"])
    assert np.all((a["mu_k"] > 0.0) & (a["mu_s"] <= 0.1))


def test_composite_section_formula():
    seg = Segment(outer_radius_mm=0.4, core_radius_mm=0.2, E_GPa=60.0, nu=0.3, jacket_E_GPa=0.1, jacket_nu=0.4,
                  core_density=6000.0, jacket_density=2000.0, mu_s=0.1, mu_k=0.05)
    p = seg.properties_at(np.array([0.5]))
    ic, io = math.pi * 0.2e-3**4 / 4, math.pi * 0.4e-3**4 / 4
    assert p["EI"][0] == pytest.approx(60e9 * ic + 0.1e9 * (io - ic), rel=1e-12)
    assert p["GJ"][0] == pytest.approx(60e9 / 2.6 * 2 * ic + 0.1e9 / 2.8 * 2 * (io - ic), rel=1e-12)
    assert p["density"][0] == pytest.approx((6000 * 0.04 + 2000 * (0.16 - 0.04)) / 0.16, rel=1e-12)


def test_taper_is_linear_in_core_radius():
    seg = Segment(length_mm=10.0, outer_radius_mm=0.4, core_radius_mm=0.1, core_radius_end_mm=0.3, **NITINOL)
    np.testing.assert_allclose(seg.core_radius_at(np.array([0.0, 0.5, 1.0, 2.0])), [0.1, 0.2, 0.3, 0.3])


def test_direct_stiffness_overrides():
    dev = Device(name="d", segments=[Segment(outer_radius_mm=0.3, EI=1e-4, GJ=2e-4, EA=300.0, density=5000.0,
                                             mu_s=0.2, mu_k=0.1)],
                 length_mm=20.0, tip_spacing_mm=2.0, shaft_spacing_mm=2.0)
    a = dev.discretise_arrays()
    assert a["rest_positions_mm"].shape == (11, 3)
    np.testing.assert_allclose(a["EI"], 1e-4)
    np.testing.assert_allclose(a["GJ"], 2e-4)
    np.testing.assert_allclose(a["EA"], 300.0)
    np.testing.assert_allclose(a["density"], 5000.0)


def test_segments_assigned_by_distance_from_tip():
    dev = Device(name="d", length_mm=30.0, tip_spacing_mm=1.0, shaft_spacing_mm=1.0, segments=[
        Segment(length_mm=10.0, outer_radius_mm=0.2, mu_s=0.3, mu_k=0.2, E_GPa=10.0),
        Segment(outer_radius_mm=0.4, mu_s=0.1, mu_k=0.05, E_GPa=50.0)])
    a = dev.discretise_arrays()
    np.testing.assert_allclose(a["radius_mm"][-10:], 0.2)
    np.testing.assert_allclose(a["radius_mm"][:-10], 0.4)
    np.testing.assert_allclose(a["mu_s"][-10:], 0.3)


def test_rest_bend_is_circular_arc():
    dev = Device(name="d", length_mm=40.0, tip_spacing_mm=0.5, shaft_spacing_mm=0.5, tip_angle_deg=90.0,
                 bend_length_mm=10.0, tip_straight_mm=0.0, segments=[Segment(outer_radius_mm=0.2, **NITINOL)])
    x = dev.discretise_arrays()["rest_positions_mm"]
    radius = 10.0 / (math.pi / 2)
    np.testing.assert_allclose(x[-1, :2], [30.0 + radius, radius], atol=1e-9)
    on_arc = x[-21:]
    centre = np.array([30.0, radius])
    np.testing.assert_allclose(np.linalg.norm(on_arc[:, :2] - centre, axis=1), radius, atol=1e-9)


def test_discretise_returns_rod_description():
    pytest.importorskip("gwtool.rodsim.simulator")
    desc = Device.default().discretise(length_mm=100.0)
    assert np.asarray(desc.rest_positions_mm).shape[1] == 3


@pytest.mark.parametrize(
    "segment_update, field",
    [
        ({"E_GPa": -50.0}, "E_GPa"),
        ({"E_GPa": 0.0}, "E_GPa"),
        ({"EI": -1.0}, "EI"),
        ({"outer_radius_mm": 0.0}, "outer_radius_mm"),
        ({"core_radius_mm": 0.6}, "core_radius_mm"),
        ({"mu_s": 0.01, "mu_k": 0.05}, "mu_k"),
        ({"mu_k": -0.1}, "mu_k"),
        ({"length_mm": -3.0}, "length_mm"),
    ],
)
def test_bad_segment_fields_named(segment_update, field):
    fields = dict(outer_radius_mm=0.445, **NITINOL) | segment_update
    with pytest.raises(ValueError, match=field):
        Segment(**fields)


def test_missing_stiffness_named():
    with pytest.raises(ValueError, match="E_GPa"):
        Segment(outer_radius_mm=0.4, EI=1e-4, mu_s=0.1, mu_k=0.1)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"length_mm": 0.0}, "length_mm"),
        ({"length_mm": 0.5}, "length_mm"),
        ({"length_mm": -10.0}, "length_mm"),
        ({"tip_spacing_mm": 0.0}, "tip_spacing_mm"),
        ({"shaft_spacing_mm": float("nan")}, "shaft_spacing_mm"),
        ({"shaft_spacing_mm": 0.5}, "shaft_spacing_mm"),
        ({"length_mm": 4.0}, "length_mm"),  # shorter than the tip bend
    ],
)
def test_bad_discretisation_named(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Device.default().discretise_arrays(**kwargs)


def test_yaml_errors_name_file_and_field(tmp_path):
    path = tmp_path / "wire.yaml"
    text = (Device.preset("uniform_nitinol_089").model_dump_json())
    path.write_text(text.replace('"E_GPa":50.0', '"E_GPa":-5.0'))
    with pytest.raises(DeviceError) as err:
        Device.from_yaml(path)
    msg = str(err.value)
    assert str(path) in msg and "segments.0.E_GPa" in msg and "\n" not in msg
    assert isinstance(err.value, GwtoolError) and isinstance(err.value, ValueError)

    path.write_text("name: x\nsegments: [\n")
    with pytest.raises(DeviceError, match="not valid YAML"):
        Device.from_yaml(path)
    path.write_text("- 1\n- 2\n")
    with pytest.raises(DeviceError, match="mapping"):
        Device.from_yaml(path)
    path.write_text("name: x\nsegments: []\n")
    with pytest.raises(DeviceError, match="segments"):
        Device.from_yaml(path)
    path.write_text("name: x\nstiffnes: 3\nsegments: [{outer_radius_mm: 0.4, E_GPa: 50, mu_s: 0.1, mu_k: 0.1}]\n")
    with pytest.raises(DeviceError, match="stiffnes"):
        Device.from_yaml(path)
    with pytest.raises(DeviceError, match="file not found"):
        Device.from_yaml(tmp_path / "missing.yaml")
    with pytest.raises(DeviceError, match="unknown device preset"):
        Device.preset("no_such_wire")


def test_yaml_round_trip(tmp_path):
    dev = Device.default()
    import yaml

    path = tmp_path / "copy.yaml"
    path.write_text(yaml.safe_dump(dev.model_dump()))
    assert Device.from_yaml(path) == dev


def test_only_last_segment_may_omit_length():
    with pytest.raises(ValidationError, match="length_mm"):
        Device(name="d", segments=[Segment(outer_radius_mm=0.3, **NITINOL), Segment(outer_radius_mm=0.3, **NITINOL)])
