"""A run folder is self-contained: its set-up copy, and the device file that set-up names, travel with it."""

from __future__ import annotations

import shutil

import pytest
import yaml

from gwtool.errors import GwtoolError
from gwtool.rodsim.device import DEVICES_DIR
from gwtool.rodsim.setup import SETUPS_DIR, Setup
from gwtool.runs.folder import DEVICE_FILE, SETUP_FILE, RunFolder


def _setup_naming_a_device_file(folder):
    """A set-up in `folder` whose wire.device is a device file beside it (named relative to the set-up)."""
    folder.mkdir()
    (folder / "wire.yaml").write_text((DEVICES_DIR / "uniform_nitinol_089.yaml").read_text())
    data = yaml.safe_load((SETUPS_DIR / "bench_jl35.yaml").read_text())
    data["wire"]["device"] = "wire.yaml"
    (folder / "mine.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    return folder / "mine.yaml"


def test_a_set_up_names_its_device_file_relative_to_itself(tmp_path, monkeypatch):
    path = _setup_naming_a_device_file(tmp_path / "setups")
    monkeypatch.chdir(tmp_path)  # not the set-up's folder
    assert Setup.from_yaml(path).device().name == yaml.safe_load((DEVICES_DIR / "uniform_nitinol_089.yaml").read_text())["name"]


def test_the_run_keeps_the_device_file_its_set_up_names(tmp_path, monkeypatch):
    path = _setup_naming_a_device_file(tmp_path / "setups")
    monkeypatch.chdir(tmp_path)
    run = RunFolder(tmp_path / "run")
    cfg = run.store_setup({"env": {"setup": str(path.relative_to(tmp_path))}})
    assert cfg["env"]["setup"] == SETUP_FILE
    stored = yaml.safe_load((run.path / SETUP_FILE).read_text())
    assert stored["wire"]["device"] == DEVICE_FILE and (run.path / DEVICE_FILE).is_file()
    shutil.rmtree(tmp_path / "setups")  # the originals are gone; the moved run needs none of them
    shutil.move(run.path, tmp_path / "moved")
    monkeypatch.chdir(tmp_path / "moved" / "..")
    moved = RunFolder(tmp_path / "moved")
    resolved = moved.resolve_setup(cfg)
    setup = Setup.from_yaml(resolved["env"]["setup"])
    assert setup.device().name == yaml.safe_load((DEVICES_DIR / "uniform_nitinol_089.yaml").read_text())["name"]

    outside = tmp_path / "elsewhere.yaml"
    outside.write_text((DEVICES_DIR / "uniform_nitinol_089.yaml").read_text())
    stored["wire"]["device"] = str(outside)
    (moved.path / SETUP_FILE).write_text(yaml.safe_dump(stored, sort_keys=False))
    with pytest.raises(GwtoolError, match="wire.device: .* lies outside the run folder"):
        moved.resolve_setup(cfg)
