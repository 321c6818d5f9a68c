"""preview.png: the image (dimmed) with the lumen outline, centreline, numbered vessels, targets, subgoals, terminals."""

from __future__ import annotations

import io

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from skimage.measure import find_contours

from gwtool.phantom.build import main_polyline
from gwtool.polyline import arc_length

ZONE_COLOURS = {"proximal": "#1f77b4", "medial": "#2ca02c", "distal": "#9467bd"}


def render_preview(ph, image: np.ndarray | None = None, dpi: int = 100) -> bytes:
    """PNG bytes of the phantom overview with a legend (a matplotlib Figure without pyplot: no GUI backend)."""
    h, w = ph.mask.shape
    scale = max(1.0, 900 / max(h, w))
    fig = Figure(figsize=(w * scale / dpi + 2.6, h * scale / dpi), dpi=dpi)
    ax = fig.subplots()
    base = image if image is not None else ph.mask.astype(float)
    base = np.asarray(base, float)
    base = base / max(base.max(), 1e-9)
    ax.imshow(0.35 + 0.65 * base if base.ndim == 3 else base, cmap="gray", vmin=0, vmax=1.3 if base.ndim == 2 else None,
              interpolation="nearest")
    for c in find_contours(ph.mask.astype(float), 0.5):
        ax.plot(c[:, 1], c[:, 0], color="#ffbf00", lw=0.6)
    for u, v, d in ph.graph.edges(data=True):
        p = d["polyline"]
        ax.plot(p[:, 0], p[:, 1], color="#d62728" if d["vessel"] == 0 else "#ff7f0e", lw=1.0)
    for ves in ph.vessels:
        e = ves.edges[len(ves.edges) // 2]
        p = ph.graph.edges[e]["polyline"]
        q = p[len(p) // 2]
        ax.text(q[0] + 4, q[1] - 4, str(ves.id), color="white", fontsize=8, weight="bold",
                bbox=dict(boxstyle="round,pad=0.15", fc="black", alpha=0.6, lw=0))
    for z, (lo, hi) in ph.zones.items():
        m = main_polyline(ph)
        s = arc_length(m)
        sel = (s >= lo) & (s <= hi)
        ax.plot(m[sel, 0], m[sel, 1], color=ZONE_COLOURS[z], lw=4, alpha=0.35, solid_capstyle="butt")
    for name, t in ph.targets.items():
        if len(t.subgoals_px):
            ax.scatter(t.subgoals_px[:, 0], t.subgoals_px[:, 1], s=8, c="#17becf", zorder=3)
        if len(t.terminals_px):
            ax.scatter(t.terminals_px[:, 0], t.terminals_px[:, 1], s=30, marker="x", c="red", zorder=4)
        ax.scatter([t.position_px[0]], [t.position_px[1]], s=90, marker="*", c=ZONE_COLOURS.get(t.zone, "k"),
                   edgecolors="white", zorder=5)
        ax.annotate(name, t.position_px, xytext=(6, 6), textcoords="offset points", color="white", fontsize=8,
                    bbox=dict(boxstyle="round,pad=0.15", fc=ZONE_COLOURS.get(t.zone, "k"), alpha=0.8, lw=0))
    cp = ph.catheter_path_px
    ax.plot(cp[:, 0], cp[:, 1], color="#7f7f7f", lw=2.5)
    ax.scatter([ph.entry_px[0]], [ph.entry_px[1]], s=60, marker="o", facecolors="none", edgecolors="lime", lw=2,
               zorder=6)
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_title(f"{ph.id}: {ph.mm_per_px:g} mm/px, {len(ph.vessels)} vessels, {len(ph.targets)} targets",
                 fontsize=9)
    ax.axis("off")
    handles = [Line2D([], [], color="#ffbf00", label="lumen wall"),
               Line2D([], [], color="#d62728", label="main vessel (0)"),
               Line2D([], [], color="#ff7f0e", label="side vessels (n)"),
               *[Line2D([], [], color=c, lw=4, alpha=0.5, label=f"{z} zone") for z, c in ZONE_COLOURS.items()],
               Line2D([], [], color="#7f7f7f", lw=2.5, label="catheter"),
               Line2D([], [], marker="o", ls="", mfc="none", mec="lime", label="entry (ostium)"),
               Line2D([], [], marker="*", ls="", color="k", ms=10, label="target"),
               Line2D([], [], marker=".", ls="", color="#17becf", ms=8, label="subgoal"),
               Line2D([], [], marker="x", ls="", color="red", label="terminal signal")]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    return buf.getvalue()
