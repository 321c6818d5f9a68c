"""gwtool.yamlio, the one reader of YAML people edit or exchange: bombs refused before anything is built,
errors naming the file and the line (also for pydantic field errors)."""

from __future__ import annotations

import time

import pytest
from pydantic import BaseModel, Field

from gwtool import yamlio
from gwtool.errors import GwtoolError

LAUGHS = 'a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]\n' + "".join(
    f"{b}: &{b} [{', '.join(['*' + a] * 9)}]\n" for a, b in zip("abcdefgh", "bcdefghi"))


def test_plain_yaml_reads_as_safe_load(tmp_path):
    import yaml

    text = "name: x\nlist: [1, 2.5, .inf]\nnested:\n  deep: {a: [true, null]}\n"
    (tmp_path / "f.yaml").write_text(text)
    assert yamlio.read_yaml(tmp_path / "f.yaml") == yaml.safe_load(text)
    assert yamlio.read_mapping(tmp_path / "f.yaml")["nested"] == {"deep": {"a": [True, None]}}
    (tmp_path / "empty.yaml").write_text("")
    assert yamlio.read_mapping(tmp_path / "empty.yaml") == {}


def test_billion_laughs_is_refused_at_once():
    t0 = time.perf_counter()
    with pytest.raises(GwtoolError, match=r"^c.yaml: line 1: YAML anchors and aliases"):
        yamlio.parse_yaml(LAUGHS, "c.yaml")
    assert time.perf_counter() - t0 < 1.0  # 9^9 strings if it were built
    with pytest.raises(GwtoolError, match="line 2: YAML anchors"):  # an alias without anchor is still refused
        yamlio.parse_yaml("a: 1\nb: *x\n", "c.yaml")


@pytest.mark.parametrize("text, message", [
    ("a: " + "[" * 100_000 + "]" * 100_000, "line 1: nested more than 32 levels deep"),  # segfaults libyaml's composer
    ("a:\n" + "".join("  " * i + "k:\n" for i in range(1, 40)), "nested more than 32 levels deep"),
    ("a: [1, 2\nb: 3\n", "line 2: not valid YAML"),
    ("a: !!python/object/apply:os.system ['touch x']\n", "line 1: not valid YAML"),
])
def test_malformed_yaml_names_the_line(text, message):
    with pytest.raises(GwtoolError, match=message):
        yamlio.parse_yaml(text, "c.yaml")


def test_size_and_encoding_bounds(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_bytes(b"a: 1\n" + b"#" * 2048)
    with pytest.raises(GwtoolError, match="big.yaml: file is larger than"):
        yamlio.read_yaml(big, max_bytes=1024)
    (tmp_path / "latin.yaml").write_bytes(b"name: caf\xe9\n")
    with pytest.raises(GwtoolError, match=r"latin.yaml: not UTF-8 text \(byte 9\)"):
        yamlio.read_yaml(tmp_path / "latin.yaml")
    with pytest.raises(GwtoolError, match="nope.yaml: file not found"):
        yamlio.read_yaml(tmp_path / "nope.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n")
    with pytest.raises(GwtoolError, match="run config must be a mapping of field: value, not a list"):
        yamlio.read_mapping(tmp_path / "list.yaml", what="run config")


class _Inner(BaseModel):
    radius: float = Field(gt=0)


class _Doc(BaseModel):
    name: str
    points: list[tuple[float, float]]
    inner: _Inner


def test_validation_error_names_the_field_and_its_line():
    text = "name: x\npoints:\n  - [1, 2]\n  - [3, oops]\ninner:\n  radius: -1\n"
    with pytest.raises(GwtoolError) as exc:
        yamlio.validate(_Doc, yamlio.parse_yaml(text), "d.yaml", text)
    assert str(exc.value).startswith("d.yaml: line 4: invalid field points.1.1: Input should be a valid number")
    assert "(2 errors)" in str(exc.value)
    text = "name: x\npoints: []\ninner:\n  radius: -1\n"
    expected = r"d.yaml: line 4: invalid field inner.radius: Input should be greater than 0$"
    with pytest.raises(GwtoolError, match=expected):
        yamlio.validate(_Doc, yamlio.parse_yaml(text), "d.yaml", text)
    # a missing field: the line of the mapping that lacks it; without the text, no line
    with pytest.raises(GwtoolError, match=r"d.yaml: line 1: invalid field inner: Field required"):
        yamlio.validate(_Doc, {"name": "x", "points": []}, "d.yaml", "name: x\npoints: []\n")
    with pytest.raises(GwtoolError, match=r"^d.yaml: invalid field inner: Field required"):
        yamlio.validate(_Doc, {"name": "x", "points": []}, "d.yaml")
