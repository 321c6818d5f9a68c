"""Run config validation, presets against Table 1, CLI option parsing (no training)."""

from __future__ import annotations

import pytest
import yaml

from gwtool.cli.train import parse_wra
from gwtool.errors import GwtoolError
from gwtool.train.config import RunConfig, dump_config, load_config, validate_config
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
        assert cfg.agent.pretrain_steps == 1000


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
        ("episodes: 0\n", "invalid field episodes: Input should be greater than or equal to 1"),
        ("stage: apical\n", "invalid field stage"),
        ("fill: {wra: [0.5, 0.5, 0.5]}\n", "invalid field fill.wra: must be three non-negative probabilities summing to 1"),
        ("fill: {method: random}\n", "invalid field fill.method"),
        ("epsiodes: 10\n", "invalid field epsiodes: Extra inputs are not permitted"),
        ("reset_head: true\n", "reset_head needs init"),
        ("reset_noise: true\n", "reset_noise needs init"),
        ("fill: {method: mixed, policy_zones: [proximal]}\n", "needs init"),
        ("- a\n- b\n", "config must be a mapping of field: value, not a list"),
        ("episodes: [1, 2\n", "line 2: not valid YAML"),
    ],
)
def test_malformed_config_names_file_and_field(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(GwtoolError) as err:
        load_config(path)
    assert str(path) in str(err.value) and message in str(err.value)


def test_missing_config_file(tmp_path):
    with pytest.raises(GwtoolError, match="file not found"):
        load_config(tmp_path / "none.yaml")


def test_unknown_agent_setting_named():
    with pytest.raises(GwtoolError, match="c.yaml: invalid field agent.hiden: unknown agent setting"):
        validate_config({"agent": {"hiden": 64}}, "c.yaml")
    with pytest.raises(GwtoolError, match="invalid field agent.hidden: Input should be a valid integer"):
        validate_config({"agent": {"hidden": "wide"}}, "c.yaml")
    with pytest.raises(GwtoolError, match="invalid field agent: invalid agent config: v_min must be below v_max"):
        validate_config({"agent": {"v_min": 1.0}}, "c.yaml")


def test_agent_config_beta_schedule_and_seed():
    a = RunConfig(episodes=1000, seed=5).agent
    assert a.beta_steps == 10_000 + 150 * 1000 and a.seed == 5
    assert RunConfig(agent={"beta_steps": 77}).agent.beta_steps == 77
    assert RunConfig(seed=5, agent={"seed": 2}).agent.seed == 2


def test_one_nested_typed_config():
    """env and agent are the typed EnvConfig / AgentConfig; settings older runs wrote at the top level
    (max_steps) or at the env level (command_duration_s) land where they are defined."""
    from gwtool.agent import AgentConfig
    from gwtool.env import EnvConfig

    cfg = validate_config({"max_steps": 20, "env": {"command_duration_s": 0.2, "step_reward": -0.01},
                           "agent": {"hidden": 32}})
    assert isinstance(cfg.env, EnvConfig) and isinstance(cfg.agent, AgentConfig)
    assert (cfg.env.max_steps, cfg.max_steps, cfg.env.wire.command_duration_s, cfg.env.step_reward) == (20, 20, 0.2, -0.01)
    assert "max_steps" not in cfg.to_dict() and cfg.to_dict()["env"]["wire"]["command_duration_s"] == 0.2
    assert validate_config(cfg.to_dict()) == cfg
    with pytest.raises(GwtoolError, match="invalid field env.wire.substepz: Unexpected keyword argument"):
        validate_config({"env": {"wire": {"substepz": 2}}})


def test_config_yaml_of_a_run_written_by_the_previous_version(tmp_path):
    """config.yaml as gwtool 0.1.0 wrote it before the typed config (flat max_steps, command_duration_s in
    env, agent fully spelled out) still loads, to the same settings."""
    old = RunConfig().to_dict()
    old_env = {k: v for k, v in old["env"].items() if k != "wire"}
    old_env["command_duration_s"] = 0.1
    old = {**{k: v for k, v in old.items() if k not in ("env", "agent")}, "max_steps": 300,
           "env": {**old_env, "max_steps": 500}, "agent": {**old["agent"], "channels_last": True, "fused_step": True}}
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(old, sort_keys=False))
    cfg = load_config(path)
    assert cfg.env.max_steps == 300  # the run enforced the top-level max_steps
    assert cfg.env.wire.command_duration_s == 0.1 and cfg.agent == RunConfig().agent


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
