"""Checks of a checkpoint's content before any of it is used: its metadata, keys and types, tensor
shapes against the networks they load into, and finite weights. A file that fails raises one
GwtoolError naming the file and the problem (a checkpoint is a file people exchange)."""

from __future__ import annotations

from typing import Any

import torch

from gwtool.errors import GwtoolError


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def check_meta(meta: dict[str, Any], path: object) -> None:
    """Types of the metadata a checkpoint is matched on (architecture, observation spec, sizes)."""
    if not _is_int(meta.get("format_version")):
        raise GwtoolError(f"checkpoint format version {meta.get('format_version')!r} is not an integer", path)
    obs = meta.get("observation")
    if not isinstance(obs, dict) or not isinstance(obs.get("shape"), (list, tuple)) \
            or len(obs["shape"]) != 3 or not all(_is_int(s) and s > 0 for s in obs["shape"]):
        raise GwtoolError(f"checkpoint observation spec {obs!r} is not {{'shape': [stack, H, W], 'dtype': ...}}", path)
    for key in ("n_actions", "atoms", "hidden"):
        if key in meta and not (_is_int(meta[key]) and meta[key] > 0):
            raise GwtoolError(f"checkpoint metadata {key} {meta[key]!r} is not a positive integer", path)


def check_keys(state: dict[str, Any], keys: dict[str, type], path: object) -> None:
    """Each of `keys` present with its type."""
    for key, kind in keys.items():
        if key not in state:
            raise GwtoolError(f"checkpoint has no {key!r} entry", path)
        if not isinstance(state[key], kind) or (kind is int and isinstance(state[key], bool)):
            raise GwtoolError(f"checkpoint entry {key!r} is a {type(state[key]).__name__}, not a {kind.__name__}", path)


def check_weights(saved: dict[str, Any], module: torch.nn.Module, name: str, path: object) -> None:
    """`saved` holds exactly the module's tensors, of the same shapes, all finite."""
    expected = module.state_dict()
    missing = sorted(set(expected) - set(saved))
    extra = sorted(set(saved) - set(expected))
    if missing or extra:
        what = f"lacks {missing[0]}" if missing else f"has an unknown tensor {extra[0]}"
        raise GwtoolError(f"checkpoint network {name!r} {what}", path)
    for key, ref in expected.items():
        t = saved[key]
        if not isinstance(t, torch.Tensor):
            raise GwtoolError(f"checkpoint tensor {name}.{key} is a {type(t).__name__}", path)
        if tuple(t.shape) != tuple(ref.shape):
            raise GwtoolError(f"checkpoint tensor {name}.{key} has shape {tuple(t.shape)}, this network "
                              f"{tuple(ref.shape)}", path)
        if t.is_floating_point() and not bool(torch.isfinite(t).all()):
            raise GwtoolError(f"checkpoint tensor {name}.{key} holds NaN or infinite weights", path)


def check_replay(saved: dict[str, Any], replay: Any, path: object) -> None:
    """A saved replay's arrays have the shapes and kinds of this replay's (capacity, frame shape)."""
    check_keys(saved, {"scalars": dict, "leaves": torch.Tensor, "rng": dict}, path)
    for key in (*replay._ARRAYS, "leaves"):
        ref = replay.tree.leaves() if key == "leaves" else getattr(replay, key)
        t = saved.get(key)
        if not isinstance(t, torch.Tensor) or tuple(t.shape) != ref.shape or t.numpy().dtype != ref.dtype:
            got = f"shape {tuple(t.shape)} {t.dtype}" if isinstance(t, torch.Tensor) else type(t).__name__
            raise GwtoolError(f"checkpoint replay array {key!r} ({got}) does not fit this replay "
                              f"(shape {ref.shape} {ref.dtype})", path)
