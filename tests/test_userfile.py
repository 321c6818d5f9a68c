"""gwtool.userfile: the one YAML parser call and the one pydantic error formatter."""

from __future__ import annotations

import pytest
from pydantic import BaseModel, ConfigDict, ValidationError

from gwtool.errors import GwtoolError
from gwtool.userfile import parse_yaml, read_yaml_mapping, validation_message


class _Doc(BaseModel):
    model_config = ConfigDict(extra="forbid")
    a: int = 0
    b: float = 0.0
    c: str = ""
    d: bool = False


def _error(data):
    with pytest.raises(ValidationError) as err:
        _Doc.model_validate(data)
    return err.value


def test_validation_message_one_line_names_the_field():
    assert validation_message(_error({"a": "x"})) == (
        "invalid field a: Input should be a valid integer, unable to parse string as an integer")
    many = validation_message(_error({"a": "x", "b": "y", "c": 1, "d": "maybe", "e": 1}))
    assert many.startswith("invalid field a: ") and many.endswith(" (5 errors)") and "\n" not in many


def test_yaml_is_parsed_safely(tmp_path):
    assert parse_yaml("a: [1, 2]\n") == {"a": [1, 2]}
    with pytest.raises(Exception):  # no Python objects from a file
        parse_yaml("!!python/object/apply:os.system ['true']\n")
    (tmp_path / "c.yaml").write_text("a: [1, 2\n")
    with pytest.raises(GwtoolError, match=r"c\.yaml: malformed YAML at line 2"):
        read_yaml_mapping(tmp_path / "c.yaml", "config")
    (tmp_path / "c.yaml").write_text("")
    assert read_yaml_mapping(tmp_path / "c.yaml") == {}
    with pytest.raises(GwtoolError, match="config not found"):
        read_yaml_mapping(tmp_path / "none.yaml", "config")
