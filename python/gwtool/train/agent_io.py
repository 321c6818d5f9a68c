"""The run's agent: built from the run config, transferred from a model.pt, saved as model.pt with run metadata."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from gwtool.agent import RainbowAgent, read_checkpoint
from gwtool.errors import GwtoolError
from gwtool.train.config import N_ACTIONS, OBS_SHAPE, RunConfig, TaskConfig

MODEL_FORMAT = "gwtool-model"


def build_agent(cfg: RunConfig, device: str = "cpu"):
    """A fresh RainbowAgent with replay for the run (observations (4, 84, 84) uint8, 3 actions) on `device`."""
    return RainbowAgent(cfg.agent, OBS_SHAPE, N_ACTIONS, with_replay=True, device=device)


def phantom_identity(phantom: Any, cfg: TaskConfig) -> tuple[str, str]:
    """(id, content hash) of the run's phantom; for a non-guidewire environment its env id and ''."""
    if phantom is None:
        return (cfg.phantom if cfg.guidewire else cfg.env_id), ""
    return str(getattr(phantom, "id", cfg.phantom)), str(getattr(phantom, "hash", ""))


def check_phantom(meta: dict[str, Any], phantom_id: str, phantom_hash: str, path: object) -> None:
    """A model trained on another phantom (or another version of it) cannot be transferred or evaluated here."""
    saved = meta.get("phantom")
    if saved is None:
        raise GwtoolError("model has no phantom metadata (not written by gwtool train)", path)
    if saved != phantom_id:
        raise GwtoolError(f"model was trained on phantom {saved!r}, not {phantom_id!r}", path)
    saved_hash = meta.get("phantom_hash", "")
    if saved_hash and phantom_hash and saved_hash != phantom_hash:
        raise GwtoolError(f"model was trained on another version of phantom {phantom_id!r} (hash {saved_hash[:12]} "
                          f"!= {phantom_hash[:12]})", path)


def load_pretrained(agent: Any, path: str | Path, phantom_id: str, phantom_hash: str) -> dict:
    """Transfer learning: the networks of `path` (same architecture, observation spec, phantom). Weight
    initialisation (WI, `reset_head`) is the training loop's, after the fill that the transferred policy makes."""
    meta = read_checkpoint(path)["meta"]
    agent.check_compatible(meta, path)
    check_phantom(meta, phantom_id, phantom_hash, path)
    agent.load_weights(path)
    return meta


def model_metadata(cfg: RunConfig, phantom_id: str, phantom_hash: str, episodes: int) -> dict[str, Any]:
    """Run metadata stored in model.pt beside the agent's own (architecture, observation spec, version)."""
    return {
        "model_format": MODEL_FORMAT,
        "model": cfg.model,
        "preset": cfg.preset,
        "stage": cfg.stage,
        "targets": cfg.targets,
        "phantom": phantom_id,
        "phantom_hash": phantom_hash,
        "env_id": cfg.env_id,
        "seed": cfg.seed,
        "episodes_trained": int(episodes),
        "init": cfg.init,
        "reset_head": cfg.reset_head,
        "reset_noise": cfg.reset_noise,
    }


def save_model(agent: Any, path: Path, cfg: RunConfig, phantom_id: str, phantom_hash: str, episodes: int) -> Path:
    """model.pt: the agent's networks and optimiser (no replay) with run metadata, written atomically."""
    return agent.save(path, extra=model_metadata(cfg, phantom_id, phantom_hash, episodes))


def load_model(path: str | Path, phantom_id: str | None = None, phantom_hash: str = ""):
    """A trained agent (no replay) from model.pt, checked against the observation spec and phantom."""
    meta = read_checkpoint(path)["meta"]
    if phantom_id is not None:
        check_phantom(meta, phantom_id, phantom_hash, path)
    return RainbowAgent.load(path, obs_shape=OBS_SHAPE, n_actions=N_ACTIONS, with_replay=False), meta
