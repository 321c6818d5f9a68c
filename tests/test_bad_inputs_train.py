"""Bad input of issue 10 to training and evaluation (run configs, run folders, checkpoints, model files,
options), as one table in the shape of tests/test_bad_inputs.py (the coordinator merges the two). Each
row: exit 2, one error line naming the file and the field or option, no traceback, nothing written or
changed (tests/badinput.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from badinput import Bad, check_bad_input


# ---- setups -------------------------------------------------------------------------------------
def files(**texts: str):
    """Files of the test folder, by name (`c_yaml` writes c.yaml)."""
    def setup(tmp: Path) -> None:
        for name, text in texts.items():
            (tmp / name.replace("_", ".")).write_text(text)
    return setup


TRAIN = ["train", "--config", "c.yaml", "--out", "r", "--no-progress"]

TABLE = [
    # a run config is a file people share: it names a registered environment, never code to import
    Bad("env-id-import-path", TRAIN, "c.yaml: invalid field env_id: 'os:system' is not a gwtool environment id",
        files(c_yaml='env_id: "os:system"\nenv: {command: "touch pwned"}\n')),
    Bad("env-id-module-class", TRAIN, "c.yaml: invalid field env_id: 'gwtool.agent.toy:ToyGoalSideEnv' is not a gwtool",
        files(c_yaml='env_id: "gwtool.agent.toy:ToyGoalSideEnv"\n')),
    Bad("env-id-unregistered", TRAIN, "c.yaml: invalid field env_id: 'gwtool/Nope-v0' is not a registered environment",
        files(c_yaml="env_id: gwtool/Nope-v0\n")),
]


@pytest.mark.parametrize("case", TABLE, ids=str)
def test_bad_input(case, tmp_path, monkeypatch):
    check_bad_input(case, tmp_path, monkeypatch)


def test_table_ids_are_unique():
    ids = [c.id for c in TABLE]
    assert len(ids) == len(set(ids))
