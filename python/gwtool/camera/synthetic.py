"""Photo-like camera frames of a phantom with the wire drawn in: the virtual robot's camera and the tracker's test bed.

A camera looks at the phantom plate from a slightly rotated, tilted pose (a homography from phantom
pixels to camera pixels). Each frame is the phantom's photograph seen through that pose, the catheter
(a translucent 6 Fr tube along the phantom's catheter path), the wire as a shaded cylinder (dark,
tinted by the dye it lies in, a specular stripe, a soft shadow), glare spots, blur, light flicker and
sensor noise. The ground truth (the wire's last node) is known exactly, so tip errors can be measured.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from gwtool.camera.registration import reference_image

_SS = 4  # supersampling of the wire and catheter drawing (0.25 px steps)
_SHIFT = 3  # fixed-point bits of cv2 drawing coordinates
_NOISE_PAD = 97  # the noise field is this much larger than a frame (offsets per frame)


@dataclass(frozen=True)
class CameraPose:
    """Where the camera sits over the phantom: frame size, scale (camera px per phantom px), roll, keystone."""

    width_px: int = 640
    height_px: int = 480
    scale: float | None = None  # None: fit the phantom image into the frame with `margin`
    margin: float = 0.14  # fraction of the frame left around the phantom (the catheter shows there)
    rotation_deg: float = 4.0
    keystone: float = 0.05  # perspective tilt: the far edge appears this fraction narrower
    shift_px: tuple[float, float] = (0.0, 0.0)

    def homography(self, phantom_size: tuple[int, int]) -> np.ndarray:
        """3x3 map from phantom image px (x, y) to camera px."""
        w, h = phantom_size
        s = self.scale or (1.0 - self.margin) * min(self.width_px / w, self.height_px / h)
        src = np.array([[0, 0], [w, 0], [w, h], [0, h]], np.float64) - [w / 2, h / 2]
        dst = src * s
        # Keystone: the top edge (far from a camera tilted towards the bottom) is narrower.
        dst[:2, 0] *= 1.0 - self.keystone
        a = np.radians(self.rotation_deg)
        rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        dst = dst @ rot.T + [self.width_px / 2 + self.shift_px[0], self.height_px / 2 + self.shift_px[1]]
        src = src + [w / 2, h / 2]
        return cv2.getPerspectiveTransform(src.astype(np.float32), dst.astype(np.float32)).astype(np.float64)


@dataclass(frozen=True)
class Glare:
    """A specular highlight at a phantom pixel: Gaussian of `radius_px` (phantom px) and peak `strength` (0..1)."""

    x_px: float
    y_px: float
    radius_px: float = 6.0
    strength: float = 0.6


@dataclass(frozen=True)
class FrameStyle:
    """Appearance of the wire, catheter and sensor (defaults: a dim lab camera, JPEG-like noise level)."""

    wire_rgb: tuple[float, float, float] = (0.16, 0.16, 0.17)  # the wire's dark coating (BGR order as drawn)
    highlight: float = 0.45  # brightness of the specular stripe
    shadow: float = 0.3  # darkening under the wire's soft shadow
    catheter: bool = True
    catheter_rgb: tuple[float, float, float] = (0.80, 0.82, 0.84)
    catheter_alpha: float = 0.55
    catheter_outer_mm: float = 2.0  # 6 Fr
    catheter_extend_mm: float = 0.0  # the catheter tip pushed this far into the ostium
    glare: tuple[Glare, ...] = ()
    random_glare: int = 0  # extra glare spots at random places each frame
    flicker: float = 0.02  # sd of the frame's overall gain
    blur_px: float = 0.7
    noise_sigma: float = 0.02
    bench_rgb: tuple[float, float, float] = (0.22, 0.22, 0.24)


@dataclass
class SyntheticCamera:
    """Renders frames of `phantom` with a wire polyline (phantom px) through `pose` in `style`."""

    phantom: object
    pose: CameraPose = field(default_factory=CameraPose)
    style: FrameStyle = field(default_factory=FrameStyle)

    def __post_init__(self) -> None:
        ph = self.phantom
        h, w = np.asarray(ph.mask).shape
        self.phantom_size = (w, h)
        self.H = self.pose.homography((w, h))
        self.size = (self.pose.width_px, self.pose.height_px)
        photo = reference_image(ph).astype(np.float32) / 255.0
        self.base = cv2.warpPerspective(photo, self.H, self.size, flags=cv2.INTER_LINEAR,
                                        borderMode=cv2.BORDER_CONSTANT, borderValue=self.style.bench_rgb)
        self._catheter_px = self._catheter_path()
        self._catheter_layer = self._catheter()
        rng = np.random.default_rng(12345)
        h, w = self.size[1], self.size[0]
        self._noise = np.round(255.0 * self.style.noise_sigma *
                               rng.standard_normal((h + _NOISE_PAD, w + _NOISE_PAD, 3))).astype(np.int16)

    def _catheter_path(self) -> np.ndarray:
        ph, st = self.phantom, self.style
        path = np.asarray(ph.catheter_path_px, np.float64).reshape(-1, 2)
        if st.catheter_extend_mm > 0:
            d = np.asarray(ph.entry_direction, np.float64)
            path = np.vstack([path, path[-1] + d / np.linalg.norm(d) * st.catheter_extend_mm / float(ph.mm_per_px)])
        return path

    def to_camera(self, points_px) -> np.ndarray:
        """Camera px (k, 2) of phantom px (k, 2)."""
        p = np.asarray(points_px, np.float64).reshape(-1, 1, 2)
        return cv2.perspectiveTransform(p, self.H).reshape(-1, 2)

    def local_scale(self, points_px) -> np.ndarray:
        """Camera px per phantom px at each point (square root of the homography's Jacobian determinant)."""
        p = np.asarray(points_px, np.float64).reshape(-1, 2)
        c, cx, cy = self.to_camera(p), self.to_camera(p + [1.0, 0.0]), self.to_camera(p + [0.0, 1.0])
        jx, jy = cx - c, cy - c
        return np.sqrt(np.abs(jx[:, 0] * jy[:, 1] - jx[:, 1] * jy[:, 0]))

    def render(self, wire_px, radius_px, seed: int = 0, glare: tuple[Glare, ...] = ()) -> np.ndarray:
        """A BGR uint8 frame with the wire (nodes (n, 2) phantom px; radius per edge (n-1,) or scalar, phantom px);
        `glare` adds highlights to the style's own."""
        st = self.style
        rng = np.random.default_rng(seed)
        wire_px = np.asarray(wire_px, np.float64).reshape(-1, 2)
        radius = np.broadcast_to(np.asarray(radius_px, np.float64), (max(len(wire_px) - 1, 1),))
        img = self.base.copy()
        cam = self.to_camera(wire_px)
        mid = 0.5 * (wire_px[1:] + wire_px[:-1]) if len(wire_px) > 1 else wire_px
        r_cam = radius * self.local_scale(mid)
        r_mean = float(np.mean(r_cam)) if len(r_cam) else 1.0
        if len(cam) >= 2:
            # The wire ends at its last node: its rounded end's apex, so the last segment stops a radius short.
            d = cam[-1] - cam[-2]
            n = float(np.hypot(*d))
            if n > 1e-9:
                cam = cam.copy()
                cam[-1] = cam[-1] - d / n * min(r_cam[-1], 0.9 * n)
        box = self._box(np.vstack([cam, cam + [1.2 * r_mean, 1.6 * r_mean]]), float(r_cam.max()) + 4 * r_mean + 4)
        if box is not None:
            # Soft shadow, then the shaded cylinder: dark coat tinted by the dye around it, a specular stripe
            # offset towards the light (upper left); everything else is drawn over it.
            x0, y0, x1, y1 = box
            sub = img[y0:y1, x0:x1]
            shadow = self._coverage(cam + [1.2 * r_mean, 1.6 * r_mean], r_cam, box, blur=1.2 * r_mean)
            sub *= (1.0 - st.shadow * shadow)[..., None]
            cov = self._coverage(cam, r_cam, box)[..., None]
            core = self._coverage(cam - [0.35 * r_mean, 0.35 * r_mean], 0.3 * r_cam, box)[..., None] * cov
            tint = 0.55 + 0.45 * cv2.GaussianBlur(sub, (0, 0), 2.0)
            wire = np.asarray(st.wire_rgb, np.float32) * tint
            wire = wire * (1 - core) + st.highlight * core
            img[y0:y1, x0:x1] = sub * (1 - cov) + wire * cov
        if self._catheter_layer is not None:
            (x0, y0, x1, y1), alpha, colour = self._catheter_layer
            sub = img[y0:y1, x0:x1]
            img[y0:y1, x0:x1] = sub * (1 - alpha) + colour * alpha
        spots = list(st.glare) + list(glare) + [Glare(*rng.uniform(0, self.phantom_size), rng.uniform(3, 8), rng.uniform(0.3, 0.7))
                                  for _ in range(st.random_glare)]
        for g in spots:
            (gx, gy), = self.to_camera([[g.x_px, g.y_px]])
            self._add_gauss(img, gx, gy, g.radius_px * self.local_scale([[g.x_px, g.y_px]])[0], g.strength)
        # Light (with the frame's flicker) -> 8-bit optics blur -> sensor noise added after the optics: a window of
        # a larger precomputed noise field at a random offset per frame (fresh deviates per frame cost more than
        # the rest of the rendering).
        gain = 255.0 * (1.0 + st.flicker * float(rng.standard_normal()))
        out = cv2.convertScaleAbs(img, alpha=gain, beta=0.5)
        if st.blur_px > 0:
            out = cv2.GaussianBlur(out, (0, 0), st.blur_px)
        h, w = out.shape[:2]
        dy, dx = (int(v) for v in rng.integers(0, _NOISE_PAD, 2))
        noisy = cv2.add(out, self._noise[dy:dy + h, dx:dx + w], dtype=cv2.CV_16S)
        return cv2.convertScaleAbs(noisy)  # saturates to 0..255

    def _catheter(self):
        """Static catheter layer (box, alpha, colour): a translucent tube with darker walls."""
        st = self.style
        if not st.catheter or len(self._catheter_px) < 2:
            return None
        cpath = self.to_camera(self._catheter_px)
        rc = 0.5 * st.catheter_outer_mm / float(self.phantom.mm_per_px) * self.local_scale(self._catheter_px[-1:])[0]
        box = self._box(cpath, rc + 3)
        if box is None:
            return None
        ccov = self._coverage(cpath, np.full(len(cpath) - 1, rc), box)
        inner = self._coverage(cpath, np.full(len(cpath) - 1, max(rc - 1.5, 0.5)), box)
        alpha = (st.catheter_alpha * inner + 0.85 * (ccov - inner))[..., None]
        colour = np.asarray(st.catheter_rgb, np.float32) * (1 - 0.5 * (ccov - inner))[..., None]
        return box, alpha.astype(np.float32), colour.astype(np.float32)

    def _box(self, pts: np.ndarray, pad: float) -> tuple[int, int, int, int] | None:
        """Integer bounds (x0, y0, x1, y1) of points padded by `pad`, clipped to the frame; None if outside."""
        w, h = self.size
        pts = np.asarray(pts, np.float64).reshape(-1, 2)
        x0, y0 = np.floor(np.maximum(pts.min(axis=0) - pad, 0)).astype(int)
        x1, y1 = np.ceil(np.minimum(pts.max(axis=0) + pad, [w, h])).astype(int)
        return None if x1 <= x0 or y1 <= y0 else (int(x0), int(y0), int(x1), int(y1))

    def _coverage(self, cam_pts: np.ndarray, radius: np.ndarray, box, blur: float = 0.0) -> np.ndarray:
        """Area fraction (y1-y0, x1-x0) float32 inside `box` covered by round-capped segments (camera px radii)."""
        x0, y0, x1, y1 = box
        pts = np.asarray(cam_pts, np.float64).reshape(-1, 2)
        radius = np.broadcast_to(np.asarray(radius, np.float64), (max(len(pts) - 1, 1),))
        ss = np.zeros(((y1 - y0) * _SS, (x1 - x0) * _SS), np.uint8)
        fixed = np.round(((pts - [x0, y0]) * _SS + (_SS - 1) / 2) * (1 << _SHIFT))
        fixed = np.clip(fixed, -(1 << 27), 1 << 27).astype(np.int32)
        if len(pts) == 1:
            cv2.circle(ss, tuple(int(v) for v in fixed[0]), int(radius[0] * _SS * (1 << _SHIFT)), 255, -1, cv2.LINE_8, _SHIFT)
        # cv2 draws a thickness-t line 2*(t//2)+1 px wide: pick t for a width of 2 r; one polyline per run of
        # segments with the same thickness.
        t = np.maximum(1, 2 * np.round((2 * radius[: len(pts) - 1] * _SS - 1) / 2).astype(np.int64))
        starts = np.flatnonzero(np.r_[True, t[1:] != t[:-1]])
        for a, b in zip(starts, np.r_[starts[1:], len(t)]):
            cv2.polylines(ss, [fixed[a: b + 1]], False, 255, int(t[a]), cv2.LINE_8, _SHIFT)
        small = cv2.resize(ss, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA).astype(np.float32) * (1 / 255.0)
        if blur > 0:
            small = cv2.GaussianBlur(small, (0, 0), blur)
        return small

    def _add_gauss(self, img: np.ndarray, x: float, y: float, sigma: float, strength: float) -> None:
        h, w = img.shape[:2]
        r = int(3 * sigma) + 1
        xa, xb, ya, yb = max(int(x) - r, 0), min(int(x) + r + 1, w), max(int(y) - r, 0), min(int(y) + r + 1, h)
        if xb <= xa or yb <= ya:
            return
        yy, xx = np.mgrid[ya:yb, xa:xb]
        img[ya:yb, xa:xb] += (strength * np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * sigma**2)))[..., None].astype(np.float32)
