"""X-ray angiograms in DICOM (pydicom): one frame as a float image, and the pixel spacing from the tags.

The frame is the one asked for, or the frame of peak opacification: contrast-filled vessels are
dark, so it is the frame with the most fine dark detail (the black top-hat mass of a shrunk copy).
Spacing, most trusted first: PixelSpacing (calibrated in the patient), ImagerPixelSpacing over
EstimatedRadiographicMagnificationFactor, ImagerPixelSpacing * DistanceSourceToPatient /
DistanceSourceToDetector (the isocentre), ImagerPixelSpacing alone (at the detector: vessels look
larger by the magnification). Sizes are checked from the header before any pixel is decoded.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pydicom
from pydicom.errors import InvalidDicomError
from pydicom.pixels import apply_modality_lut, iter_pixels, pixel_array

from gwtool.errors import GwtoolError
from gwtool.phantom.image_io import MAX_PIXELS, MIN_SIDE_PX

MAX_FRAMES = 2000
PEAK_SIDE = 256  # frames are compared on copies of at most this size


@dataclass
class DicomFrame:
    """One frame in [0, 1] (H, W), its spacing in mm per px (None if the file has none), what was decided."""

    image: np.ndarray
    mm_per_px: float | None
    frame: int
    n_frames: int
    notes: list[str] = field(default_factory=list)


def _spacing(ds) -> tuple[float | None, str]:
    def pair(tag):
        v = ds.get(tag)
        try:
            a = [float(x) for x in v] if v is not None else []
        except (TypeError, ValueError):
            return None
        return a if len(a) == 2 and all(np.isfinite(a)) and min(a) > 0 else None

    def number(tag):
        try:
            v = float(ds.get(tag)) if ds.get(tag) not in (None, "") else None
        except (TypeError, ValueError):
            return None
        return v if v is not None and np.isfinite(v) and v > 0 else None

    ps, ips = pair("PixelSpacing"), pair("ImagerPixelSpacing")
    if ps is not None:
        return float(np.mean(ps)), "PixelSpacing"
    if ips is None:
        return None, ""
    mag = number("EstimatedRadiographicMagnificationFactor")
    if mag is not None:
        return float(np.mean(ips)) / mag, "ImagerPixelSpacing / EstimatedRadiographicMagnificationFactor"
    sid, sod = number("DistanceSourceToDetector"), number("DistanceSourceToPatient")
    if sid is not None and sod is not None and sod < sid:
        return float(np.mean(ips)) * sod / sid, "ImagerPixelSpacing * DistanceSourceToPatient / DistanceSourceToDetector"
    return float(np.mean(ips)), "ImagerPixelSpacing (detector plane, not corrected for magnification)"


def _modality(frame: np.ndarray, ds) -> np.ndarray:
    """Modality LUT applied, colour to grey, MONOCHROME1 inverted (so vessels are dark as in MONOCHROME2)."""
    stored = np.asarray(frame)
    if str(ds.get("PhotometricInterpretation", "")).upper() == "MONOCHROME1" and stored.dtype.kind in "ui":
        bits = int(ds.get("BitsStored", 8 * stored.dtype.itemsize))
        top = (1 << (bits - 1)) - 1 if stored.dtype.kind == "i" else (1 << bits) - 1
        stored = top - stored  # the same inversion for every frame, so frames stay comparable
    a = apply_modality_lut(stored, ds).astype(np.float32)
    if a.ndim == 3:
        a = a[..., :3] @ np.array([0.299, 0.587, 0.114], np.float32)
    return a


def _to_unit(a: np.ndarray) -> np.ndarray:
    """Robust 0.5-99.5 % range to [0, 1]."""
    lo, hi = np.percentile(a, [0.5, 99.5])
    return np.clip((a - lo) / max(hi - lo, 1e-6), 0.0, 1.0)


def _dark_detail(a: np.ndarray) -> float:
    """Dark structures thinner than ~1/20 of the frame, relative to its brightness (black top-hat of a
    smoothed, shrunk copy; the smoothing keeps noise from scoring)."""
    f = max(1.0, max(a.shape) / PEAK_SIDE)
    small = cv2.resize(a, (max(1, int(a.shape[1] / f)), max(1, int(a.shape[0] / f))), interpolation=cv2.INTER_AREA)
    small = cv2.GaussianBlur(small / max(float(np.median(small)), 1e-6), (0, 0), 1.5)
    r = max(2, max(small.shape) // 40)
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    return float(cv2.morphologyEx(small, cv2.MORPH_BLACKHAT, k).sum())


def read_dicom(path: str | Path, frame: int | None = None) -> DicomFrame:
    """The asked-for (or peak-opacification) frame of a DICOM image; GwtoolError naming the file otherwise."""
    path = Path(path)
    if not path.is_file():
        raise GwtoolError("no such DICOM file", path)
    try:
        ds = pydicom.dcmread(path, stop_before_pixels=True)
    except (InvalidDicomError, OSError, ValueError, EOFError) as exc:
        raise GwtoolError(f"not a readable DICOM file ({type(exc).__name__})", path) from None
    if "Rows" not in ds:
        raise GwtoolError("DICOM file has no image (no Rows/Columns)", path)
    try:
        rows, cols = int(ds.Rows), int(ds.Columns)
        n = int(ds.get("NumberOfFrames", 1) or 1)
    except (AttributeError, TypeError, ValueError):
        raise GwtoolError("DICOM file lacks a valid Rows/Columns/NumberOfFrames", path) from None
    if min(rows, cols) < MIN_SIDE_PX:
        raise GwtoolError(f"DICOM image is {cols}x{rows} px, under the {MIN_SIDE_PX} px minimum", path)
    if rows * cols > MAX_PIXELS or not 1 <= n <= MAX_FRAMES:
        raise GwtoolError(f"DICOM image is {cols}x{rows} px x {n} frames, over the limits "
                          f"({MAX_PIXELS // 1_000_000} megapixels, {MAX_FRAMES} frames)", path)
    if frame is not None and not 0 <= frame < n:
        raise GwtoolError(f"--frame {frame} is out of range: the file has {n} frame(s) (0..{n - 1})", path)
    notes = []
    try:
        full = pydicom.dcmread(path)
    except Exception as exc:
        raise GwtoolError(f"not a readable DICOM file ({type(exc).__name__})", path) from None
    if "PixelData" not in full:
        raise GwtoolError("DICOM file has no image (no PixelData)", path)
    try:
        if frame is not None or n == 1:
            k = frame or 0
            img = _to_unit(_modality(pixel_array(full, index=k if n > 1 else None), full))
        else:
            best = None
            for i, fr in enumerate(iter_pixels(full)):
                a = _modality(fr, full)
                score = _dark_detail(a)
                if best is None or score > best[0]:
                    best = (score, i, a)
            _, k, a = best
            img = _to_unit(a)
            notes.append(f"frame {k} of {n} chosen (peak opacification); pass --frame N to choose another")
    except GwtoolError:
        raise
    except Exception as exc:  # decoders raise many types (missing plugin, truncated data)
        raise GwtoolError(f"cannot decode the DICOM pixels ({type(exc).__name__}: {str(exc).splitlines()[0][:120]})",
                          path) from None
    mm, source = _spacing(ds)
    if mm is not None:
        notes.append(f"scale {mm:.4g} mm/px from {source}")
    return DicomFrame(np.ascontiguousarray(img, np.float32), mm, int(k), n, notes)

