"""Synthetic demonstrations: the scripted expert's successful episodes written in the demo format.

Used by `gwtool demo script` (appends `episodes` per target) and by the experiment runner's demos
node (tops a folder up to `episodes` per target, so an interrupted node continues where it stopped).
Attempt k of a folder (counting every file already there) resets with seed `seed + k - 1`, so no
episode repeats and the result does not depend on where an interruption fell.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from gwtool.demo.format import episode_paths, load_episode, next_episode_path, save_episode
from gwtool.env.env import GuidewireEnv, resolve_targets
from gwtool.env.expert import run_expert_episode
from gwtool.errors import GwtoolError
from gwtool.fileio import check_output_folder


@dataclass
class ScriptResult:
    """What a call wrote: successful episodes per target (this call), attempts made, and the folder's totals."""

    out: Path
    written: dict[str, int]
    attempts: int
    totals: dict[str, int] = field(default_factory=dict)

    def summary(self) -> str:
        return (f"wrote {sum(self.written.values())} episodes to {self.out}/ in {self.attempts} attempts: "
                + ", ".join(f"{n} {self.totals.get(n, 0)}" for n in self.written))


def successful_counts(folder: str | Path) -> dict[str, int]:
    """Successful (non-aborted) episodes per target in a demonstration folder (each file read and validated)."""
    counts: dict[str, int] = {}
    folder = Path(folder)
    if not folder.is_dir():
        return counts
    for path in episode_paths(folder):
        ep = load_episode(path)
        if ep.success and not ep.aborted:
            counts[ep.target] = counts.get(ep.target, 0) + 1
    return counts


def script_demos(out: str | Path, phantom: str = "lad2d", targets: str | list[str] = "prox-main,prox-side",
                 episodes: int = 10, seed: int = 0, max_attempts: int = 3, device: str | None = None,
                 setup: str | None = None, top_up: bool = False, on_episode: Callable[[str], None] | None = None) -> ScriptResult:
    """Let the scripted expert write `episodes` successful episodes per target into `out` (with `top_up`:
    only as many as the folder lacks). A target reached too rarely raises GwtoolError after the others."""
    if episodes < 1:
        raise GwtoolError("--episodes must be at least 1")
    out = Path(out)
    check_output_folder(out)
    env = GuidewireEnv(phantom=phantom, stage=None, targets=targets, device=device, seed=seed, setup=setup)
    names = resolve_targets(env.phantom, None, targets)
    existing = episode_paths(out, include_aborted=True) if out.is_dir() else []
    if existing:
        first = load_episode(existing[0])
        if first.phantom_hash and first.phantom_hash != str(env.phantom.hash):
            raise GwtoolError(f"folder holds demonstrations of another phantom ({first.phantom} {first.phantom_hash})", out)
    have = successful_counts(out) if top_up else {}
    wanted = {n: max(0, episodes - have.get(n, 0)) for n in names}
    written = {n: 0 for n in names}
    attempts = len(existing)  # appending continues the seed sequence: no episode is repeated
    for name in names:
        tries = 0
        while written[name] < wanted[name] and tries < wanted[name] * max_attempts:
            tries += 1
            attempts += 1
            ep = run_expert_episode(env, name, seed + attempts - 1)
            if ep.success:
                save_episode(next_episode_path(out), ep.to_demo(env.phantom, "script", "scripted-expert"))
                written[name] += 1
                if on_episode is not None:
                    on_episode(name)
    env.close()
    totals = successful_counts(out)
    result = ScriptResult(out, written, attempts - len(existing), totals)
    short = [n for n in names if written[n] < wanted[n]]
    if short:
        raise GwtoolError(f"the scripted expert reached {', '.join(short)} too rarely "
                          f"({max_attempts} attempts per wanted episode)", out)
    return result
