"""Experiment specs: a graph of training runs (Table 1) as a pydantic-validated YAML or a bundled name.

A spec names nodes. A `train` node is one model of Table 1 (preset, stage, phantom, demonstrations,
episodes, RunConfig overrides) trained once per seed; its `init` edge transfers from another train
node's model of the same seed (optionally re-initialising the final layer, Table 1's WI). A `demos`
node writes the scripted expert's demonstrations (`gwtool demo script`) once for all seeds; a train
node's `demos` names such a node or a folder of recorded demonstrations.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from gwtool import yamlio
from gwtool.errors import GwtoolError
from gwtool.train.config import merge

SPECS_DIR = Path(__file__).resolve().parent / "specs"


class InitEdge(BaseModel):
    """Transfer learning: initialise from node `from`'s model.pt (same seed); `reset_head`: WI; `reset_noise`:
    NoisyNet's sigma back to its initial value."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True)

    source: str = Field(alias="from")
    reset_head: bool | None = None  # None: the preset's own setting (D2 resets)
    reset_noise: bool | None = None  # None: the preset's own setting (no preset resets)


class NodeSpec(BaseModel):
    """One node of the graph: a model trained per seed, or a set of scripted demonstrations."""

    model_config = ConfigDict(extra="forbid")

    kind: Literal["train", "demos"] = "train"
    preset: str | None = None
    stage: Literal["proximal", "medial", "distal"] | None = None
    phantom: str | None = None  # default: the experiment's phantom
    demos: str | None = None  # a demos node, or a folder of recorded demonstration episodes
    episodes: int | None = Field(None, ge=1)  # train: episodes (default: the experiment's); demos: per target
    init: InitEdge | None = None
    targets: list[str] | None = None  # demos: targets to demonstrate; train: RunConfig targets
    seed: int = 0  # demos: first reset seed of the scripted expert
    config: dict[str, Any] = Field(default_factory=dict)  # RunConfig overrides (fill, agent, env, max_steps ...)

    @field_validator("init", mode="before")
    @classmethod
    def _init_shorthand(cls, v: Any) -> Any:
        return {"from": v} if isinstance(v, str) else v

    @model_validator(mode="after")
    def _kind_fields(self) -> "NodeSpec":
        if self.kind == "demos":
            extra = [k for k in ("preset", "stage", "demos", "init") if getattr(self, k) is not None]
            if extra:
                raise ValueError(f"a demos node takes targets, episodes, phantom and seed, not {', '.join(extra)}")
            if not self.targets:
                raise ValueError("a demos node needs targets")
        elif self.preset is None and self.stage is None:
            raise ValueError("a train node needs a preset or a stage")
        return self


class ExperimentSpec(BaseModel):
    """The whole graph: nodes, seeds, default phantom and episodes, overrides shared by every train node."""

    model_config = ConfigDict(extra="forbid")

    name: str = "experiment"
    phantom: str = "lad2d"
    seeds: list[int] = Field(default_factory=lambda: [0, 1, 2], min_length=1)
    episodes: int = Field(1000, ge=1)
    config: dict[str, Any] = Field(default_factory=dict)  # RunConfig overrides for every train node
    nodes: dict[str, NodeSpec] = Field(min_length=1)

    @field_validator("seeds")
    @classmethod
    def _unique(cls, v: list[int]) -> list[int]:
        if len(set(v)) != len(v):
            raise ValueError(f"seeds repeat: {v}")
        return v

    @model_validator(mode="after")
    def _references(self) -> "ExperimentSpec":
        for name, node in self.nodes.items():
            if not name or "/" in name or name.startswith("."):
                raise ValueError(f"node name {name!r} cannot name a folder")
            if node.init is not None:
                parent = self.nodes.get(node.init.source)
                if parent is None:
                    raise ValueError(f"node {name}: init from unknown node {node.init.source!r}")
                if parent.kind != "train":
                    raise ValueError(f"node {name}: init from {node.init.source!r}, which is not a train node")
            if node.demos is not None and node.demos in self.nodes and self.nodes[node.demos].kind != "demos":
                raise ValueError(f"node {name}: demos {node.demos!r} is a train node, not a demos node")
        return self

    def train_nodes(self) -> dict[str, NodeSpec]:
        return {n: s for n, s in self.nodes.items() if s.kind == "train"}


def bundled_specs() -> list[str]:
    """Names of the bundled specs (`table1`, ...)."""
    return sorted(p.stem for p in SPECS_DIR.glob("*.yaml"))


def load_spec(spec: str | Path, overrides: dict[str, Any] | None = None) -> tuple[ExperimentSpec, Path | None]:
    """A spec from a bundled name or a YAML file, with top-level `overrides` (e.g. episodes, seeds) applied.

    Returns the spec and the folder relative paths in it refer to (None for a bundled spec)."""
    path = Path(spec)
    if path.suffix in (".yaml", ".yml") or path.exists():
        base = path.resolve().parent
    elif str(spec) in bundled_specs():
        path, base = SPECS_DIR / f"{spec}.yaml", None
    else:
        raise GwtoolError(f"no such experiment spec file, and not a bundled spec ({', '.join(bundled_specs())})", spec)
    if not path.is_file():
        raise GwtoolError("experiment spec file not found", path)
    text = yamlio.read_text(path)
    data = yamlio.parse_yaml(text, path)
    if not isinstance(data, dict):
        raise GwtoolError("experiment spec must be a mapping of field: value", path)
    data = merge(data, {k: v for k, v in (overrides or {}).items() if v is not None})
    try:
        return ExperimentSpec.model_validate(data), base
    except ValidationError as exc:
        raise GwtoolError(f"invalid experiment spec: {yamlio.validation_error(exc, None, text)}", path) from None
