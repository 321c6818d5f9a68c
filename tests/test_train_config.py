"""Run config validation, presets against Table 1, CLI option parsing (no training)."""

from __future__ import annotations

import pytest

from gwtool.cli.train import parse_wra
from gwtool.errors import GwtoolError
from gwtool.train.config import RunConfig, dump_config, load_config
from gwtool.train.presets import PRESETS, compose_config

# Table 1 of Kweon et al.: stage, fill size, fill method, WRA probabilities, policy zones, transfer source,
# final-layer re-initialisation, demonstrations (with 1,000 pre-training updates).
TABLE1 = {
    "P1": ("proximal", 10_000, "wra", (0.4, 0.2, 0.4), [], None, False, True),
    "P2": ("proximal", 10_000, "wra", (0.4, 0.2, 0.4), [], None, False, False),
    "M1": ("medial", 10_000, "wra", (0.4, 0.2, 0.4), [], None, False, True),
    "M2": ("medial", 10_000, "policy", (0.4, 0.2, 0.4), [], "P1", False, False),
    "M3": ("medial", 10_000, "mixed", (0.4, 0.2, 0.4), ["proximal"], "P2", False, False),
    "D1": ("distal", 20_000, "mixed", (0.6, 0.2, 0.2), ["proximal", "medial"], "M3", False, False),
    "D2": ("distal", 20_000, "mixed", (0.6, 0.2, 0.2), ["proximal", "medial"], "M3", True, False),
}


@pytest.mark.parametrize("name", sorted(TABLE1))
def test_presets_reproduce_table1(name):
    stage, steps, method, wra, zones, init_from, reset, demos = TABLE1[name]
    assert PRESETS[name].init_from == init_from
    cfg = compose_config(name, init="m.pt" if init_from else None, demos="demos" if demos else None)
    assert (cfg.model, cfg.stage, cfg.fill.steps, cfg.fill.method) == (name, stage, steps, method)
    assert cfg.fill.wra == pytest.approx(wra)
    assert cfg.fill.policy_zones == zones
    assert cfg.reset_head is reset
    assert (cfg.init is not None) == (init_from is not None)
    assert (cfg.demos is not None) == demos
    if demos:
        assert cfg.agent["pretrain_steps"] == 1000


@pytest.mark.parametrize("name", ["M2", "M3", "D1", "D2"])
def test_transfer_presets_need_init(name):
    with pytest.raises(GwtoolError, match=f"preset {name} initialises from {PRESETS[name].init_from}"):
        compose_config(name)


@pytest.mark.parametrize("name", ["P1", "M1"])
def test_demo_presets_need_demos(name):
    with pytest.raises(GwtoolError, match="--demos"):
        compose_config(name)


def test_precedence_preset_yaml_cli():
    cfg = compose_config("P2", {"episodes": 300, "fill": {"steps": 500}, "seed": 4}, "c.yaml", seed=9, fill_steps=700)
    assert (cfg.episodes, cfg.seed, cfg.fill.steps, cfg.fill.method) == (300, 9, 700, "wra")


def test_preset_stage_conflict():
    with pytest.raises(GwtoolError, match="preset M3 trains the medial stage"):
        compose_config("M3", init="m.pt", stage="proximal")


def test_cli_mixed_fill_defaults_to_zones_before_stage():
    cfg = compose_config(None, stage="distal", fill_method="mixed", init="m.pt", wra=[0.6, 0.2, 0.2])
    assert cfg.fill.policy_zones == ["proximal", "medial"]


def test_yaml_round_trip(tmp_path):
    cfg = compose_config("D2", init="runs/M3/model.pt", seed=3)
    path = tmp_path / "config.yaml"
    path.write_text(dump_config(cfg))
    assert load_config(path) == cfg


@pytest.mark.parametrize(
    "text, message",
    [
        ("episodes: 0\n", "field 'episodes': Input should be greater than or equal to 1"),
        ("stage: apical\n", "field 'stage'"),
        ("fill: {wra: [0.5, 0.5, 0.5]}\n", "field 'fill.wra': must be three non-negative probabilities summing to 1"),
        ("fill: {method: random}\n", "field 'fill.method'"),
        ("epsiodes: 10\n", "field 'epsiodes': Extra inputs are not permitted"),
        ("reset_head: true\n", "reset_head needs init"),
        ("fill: {method: mixed, policy_zones: [proximal]}\n", "needs init"),
        ("- a\n- b\n", "config is not a mapping"),
        ("episodes: [1, 2\n", "malformed YAML at line"),
    ],
)
def test_malformed_config_names_file_and_field(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(GwtoolError) as err:
        load_config(path)
    assert str(path) in str(err.value) and message in str(err.value)


def test_missing_config_file(tmp_path):
    with pytest.raises(GwtoolError, match="config not found"):
        load_config(tmp_path / "none.yaml")


def test_unknown_agent_setting_named():
    from gwtool.train.agent_io import resolve_agent_config

    with pytest.raises(GwtoolError, match="field 'agent.hiden'"):
        resolve_agent_config(RunConfig(agent={"hiden": 64}))
    with pytest.raises(GwtoolError, match="field 'agent.hidden'"):
        resolve_agent_config(RunConfig(agent={"hidden": "wide"}))


def test_agent_config_beta_schedule_and_seed():
    from gwtool.train.agent_io import resolve_agent_config

    a = resolve_agent_config(RunConfig(episodes=1000, seed=5))
    assert a.beta_steps == 10_000 + 150 * 1000 and a.seed == 5
    assert resolve_agent_config(RunConfig(agent={"beta_steps": 77})).beta_steps == 77


def test_parse_wra():
    assert parse_wra("0.6,0.2,0.2") == [0.6, 0.2, 0.2]
    assert parse_wra(None) is None
    for bad in ("0.5,0.5", "a,b,c"):
        with pytest.raises(GwtoolError, match="--wra"):
            parse_wra(bad)


def test_unknown_preset():
    with pytest.raises(GwtoolError, match="unknown preset 'P9'"):
        compose_config("P9")


def test_resume_options_must_match_saved_config():
    from gwtool.cli.train import check_resume_options

    saved = compose_config("P2", seed=3).to_dict()
    check_resume_options(saved, {"stage": "proximal", "seed": 3, "preset": "P2", "wra": [0.4, 0.2, 0.4],
                                 "episodes": 2000, "init": None})
    with pytest.raises(GwtoolError, match="--stage medial differs"):
        check_resume_options(saved, {"stage": "medial"})
    with pytest.raises(GwtoolError, match="--fill policy differs"):
        check_resume_options(saved, {"fill_method": "policy"})


TABLE1_TARGETS = {"proximal": {"prox-main", "prox-side"}, "medial": {"med-main", "med-side"},
                  "distal": {"dist-main", "med-side", "prox-side"}}


@pytest.mark.parametrize("name", sorted(TABLE1))
def test_preset_targets_on_lad2d_are_table1s(name):
    from gwtool.phantom import Phantom

    stage = PRESETS[name].stage
    assert set(Phantom.load("lad2d").stages[stage]) == TABLE1_TARGETS[stage]
