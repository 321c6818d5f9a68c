"""Comparing an imported centreline tree with a known (parametric) one: counts, positions, lengths."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment


@dataclass
class TopologyReport:
    """Result of `compare_topology`: ok when counts agree and every point matches within tolerance."""

    bifurcations: tuple[int, int]  # (imported, truth)
    ends: tuple[int, int]
    max_bifurcation_error: float  # in units of the local main radius (a narrow-angle Y's medial axis forks downstream)
    max_end_error_px: float
    entry_error_px: float
    main_length_px: tuple[float, float]
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    def text(self) -> str:
        return (f"bifurcations {self.bifurcations[0]}/{self.bifurcations[1]} (max err {self.max_bifurcation_error:.2f} radii), "
                f"ends {self.ends[0]}/{self.ends[1]} (max err {self.max_end_error_px:.1f} px), "
                f"entry err {self.entry_error_px:.1f} px, main length {self.main_length_px[0]:.1f}/"
                f"{self.main_length_px[1]:.1f} px" + ("" if self.ok else " PROBLEMS: " + "; ".join(self.problems)))


def _match(a: np.ndarray, b: np.ndarray, scale: np.ndarray | None = None) -> float:
    """Largest distance of an optimal one-to-one matching, in units of `scale` per point of `a` (or px)."""
    if len(a) == 0 or len(b) == 0:
        return 0.0 if len(a) == len(b) else np.inf
    d = np.linalg.norm(a[:, None] - b[None], axis=2)
    r, c = linear_sum_assignment(d)
    return float((d[r, c] / (1.0 if scale is None else scale[r])).max())


def compare_topology(ph, truth, position_tol_px: float = 6.0, bifurcation_tol_radii: float = 3.0,
                     length_tol: float = 0.03) -> TopologyReport:
    """Match the imported phantom's bifurcations, ends and entry with `truth` (a generate.TreeTruth)."""
    t = ph.graph
    bif_nodes = [n for n in t if t.out_degree(n) >= 2]
    bifs = np.array([t.nodes[n]["xy"] for n in bif_nodes]).reshape(-1, 2)
    bif_r = np.array([max(t.nodes[n]["radius"], 1.0) for n in bif_nodes])
    ends = np.array([t.nodes[n]["xy"] for n in t if t.out_degree(n) == 0]).reshape(-1, 2)
    rep = TopologyReport(
        bifurcations=(len(bifs), len(truth.bifurcations_px)), ends=(len(ends), len(truth.ends_px)),
        max_bifurcation_error=_match(bifs, truth.bifurcations_px, bif_r), max_end_error_px=_match(ends, truth.ends_px),
        entry_error_px=float(np.linalg.norm(ph.entry_px - truth.entry_px)),
        main_length_px=(ph.vessels[0].length_px, next(iter(truth.lengths_px.values()))))
    if rep.bifurcations[0] != rep.bifurcations[1]:
        rep.problems.append("bifurcation count differs")
    if rep.ends[0] != rep.ends[1]:
        rep.problems.append("end count differs")
    if rep.max_bifurcation_error > bifurcation_tol_radii:
        rep.problems.append("a bifurcation is misplaced")
    if rep.max_end_error_px > position_tol_px:
        rep.problems.append("a vessel end is misplaced")
    r_entry = float(np.median(t.edges[ph.vessels[0].edges[0]]["radii"]))
    if rep.entry_error_px > position_tol_px + r_entry:  # a skeleton retracts by up to ~r from a cut end
        rep.problems.append("entry misplaced")
    if abs(rep.main_length_px[0] / rep.main_length_px[1] - 1) > length_tol:
        rep.problems.append("main vessel length off by more than 3 %")
    return rep
