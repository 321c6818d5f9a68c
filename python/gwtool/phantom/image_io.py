"""Reading phantom images (PNG, JPEG, TIFF, BMP; grey or colour; 8 or 16 bit) with clear errors."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from gwtool.errors import GwtoolError

SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
MIN_SIDE_PX = 64
MAX_PIXELS = 50_000_000


def _header_size(path: Path) -> tuple[int, int] | None:
    """(width, height) from the file header without decoding the pixels, None if unknown."""
    try:
        Image.MAX_IMAGE_PIXELS = None
        with Image.open(path) as im:
            return im.size
    except Exception:
        return None


def read_image(path: str | Path) -> np.ndarray:
    """Image as float32 in [0, 1]: (H, W) grey or (H, W, 3) RGB; raises GwtoolError naming the file."""
    path = Path(path)
    if not path.is_file():
        raise GwtoolError("no such image file", path)
    if not os.access(path, os.R_OK):
        raise GwtoolError("cannot read the file (permission denied)", path)
    if path.suffix.lower() not in SUFFIXES:
        raise GwtoolError(f"unsupported image type {path.suffix!r} (use {', '.join(SUFFIXES)})", path)
    size = _header_size(path)
    if size is not None and size[0] * size[1] > MAX_PIXELS:
        raise GwtoolError(f"image is {size[0]}x{size[1]} px, over the {MAX_PIXELS // 1_000_000} megapixel limit", path)
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)  # our one-line error replaces its log
    try:
        # ANYDEPTH|ANYCOLOR keeps 16 bit and grey, and applies a camera's EXIF orientation.
        img = cv2.imread(str(path), cv2.IMREAD_ANYDEPTH | cv2.IMREAD_ANYCOLOR)
    finally:
        cv2.utils.logging.setLogLevel(level)
    if img is None or img.size == 0:
        raise GwtoolError("cannot decode the image (unreadable or corrupt file)", path)
    h, w = img.shape[:2]
    if min(h, w) < MIN_SIDE_PX:
        raise GwtoolError(f"image is {w}x{h} px, under the {MIN_SIDE_PX} px minimum side", path)
    if h * w > MAX_PIXELS:
        raise GwtoolError(f"image is {w}x{h} px, over the {MAX_PIXELS // 1_000_000} megapixel limit", path)
    if img.dtype == np.uint8:
        scale = 255.0
    elif img.dtype == np.uint16:
        scale = 65535.0
    elif np.issubdtype(img.dtype, np.floating):
        scale = max(float(np.nanmax(img)), 1e-12)
    else:
        scale = float(np.iinfo(img.dtype).max)
    out = np.nan_to_num(img.astype(np.float32) / scale, nan=0.0, posinf=1.0, neginf=0.0)
    if out.ndim == 3:
        if out.shape[2] == 4:
            out = out[..., :3]
        out = out[..., ::-1].copy() if out.shape[2] == 3 else out[..., 0]
        if out.ndim == 3 and np.allclose(out[..., 0], out[..., 1]) and np.allclose(out[..., 1], out[..., 2]):
            out = out[..., 0].copy()
    return out
