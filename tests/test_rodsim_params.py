"""rodsim settings and rod description: declared and checked once in C++ (cpp/rodsim/params.hpp,
rod.hpp), reached from Python through one unit-converting layer, and documented as they are."""

from __future__ import annotations

import ast
import math
import pickle
import re
from pathlib import Path

import numpy as np
import pytest

from gwtool import _rodsim
from gwtool.rodsim import Catheter, Command, Lumen2D, RodDescription, SimParams, Simulator, Wire

CONTRACTS = Path(__file__).resolve().parents[1] / "docs" / "contracts.md"


def straight_rod(n: int = 6) -> RodDescription:
    x = np.c_[np.linspace(0.0, 10.0, n), np.zeros(n), np.zeros(n)]
    return RodDescription(x, radius_mm=0.4, EI=1e-3, GJ=1e-3, EA=1e4)


def test_contracts_lists_the_core_defaults():
    """docs/contracts.md's `# SimParams(...)` block is the core's default settings, field for field."""
    text = CONTRACTS.read_text()
    block = re.search(r"^# SimParams\((.*?)\)\n", text, re.S | re.M)
    assert block, "docs/contracts.md lists no SimParams defaults"
    call = ast.parse("f(" + re.sub(r"\n#\s*", " ", block.group(1)) + ")", mode="eval").body
    listed = {kw.arg: ast.literal_eval(kw.value) for kw in call.keywords}
    defaults = SimParams().as_dict()
    assert list(listed) == list(defaults)
    for name, value in defaults.items():
        assert listed[name] == (pytest.approx(value, rel=1e-12) if isinstance(value, float) else value), name


def test_every_core_field_is_reachable_with_its_units_converted():
    core_fields = [k for k, v in vars(_rodsim.SimParams).items() if isinstance(v, property)]
    assert len(SimParams.FIELDS) == len(core_fields)
    p = SimParams(tol_x_mm=1e-4, dhat_mm=0.2, max_command_rotation_deg=90.0, max_newton=7, gravity=(0.0, -9.81, 0.0))
    assert p.core.tol_x == 1e-4 * 1e-3 and p.core.dhat == 0.2 * 1e-3
    assert p.core.max_command_rotation == pytest.approx(math.pi / 2)
    assert p.core.max_newton == 7 and tuple(p.core.gravity) == (0.0, -9.81, 0.0)
    assert p.tol_x_mm == pytest.approx(1e-4) and p.gravity == (0.0, -9.81, 0.0)
    assert pickle.loads(pickle.dumps(p)) == p and p.replace(max_newton=8).max_newton == 8 and p.max_newton == 7


def test_unknown_fields_and_bad_values_are_refused_naming_the_field():
    with pytest.raises(TypeError, match="max_newtn"):
        SimParams(max_newtn=3)
    with pytest.raises(ValueError, match="gravity"):
        SimParams(gravity=(0.0, 1.0))
    desc = straight_rod()
    for fields, name in [({"dhat_mm": 0.0}, "dhat"), ({"dt": float("nan")}, "dt"), ({"min_samples": 10**6}, "min_samples"),
                         ({"max_halvings": 100}, "max_halvings"), ({"sample_spacing_mm": 1e-9}, "sample_spacing")]:
        with pytest.raises(ValueError, match=name):
            Simulator(desc, SimParams(**fields))
    sim = Simulator(desc)
    with pytest.raises(ValueError, match="max_newton"):
        sim.update_params(SimParams(max_newton=0))
    assert sim.core.params.max_newton == SimParams().max_newton


def test_rod_description_is_checked_by_the_core():
    x = np.c_[np.linspace(0.0, 10.0, 6), np.zeros(6), np.zeros(6)]
    with pytest.raises(ValueError, match="positions_mm: expected 6 nodes"):
        RodDescription(x, radius_mm=0.4, EI=1e-3, GJ=1e-3, EA=1e4, positions_mm=x[:-1])
    with pytest.raises(ValueError, match="radius_mm: expected one value per edge"):
        RodDescription(x, radius_mm=[0.4, 0.4], EI=1e-3, GJ=1e-3, EA=1e4)
    with pytest.raises(ValueError, match="GJ: must be finite"):
        RodDescription(x, radius_mm=0.4, EI=1e-3, GJ=np.inf, EA=1e4)
    with pytest.raises(ValueError, match="zero-length edge 2"):
        RodDescription(np.r_[x[:3], x[2:]], radius_mm=0.4, EI=1e-3, GJ=1e-3, EA=1e4)


def test_more_halvings_after_construction_are_honoured():
    """The stepper's snapshots follow max_halvings: raising it after construction used to write past them."""
    import cv2

    img = np.zeros((200, 400), np.uint8)
    cv2.line(img, (10, 100), (390, 100), 1, 30)
    lumen, cath = Lumen2D(img.astype(bool), 0.1, 2.0), Catheter(np.array([[-150.0, 10.0], [3.0, 10.0]]), 1.8)
    x = np.c_[np.arange(0.0, 60.5, 2.0), np.zeros(31), np.zeros(31)]
    wire = Wire(RodDescription.from_material(x, 0.445, 50e9, mu_s=0.1, mu_k=0.06), lumen, cath, tip_offset_mm=1.0,
                params=SimParams(max_halvings=0))
    wire.sim.update_params(Wire.default_params().replace(max_newton=3, max_halvings=8))
    res = wire.step(Command(advance_mm=2.0))
    assert res.ok and res.halvings >= 1 and wire.inserted_mm == pytest.approx(2.0)
