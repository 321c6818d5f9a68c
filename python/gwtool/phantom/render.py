"""Camera-photo-like rendering of a lumen: light plate, darker red dye-filled channels, uneven light, noise, clutter.

Used to produce the bundled phantoms' images, so that they are imported through the same
segmentation as a user's photograph of a PCI trainer, and by the tests to stress that segmentation.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass
class PhotoStyle:
    """Appearance of a rendered phantom photo (defaults: a dim, unevenly lit acrylic trainer)."""

    background_rgb: tuple[float, float, float] = (0.92, 0.90, 0.85)
    dye_rgb: tuple[float, float, float] = (0.62, 0.14, 0.16)
    light_falloff: float = 0.45  # fraction of brightness lost towards the far corner
    glare: float = 0.12  # additive soft highlight
    noise_sigma: float = 0.015
    blur_px: float = 0.8
    screw_holes: bool = True
    plate_edge: bool = True


def render_photo(coverage: np.ndarray, style: PhotoStyle | None = None, seed: int = 0) -> np.ndarray:
    """RGB uint8 image from a lumen coverage map (H, W) in [0, 1] (area fraction of lumen per pixel)."""
    st = style or PhotoStyle()
    rng = np.random.default_rng(seed)
    h, w = coverage.shape
    yy, xx = np.mgrid[0:h, 0:w] / max(h, w)
    # Deeper channel centre absorbs more dye (a round channel's chord is longest at its axis).
    core = cv2.GaussianBlur(coverage.astype(np.float32), (0, 0), 2.0)
    alpha = np.clip(coverage * (0.7 + 0.3 * np.clip(core * 1.3, 0, 1)), 0, 1)[..., None]
    bg = np.array(st.background_rgb, np.float32)
    texture = cv2.GaussianBlur(rng.normal(0, 1, (h, w)).astype(np.float32), (0, 0), 12.0)
    texture = 0.02 * texture / (texture.std() + 1e-9)
    img = (bg + texture[..., None]) * (1 - alpha) + np.array(st.dye_rgb, np.float32) * alpha
    if st.screw_holes:
        for cx, cy in ((0.94, 0.06), (0.06, 0.94), (0.94, 0.94)):
            c = (int(cx * w), int(cy * h))
            cv2.circle(img, c, max(4, w // 60), (0.25, 0.25, 0.27), -1, cv2.LINE_AA)
            cv2.circle(img, c, max(6, w // 45), (0.55, 0.55, 0.57), 2, cv2.LINE_AA)
    if st.plate_edge:
        cv2.line(img, (int(0.2 * w), h - 6), (int(0.8 * w), h - 5), (0.35, 0.33, 0.32), 2, cv2.LINE_AA)
    light = 1.0 - st.light_falloff * np.clip(0.6 * xx + 0.8 * yy, 0, 1.4) / 1.4
    light *= 1.0 + 0.15 * np.exp(-((xx - 0.3) ** 2 + (yy - 0.35) ** 2) / 0.08)
    img = img * light[..., None] + st.glare * np.exp(-((xx - 0.75) ** 2 + (yy - 0.2) ** 2) / 0.02)[..., None]
    if st.blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), st.blur_px)
    img = img + rng.normal(0, st.noise_sigma, img.shape)
    return (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)


def coverage_from_supersampled(mask_ss: np.ndarray, supersample: int) -> np.ndarray:
    """Area fraction of lumen per output pixel from a supersampled {0,1} mask."""
    h, w = mask_ss.shape[0] // supersample, mask_ss.shape[1] // supersample
    return mask_ss[: h * supersample, : w * supersample].reshape(h, supersample, w, supersample).mean(axis=(1, 3))


def render_variant(coverage: np.ndarray, kind: str, seed: int = 0) -> np.ndarray:
    """Test/demo renderings of one lumen: mask | photo | grey | inverted (bright vessels, 16 bit) | angiogram.

    `photo` is the colour camera look; `grey` the same in luminance with stronger vignetting and noise;
    `inverted` bright vessels on a dark, unevenly lit background as uint16; `angiogram` dark contrast-
    filled vessels on a noisy grey X-ray-like background.
    """
    rng = np.random.default_rng(seed)
    h, w = coverage.shape
    yy, xx = np.mgrid[0:h, 0:w] / max(h, w)
    if kind == "mask":
        return ((coverage >= 0.5) * 255).astype(np.uint8)
    if kind == "photo":
        return render_photo(coverage, seed=seed)
    if kind == "grey":
        rgb = render_photo(coverage, PhotoStyle(light_falloff=0.6, noise_sigma=0.03), seed=seed).astype(np.float32)
        return (rgb @ np.array([0.299, 0.587, 0.114], np.float32) + 0.5).astype(np.uint8)
    if kind == "inverted":
        light = 0.5 + 0.5 * np.exp(-((xx - 0.7) ** 2 + (yy - 0.6) ** 2) / 0.3)
        img = (0.08 + 0.55 * cv2.GaussianBlur(coverage.astype(np.float32), (0, 0), 0.8)) * light
        img = img + rng.normal(0, 0.02, img.shape)
        return (np.clip(img, 0, 1) * 65535 + 0.5).astype(np.uint16)
    if kind == "angiogram":
        bg = 0.6 + 0.15 * cv2.GaussianBlur(rng.normal(0, 1, (h, w)).astype(np.float32), (0, 0), 25.0) * 8
        img = bg * (1 - 0.45 * cv2.GaussianBlur(coverage.astype(np.float32), (0, 0), 1.0)) * (1 - 0.3 * xx)
        img = img + rng.normal(0, 0.04, img.shape)
        return (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)
    raise ValueError(f"unknown rendering kind {kind!r}")
