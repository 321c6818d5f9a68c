"""Drawing the state: the focus-window schematic the agent sees, a whole-phantom view for people and a
picture of episodes' paths (`gwtool navigate`).

The real system fed the agent a schematic drawn from segmentation, not camera pixels (paper "State",
../shared/design/environment.md): black background, 1 px white lumen edges, the wire as a ~3 px grey
line, subgoals and goal as grey filled discs, an axis-aligned 84x84 crop centred on the tip. The
lumen edges are computed once per phantom; each frame is a slice copy plus a few cv2 primitives.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from gwtool.env.config import EnvConfig
from gwtool.rollout import EpisodeRecord

_SHIFT = 4  # cv2 sub-pixel drawing: coordinates carry 4 fractional bits
_ONE = 1 << _SHIFT


def lumen_edges(mask: np.ndarray) -> np.ndarray:
    """1 px inner boundary of the lumen (bool): lumen pixels with a 4-neighbour outside the lumen.

    Pixels beyond the image border count as lumen, so a vessel leaving the image is left open.
    """
    m = np.asarray(mask).astype(np.uint8)
    cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    eroded = cv2.erode(m, cross, borderType=cv2.BORDER_REPLICATE)
    return (m > 0) & (eroded == 0)


def _fixed(points: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(points, dtype=np.float64) * _ONE).astype(np.int32)


class FocusRenderer:
    """Renders the 84x84 focus window around the tip from precomputed lumen edges."""

    def __init__(self, mask: np.ndarray, config: EnvConfig | None = None) -> None:
        self.config = cfg = config or EnvConfig()
        mask = np.asarray(mask)
        if mask.ndim != 2 or not mask.any():
            raise ValueError("FocusRenderer needs a non-empty 2D lumen mask")
        self.height, self.width = mask.shape
        self.size = cfg.obs_size
        self.half = cfg.obs_size // 2
        self.pad = cfg.obs_size
        p = self.pad
        # cv2 draws a thickness-t line 2*(t//2)+1 px wide: thickness 2 gives the 3 px wire.
        self._thickness = max(1, cfg.wire_width_px - 1)
        # Outside the phantom image the window shows black padding.
        self.edges = np.zeros((self.height + 2 * p, self.width + 2 * p), dtype=np.uint8)
        self.edges[p : p + self.height, p : p + self.width][lumen_edges(mask)] = cfg.edge_value

    def origin(self, tip_px) -> tuple[int, int]:
        """Top-left pixel (x0, y0) of the window whose pixel (half, half) holds the tip."""
        x0 = int(round(float(tip_px[0]))) - self.half
        y0 = int(round(float(tip_px[1]))) - self.half
        x0 = min(max(x0, -self.pad), self.width + self.pad - self.size)
        y0 = min(max(y0, -self.pad), self.height + self.pad - self.size)
        return x0, y0

    def frame(self, wire_px: np.ndarray, tip_px, discs_px: np.ndarray | None = None) -> np.ndarray:
        """One uint8 (size, size) frame: edges, subgoal/goal discs, then the wire polyline on top."""
        cfg = self.config
        x0, y0 = self.origin(tip_px)
        p, s = self.pad, self.size
        out = self.edges[y0 + p : y0 + p + s, x0 + p : x0 + p + s].copy()
        off = np.array([x0, y0], dtype=np.float64)
        if discs_px is not None and len(discs_px):
            local = np.asarray(discs_px, dtype=np.float64).reshape(-1, 2) - off
            r = cfg.disc_radius_px
            inside = np.all((local > -r - 1) & (local < s + r + 1), axis=1)
            for c in _fixed(local[inside]):
                cv2.circle(out, (int(c[0]), int(c[1])), r * _ONE, cfg.disc_grey, -1, cv2.LINE_8, _SHIFT)
        pts = np.asarray(wire_px, dtype=np.float64).reshape(-1, 2)
        if cfg.drawn_nodes:
            pts = pts[-cfg.drawn_nodes :]
        if len(pts) >= 2 and cfg.wire_width_px > 0:
            cv2.polylines(out, [_fixed(pts - off)], False, cfg.wire_grey, self._thickness, cv2.LINE_8, _SHIFT)
        return out


# Colours of the whole-phantom view (RGB): a red-filled acrylic phantom on a light table.
_BG = (236, 236, 232)
_LUMEN = (214, 120, 120)
_EDGE = (120, 40, 40)
_CATHETER = (150, 150, 150)
_WIRE = (20, 20, 20)
_TIP = (30, 90, 230)
_GOAL = (20, 170, 40)
_SUBGOAL = (240, 200, 0)
_REACHED = (170, 170, 170)
_TERMINAL = (220, 0, 0)
_TRACE = (30, 120, 230)


class OverviewRenderer:
    """Whole-phantom RGB view (rgb_array render mode) for people and videos."""

    def __init__(self, mask: np.ndarray, catheter_path_px: np.ndarray | None = None, scale: int | None = None) -> None:
        mask = np.asarray(mask, dtype=bool)
        h, w = mask.shape
        self.scale = int(scale or max(1, int(round(640 / max(h, w)))))
        base = np.empty((h, w, 3), dtype=np.uint8)
        base[:] = _BG
        base[mask] = _LUMEN
        base[lumen_edges(mask)] = _EDGE
        if self.scale > 1:
            base = cv2.resize(base, (w * self.scale, h * self.scale), interpolation=cv2.INTER_NEAREST)
        if catheter_path_px is not None and len(catheter_path_px) >= 2:
            cv2.polylines(base, [self._pts(catheter_path_px)], False, _CATHETER, 2 * self.scale, cv2.LINE_AA, _SHIFT)
        self.base = base

    def _pts(self, pts) -> np.ndarray:
        return _fixed((np.asarray(pts, dtype=np.float64).reshape(-1, 2) + 0.5) * self.scale - 0.5)

    def _disc(self, img, c, r, colour, filled=True) -> None:
        (x, y), = self._pts(np.asarray(c).reshape(1, 2))
        cv2.circle(img, (int(x), int(y)), int(r * self.scale * _ONE), colour, -1 if filled else max(1, self.scale), cv2.LINE_AA, _SHIFT)

    def frame(
        self,
        wire_px: np.ndarray,
        tip_px,
        goal_px=None,
        goal_radius_px: float = 4.0,
        subgoals_px: np.ndarray | None = None,
        reached: np.ndarray | None = None,
        subgoal_radius_px: float = 4.0,
        terminals_px: np.ndarray | None = None,
        terminal_radius_px: float = 4.0,
        trace_px: np.ndarray | None = None,
        text: str = "",
    ) -> np.ndarray:
        """RGB image of the phantom with terminals, subgoals (reached ones greyed), goal, tip trace, wire and tip."""
        img = self.base.copy()
        for c in np.asarray(terminals_px if terminals_px is not None else np.zeros((0, 2))).reshape(-1, 2):
            self._disc(img, c, terminal_radius_px, _TERMINAL)
        sg = np.asarray(subgoals_px if subgoals_px is not None else np.zeros((0, 2))).reshape(-1, 2)
        done = np.zeros(len(sg), bool) if reached is None else np.asarray(reached, bool)
        for c, r in zip(sg, done):
            self._disc(img, c, subgoal_radius_px, _REACHED if r else _SUBGOAL, filled=not r)
        if goal_px is not None:
            self._disc(img, goal_px, goal_radius_px, _GOAL)
        if trace_px is not None and len(trace_px) >= 2:
            cv2.polylines(img, [self._pts(trace_px)], False, _TRACE, max(1, self.scale), cv2.LINE_AA, _SHIFT)
        if len(wire_px) >= 2:
            cv2.polylines(img, [self._pts(wire_px)], False, _WIRE, max(2, self.scale + 1), cv2.LINE_AA, _SHIFT)
        self._disc(img, tip_px, 2.0, _TIP)
        if text:
            cv2.putText(img, text, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
        return img


_TRACE_COLOURS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (148, 103, 189), (214, 39, 40), (140, 86, 75),
                  (227, 119, 194), (23, 190, 207)]


def path_picture(env: Any, episodes: list[EpisodeRecord], wires_px: list[np.ndarray], scale: int = 2) -> np.ndarray:
    """RGB picture of the phantom (a GuidewireEnv's) with each episode's tip path and final wire
    (`wires_px`, one per episode) in its own colour, goals as rings, terminal signals in red, and a
    legend panel on the right."""
    ov = OverviewRenderer(env.phantom.mask, env.phantom.catheter_path_px, scale=scale)
    img = ov.base.copy()
    for k, (ep, wire_px) in enumerate(zip(episodes, wires_px)):
        colour = _TRACE_COLOURS[k % len(_TRACE_COLOURS)]
        spec = env.specs.get(ep.target)
        if spec is not None:
            for c in spec.terminals_px:
                ov._disc(img, c, spec.terminal_radius_px, (220, 0, 0))
            ov._disc(img, spec.goal_px, spec.goal_radius_px, colour, filled=False)
        if wire_px is not None:
            cv2.polylines(img, [ov._pts(wire_px)], False, tuple(int(0.55 * c) for c in colour), 2 * scale, cv2.LINE_AA, 4)
        trace = np.asarray(ep.tip_px, dtype=np.float64)
        if len(trace) >= 2:
            cv2.polylines(img, [ov._pts(trace)], False, colour, max(1, scale), cv2.LINE_AA, 4)
        ov._disc(img, trace[-1], 2.5, colour)
    labels = [f"{ep.target}: {'reached' if ep.success else ep.info.get('terminal_reason', '') or 'not reached'}, {ep.steps} steps"
              for ep in episodes]
    width = max([cv2.getTextSize(t, cv2.FONT_HERSHEY_SIMPLEX, 0.5, 1)[0][0] for t in labels] + [250]) + 64
    panel = np.full((img.shape[0], width, 3), 255, np.uint8)
    cv2.putText(panel, f"{env.phantom.id}: scripted expert", (12, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 1, cv2.LINE_AA)
    for k, label in enumerate(labels):
        colour = _TRACE_COLOURS[k % len(_TRACE_COLOURS)]
        y = 62 + 26 * k
        cv2.line(panel, (12, y - 5), (40, y - 5), colour, 3, cv2.LINE_AA)
        cv2.putText(panel, label, (48, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    y = 62 + 26 * len(episodes) + 10
    for text, colour in (("tip path (thin), final wire (thick)", (90, 90, 90)), ("goal: ring", (90, 90, 90)), ("terminal signal", (220, 0, 0))):
        cv2.putText(panel, text, (12, y), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA)
        y += 22
    return np.concatenate([img, panel], axis=1)
