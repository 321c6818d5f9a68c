"""Summary of a demonstration folder: episodes per target, successes, steps mean +- sd (the paper reports
the human operator's 82.1 +- 34.2 steps), aborted episodes counted apart."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gwtool.demo.format import episode_paths, load_episode


@dataclass(frozen=True)
class TargetSummary:
    """Completed (non-aborted) episodes of one target of one phantom."""

    phantom: str
    target: str
    episodes: int
    successes: int
    steps_mean: float
    steps_sd: float
    sources: tuple[str, ...]
    operators: tuple[str, ...]

    @property
    def success_rate(self) -> float:
        return self.successes / self.episodes if self.episodes else 0.0


@dataclass(frozen=True)
class FolderSummary:
    """All targets of a folder plus the overall row and the aborted count."""

    directory: Path
    targets: tuple[TargetSummary, ...]
    overall: TargetSummary
    aborted: int
    transitions: int


def _mean_sd(steps: list[int]) -> tuple[float, float]:
    """Mean and sample standard deviation (ddof=1, as reported for the paper's demonstrations)."""
    if not steps:
        return float("nan"), float("nan")
    arr = np.asarray(steps, dtype=float)
    return float(arr.mean()), (float(arr.std(ddof=1)) if len(arr) > 1 else 0.0)


def _row(phantom: str, target: str, eps: list) -> TargetSummary:
    steps = [e.steps for e in eps]
    mean, sd = _mean_sd(steps)
    return TargetSummary(
        phantom=phantom,
        target=target,
        episodes=len(eps),
        successes=sum(bool(e.success) for e in eps),
        steps_mean=mean,
        steps_sd=sd,
        sources=tuple(sorted({e.source for e in eps})),
        operators=tuple(sorted({e.operator for e in eps if e.operator})),
    )


def summarise_folder(directory: str | Path) -> FolderSummary:
    """Read every episode file (a truncated or foreign-version one raises GwtoolError naming it)."""
    directory = Path(directory)
    episodes = [load_episode(p) for p in episode_paths(directory)]
    aborted_dir = directory / "aborted"
    aborted = [load_episode(p) for p in episode_paths(aborted_dir)] if aborted_dir.is_dir() else []
    groups: dict[tuple[str, str], list] = {}
    for ep in episodes:
        groups.setdefault((ep.phantom, ep.target), []).append(ep)
    rows = tuple(_row(ph, t, eps) for (ph, t), eps in sorted(groups.items()))
    phantoms = sorted({ep.phantom for ep in episodes})
    overall = _row(",".join(phantoms), "all", episodes)
    return FolderSummary(
        directory=directory,
        targets=rows,
        overall=overall,
        aborted=len(aborted),
        transitions=sum(ep.steps for ep in episodes),
    )


def format_steps(row: TargetSummary) -> str:
    """'82.1 ± 34.2' (or '-' for no episodes)."""
    return "-" if not row.episodes else f"{row.steps_mean:.1f} ± {row.steps_sd:.1f}"
