"""The camera tip tracker: segment the wire in a frame, follow it from the ostium to its free end, report the tip.

Per frame (paper "State": the real system drew its state from segmentation):
1. resample the frame onto the phantom's image grid through the registration;
2. wire-ness = relative darkening of the brightest channel against a background frame taken with the
   wire retracted into the catheter (after each RESET), with the frame's overall gain divided out:
   the wire is dark in every channel, so it darkens whatever the dye colour, the vessel width or the
   uneven light; glare (light added over the wire and its surround alike) is estimated by a closing wider
   than the wire and taken off first; the background follows slow light changes away from the wire;
3. keep darkening above a robust noise threshold (median + k x 1.4826 MAD over the lumen, at least
   `min_darkening`) inside the lumen mask (slightly dilated) minus the catheter's footprint, open away specks;
4. follow the wire from the ostium: geodesic distance inside the wire mask, dilated by `gap_px` so
   glare or blur gaps are bridged (scikit-image MCP), seeded at wire pixels near the phantom's entry;
   the catheter outside the lumen and unconnected clutter never enter;
5. the free end is where the geodesic distance is largest (even when the wire has folded back); the tip
   is found sub-pixel along the wire's last direction where the darkening falls to half the shaft's;
   the wire polyline is the centroid of each `step_px` of geodesic distance, ending at the tip;
6. no wire in the lumen right after a reset (or next to the ostium) means the tip is at the ostium (a tip
   pulled back into the catheter cannot be seen and is reported there too);
   a tracker deadband holds the reported tip until it has moved more than `deadband_px` (issue 13 logs
   it); the tracker reports a loss when the wire disappears elsewhere or the tip jumps implausibly far.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.ndimage import map_coordinates
from skimage.graph import MCP_Geometric

from gwtool.camera.registration import Registration


class TrackerConfig(BaseModel):
    """Tip tracker settings (pixels are phantom image px)."""

    model_config = ConfigDict(extra="forbid")

    wire_diameter_mm: float = Field(0.89, gt=0, description="guidewire outer diameter (0.035 in)")
    threshold_sigma: float = Field(6.0, gt=0, description="darkening threshold in robust noise sd above the median")
    min_darkening: float = Field(0.22, gt=0, lt=1, description="the threshold never goes below this relative darkening")
    glare_excess: float = Field(0.15, gt=0, description="glare this bright (relative) may hide the wire: passable")
    background_rate: float = Field(0.05, ge=0, le=1, description="per frame, away from the wire (slow light changes)")
    lumen_margin_px: int = Field(2, ge=0, description="wire searched inside the lumen dilated by this")
    catheter_outer_mm: float = Field(2.0, ge=0, description="guiding catheter outer diameter (6 Fr); its footprint is skipped")
    speck_px: int = Field(2, ge=1, description="specks narrower than this are noise (morphological opening)")
    gap_px: int = Field(3, ge=0, description="gaps along the wire up to about twice this are bridged")
    entry_radius_px: float = Field(14.0, gt=0, description="the wire must pass within this of the ostium")
    step_px: float = Field(3.0, gt=0, description="spacing of the reported wire polyline")
    max_jump_px: float = Field(40.0, gt=0, description="a tip farther than this from the last one is a loss")
    deadband_px: float = Field(1.0, ge=0, description="the reported tip moves only when it moved more than this")
    fold_angle_deg: float = Field(120.0, gt=0, le=180, description="folded: a tangent this far from the tip's")
    fold_window_px: float = Field(40.0, gt=0, description="... within this arc length from the tip")


@dataclass(frozen=True)
class Track:
    """One frame's result: ok, the reported tip, the raw tip, the wire polyline (entry side first) and flags."""

    ok: bool
    tip_px: np.ndarray  # (2,) reported (deadband applied); NaN when lost
    raw_tip_px: np.ndarray  # (2,) this frame's estimate
    wire_px: np.ndarray  # (k, 2) from the ostium to the tip (without the catheter path)
    folded: bool = False
    reason: str = ""  # why ok is False


class TipTracker:
    """Tracks the wire's tip in camera frames of one phantom through one registration."""

    def __init__(self, phantom, registration: Registration, config: TrackerConfig | None = None) -> None:
        self.config = cfg = config or TrackerConfig()
        self.phantom = phantom
        self.registration = registration
        mask = np.asarray(phantom.mask, dtype=bool)
        self.shape = mask.shape
        self.width_px = cfg.wire_diameter_mm / float(_mm_per_px(phantom))
        grow = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * cfg.lumen_margin_px + 1,) * 2)
        self._gap = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * cfg.gap_px + 1,) * 2) if cfg.gap_px else None
        self.entry_px = np.asarray(phantom.entry_px, np.float64)
        self.catheter_px = np.asarray(phantom.catheter_path_px, np.float64).reshape(-1, 2)
        # The wire inside the catheter is not the free wire: the catheter's footprint (up to its tip at the
        # ostium, no further) is left out of the search.
        self.catheter_mask = self._catheter_footprint(0.5 * cfg.catheter_outer_mm / float(_mm_per_px(phantom)))
        self.region = (cv2.dilate(mask.astype(np.uint8), grow) > 0) & ~self.catheter_mask
        # Robust statistics (medians) over every 4th lumen pixel: the same numbers at a quarter of the cost.
        self._sample = np.flatnonzero(self.region.ravel())[::4]
        self._region_u8 = self.region.astype(np.uint8) * 255
        k = int(2 * round(1.5 * self.width_px) + 1)
        self._glare = np.ones((k, k), np.uint8)  # a square: OpenCV runs it separably (rows, then columns)
        self._speck = np.ones((cfg.speck_px, cfg.speck_px), np.uint8)
        self._speck3 = np.ones((cfg.speck_px + 2, cfg.speck_px + 2), np.uint8)
        self._near = np.ones((int(4 * self.width_px) | 1,) * 2, np.uint8)
        self._last: np.ndarray | None = None  # last reported tip
        self.background: np.ndarray | None = None

    def _catheter_footprint(self, radius_px: float) -> np.ndarray:
        """Pixels covered by the catheter, whose rounded end stops at the ostium (bool, phantom grid)."""
        out = np.zeros(self.shape, np.uint8)
        path = self.catheter_px.copy()
        if len(path) < 2 or radius_px <= 0:
            return out > 0
        d = path[-1] - path[-2]
        path[-1] = path[-1] - d / max(np.hypot(*d), 1e-9) * min(radius_px, 0.9 * np.hypot(*d))
        pts = np.round(np.clip(path, -1e5, 1e5) * 16).astype(np.int32)
        cv2.polylines(out, [pts], False, 1, max(1, int(round(2 * radius_px))), cv2.LINE_8, 4)
        return out > 0

    def reset(self, background: np.ndarray | None = None) -> None:
        """A new episode: forget the tip; `background` is a frame with the wire retracted into the catheter."""
        self._last = None
        if background is not None:
            self.background = self._brightness(background)

    # -- the steps -------------------------------------------------------------------------------------
    def _brightness(self, frame: np.ndarray) -> np.ndarray:
        """Brightest channel of the registered frame (float32, phantom grid), lightly smoothed against noise."""
        if frame.ndim == 3:
            b, g, r = cv2.split(frame[..., :3])
            frame = cv2.max(cv2.max(b, g), r)
        v = self.registration.warp(frame).astype(np.float32)
        return cv2.GaussianBlur(v, (0, 0), 0.7) + 1.0

    def response(self, frame: np.ndarray) -> np.ndarray:
        """Relative darkening (float32, phantom grid) of `frame` against the background, gain divided out."""
        v = self._brightness(frame)
        if self.background is None:
            self.background = v  # without a reset frame the first frame is the background
        ratio = cv2.divide(v, self.background)
        gain = max(float(np.median(ratio.ravel()[self._sample])), 1e-6)
        self._frame_v = v
        # Glare adds light over the wire as over its surround: a closing wider than the wire fills the wire's
        # dip with the surround's level, and whatever of that stands above the frame's gain is the glare,
        # taken off before the darkening is measured.
        excess = cv2.max(cv2.subtract(cv2.morphologyEx(ratio, cv2.MORPH_CLOSE, self._glare), gain), 0.0)
        # Where glare is strong or the sensor saturates the wire may be invisible: passable when following it.
        self._hidden = cv2.bitwise_or(cv2.compare(excess, self.config.glare_excess, cv2.CMP_GT),
                                      cv2.compare(v, 250.0, cv2.CMP_GE))
        return cv2.addWeighted(ratio, -1.0 / gain, excess, 1.0 / gain, 1.0)  # 1 - (ratio - excess) / gain

    def segment(self, response: np.ndarray) -> np.ndarray:
        """Wire mask (uint8 0/1): darkening above the robust threshold inside the lumen, specks removed."""
        cfg = self.config
        vals = response.ravel()[self._sample]
        med = float(np.median(vals))
        mad = float(np.median(np.abs(vals - med)))
        sd = 1.4826 * mad
        thr = max(cfg.min_darkening, med + cfg.threshold_sigma * sd)
        # Hysteresis: weaker darkening counts where it touches the strong wire (a faint, blurred or glared end).
        low = max(0.5 * cfg.min_darkening, med + 0.5 * cfg.threshold_sigma * sd)
        weak = cv2.bitwise_and(cv2.compare(response, low, cv2.CMP_GT), self._region_u8)
        n, labels = cv2.connectedComponents(weak, connectivity=8)
        strong = cv2.bitwise_and(cv2.compare(response, thr, cv2.CMP_GT), weak)
        keep = np.zeros(n, np.uint8)
        keep[np.unique(labels[strong > 0])] = 1
        keep[0] = 0
        wire = keep[labels]
        # Opening removes specks; growing what survives back into the raw mask keeps the wire's thin end cap.
        core = cv2.dilate(cv2.morphologyEx(wire, cv2.MORPH_OPEN, self._speck), self._speck3)
        return cv2.bitwise_and(wire, core)

    def _follow_light(self, wire: np.ndarray) -> None:
        """Blend the frame into the background away from the wire (slow light changes, not the wire)."""
        rate = self.config.background_rate
        if rate <= 0:
            return
        away = 1 - cv2.dilate(wire, self._near)
        cv2.accumulateWeighted(self._frame_v, self.background, rate, mask=away)

    def track(self, frame: np.ndarray) -> Track:
        """Find the wire and its tip in one camera frame (BGR or grey)."""
        cfg = self.config
        resp = self.response(frame)
        wire = self.segment(resp)
        self._follow_light(wire)
        bx, by, bw, bh = cv2.boundingRect(wire)
        if bw == 0:
            return self._at_ostium("no wire in the lumen")
        # Work in the wire's bounding box (plus the gap) to keep the geodesic search small.
        pad = cfg.gap_px + 2
        x0, y0 = max(bx - pad, 0), max(by - pad, 0)
        x1, y1 = min(bx + bw + pad, self.shape[1]), min(by + bh + pad, self.shape[0])
        sub = wire[y0:y1, x0:x1]
        ys, xs = np.nonzero(sub)
        xs, ys = xs + x0, ys + y0
        bridged = cv2.dilate(sub, self._gap) if self._gap is not None else sub
        r2 = (xs - self.entry_px[0]) ** 2 + (ys - self.entry_px[1]) ** 2
        if r2.min() > cfg.entry_radius_px**2:
            return self._at_ostium("no wire leaves the ostium")
        # Seeds: the wire pixels closest to the ostium, where the wire leaves the catheter.
        near = np.sqrt(r2) <= np.sqrt(r2.min()) + 1.5
        seeds = np.stack([ys[near] - y0, xs[near] - x0], axis=1)
        passable = (bridged > 0) | ((self._hidden[y0:y1, x0:x1] > 0) & self.region[y0:y1, x0:x1])
        costs = np.where(passable, 1.0, np.inf)
        dist, _ = MCP_Geometric(costs, fully_connected=True).find_costs(seeds.tolist())
        on = sub > 0
        d = np.where(on & np.isfinite(dist), dist, -1.0)
        dmax = float(d.max())
        if dmax < 0:
            return self._at_ostium("no wire leaves the ostium")
        w = max(self.width_px, 1.0)
        end = d >= dmax - w
        ey, ex = np.nonzero(end)
        weight = np.maximum(resp[y0:y1, x0:x1][end].astype(np.float64), 1e-6)
        coarse = np.array([np.average(ex, weights=weight) + x0, np.average(ey, weights=weight) + y0])
        wire_px = self._polyline(d, x0, y0, coarse)
        raw = self._wire_end(resp, wire_px)
        wire_px[-1] = raw
        if self._last is not None and np.hypot(*(raw - self._last)) > cfg.max_jump_px:
            return self._lost(f"tip jumped {np.hypot(*(raw - self._last)):.0f} px (> {cfg.max_jump_px:g})", raw)
        if self._last is None or np.hypot(*(raw - self._last)) > cfg.deadband_px:
            self._last = raw
        tip = self._last.copy()
        wire_px[-1] = tip
        return Track(True, tip, raw, wire_px, folded=self._folded(wire_px))

    def _wire_end(self, resp: np.ndarray, wire_px: np.ndarray) -> np.ndarray:
        """Sub-pixel wire end: along the wire's last direction, where the darkening falls to half the shaft's.

        The visible end of the wire is its tip; the half level is where a blurred edge lies whatever the
        blur, so the estimate does not depend on the segmentation threshold.
        """
        w = max(self.width_px, 1.0)
        coarse = wire_px[-1]
        back = wire_px[np.linalg.norm(wire_px - coarse, axis=1) >= 2.0 * w]
        if len(back) == 0:
            return coarse
        u = coarse - back[-1]
        u /= np.linalg.norm(u)
        n = np.array([-u[1], u[0]])
        s = np.arange(-3.0 * w, 2.5 * w, 0.25)
        lateral = np.array([-0.25, 0.0, 0.25]) * w
        pts = coarse + s[:, None, None] * u + lateral[None, :, None] * n  # (S, 3, 2)
        prof = map_coordinates(resp, [pts[..., 1].ravel(), pts[..., 0].ravel()], order=1, mode="nearest")
        prof = prof.reshape(len(s), len(lateral)).mean(axis=1)
        level = float(np.median(prof[s <= -1.0 * w]))
        if not level > 0:
            return coarse
        above = prof >= 0.5 * level
        inside = np.flatnonzero(above & (s <= 0))
        if len(inside) == 0:
            return coarse
        k = inside[-1]
        while k + 1 < len(s) and above[k + 1]:
            k += 1
        if k + 1 >= len(s):
            return coarse
        # Linear interpolation of the half-level crossing between samples k and k+1.
        a, b = prof[k] - 0.5 * level, prof[k + 1] - 0.5 * level
        t = a / (a - b) if a != b else 0.0
        return coarse + (s[k] + t * (s[k + 1] - s[k])) * u

    def _polyline(self, d: np.ndarray, x0: int, y0: int, tip: np.ndarray) -> np.ndarray:
        """Centroids of the wire pixels per `step_px` of geodesic distance, ending at the tip."""
        ys, xs = np.nonzero(d >= 0)
        bins = (d[ys, xs] // self.config.step_px).astype(np.int64)
        count = np.bincount(bins)
        keep = count > 0
        cx = np.bincount(bins, weights=xs)[keep] / count[keep] + x0
        cy = np.bincount(bins, weights=ys)[keep] / count[keep] + y0
        pts = np.stack([cx, cy], axis=1)
        # The end cap's bins are replaced by the tip itself.
        pts = pts[np.linalg.norm(pts - tip, axis=1) > 0.5 * self.config.step_px]
        return np.vstack([pts, tip[None]])

    def _folded(self, wire_px: np.ndarray) -> bool:
        """The wire doubled back: a tangent within fold_window_px of the tip turns more than fold_angle_deg away."""
        cfg = self.config
        if len(wire_px) < 4:
            return False
        seg = np.diff(wire_px[::-1], axis=0)  # from the tip backwards
        length = np.linalg.norm(seg, axis=1)
        ok = length > 1e-9
        seg, length = seg[ok], length[ok]
        if len(seg) < 3:
            return False
        t = seg / length[:, None]
        s = np.cumsum(length)
        tip_t = t[0] if length[0] >= 2 else np.mean(t[:2], axis=0)
        inside = s <= cfg.fold_window_px
        cosang = t[inside] @ (tip_t / np.linalg.norm(tip_t))
        return bool(np.any(cosang < np.cos(np.radians(cfg.fold_angle_deg))))

    def _at_ostium(self, reason: str) -> Track:
        """No wire seen in the lumen: the tip is at the ostium if it was there (or unknown, after a reset), else lost."""
        if self._last is not None and np.hypot(*(self._last - self.entry_px)) > self.config.entry_radius_px:
            return self._lost(reason)
        self._last = self.entry_px.copy()
        return Track(True, self.entry_px.copy(), self.entry_px.copy(), self.entry_px[None].copy())

    def _lost(self, reason: str, raw: np.ndarray | None = None) -> Track:
        nan = np.full(2, np.nan)
        return Track(False, nan, nan if raw is None else raw, np.zeros((0, 2)), reason=reason)


def _mm_per_px(phantom) -> float:
    """Phantom image mm per px near the ostium (3D phantoms: the camera's scale at the entry)."""
    if getattr(phantom, "is_3d", False):
        return float(phantom.camera.mm_per_px_at(np.asarray(phantom.entry_mm, float)[None])[0])
    return float(phantom.mm_per_px)
