"""`gwtool phantom import`: image, DICOM angiogram or surface model -> centreline phantom -> folder.

2D inputs (photo, mask, DICOM frame) are segmented (segment.py), optionally inside a region of
interest, and written as phantom.yaml, mask.png, image.* and preview.png. Surface models
(.stl/.obj/.ply/.vtp) go to mesh_phantom.py, which makes a 3D tube-tree phantom like rca3d.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from gwtool.errors import GwtoolError
from gwtool.fileio import check_output_folder
from gwtool.phantom import schema as S
from gwtool.phantom.dicom_io import read_dicom
from gwtool.phantom.image_io import read_image
from gwtool.phantom.mesh_import import MESH_SUFFIXES
from gwtool.phantom.mesh_phantom import import_mesh
from gwtool.phantom.persist import encode_png
from gwtool.phantom.phantom import Phantom
from gwtool.phantom.preview import render_preview
from gwtool.phantom.segment import SegmentParams, segment_lumen

DEFAULT_MM_PER_PX = 0.25
DICOM_SUFFIXES = (".dcm", ".dicom")


def crop_roi(img: np.ndarray, roi, path: object) -> tuple[np.ndarray, np.ndarray]:
    """The region (x, y, w, h) of `img` and its origin (x, y); the region must lie inside the image."""
    x, y, w, h = (int(round(float(v))) for v in roi)
    H, W = img.shape[:2]
    if w < 16 or h < 16:
        raise GwtoolError(f"roi {x},{y},{w},{h} is too small (at least 16x16 px)", path)
    if x < 0 or y < 0 or x + w > W or y + h > H:
        raise GwtoolError(f"roi {x},{y},{w},{h} is not inside the {W}x{H} px image", path)
    return np.ascontiguousarray(img[y:y + h, x:x + w]), np.array([x, y], float)


def _png(img: np.ndarray) -> bytes:
    u16 = (np.clip(np.nan_to_num(img), 0, 1) * 65535 + 0.5).astype(np.uint16)
    return encode_png(u16[..., ::-1] if u16.ndim == 3 else u16)


def check_import_options(mm_per_px: float, depth_mm: float, path: object) -> None:
    """Scale and depth within phantom.yaml's bounds (schema.py), before any work is done."""
    if not (math.isfinite(mm_per_px) and S.MM_PER_PX_MIN <= mm_per_px <= S.MM_PER_PX_MAX):
        raise GwtoolError(f"scale (mm_per_px) must be a finite number from {S.MM_PER_PX_MIN:g} to "
                          f"{S.MM_PER_PX_MAX:g} mm/px, not {mm_per_px:g}", path)
    if not (math.isfinite(depth_mm) and 0 < depth_mm <= S.DEPTH_MM_MAX):
        raise GwtoolError(f"depth_mm must be a finite number in (0, {S.DEPTH_MM_MAX:g}] mm, not {depth_mm:g}", path)


def check_entry(entry_px, shape: tuple[int, ...], path: object) -> None:
    """An ostium given by the user is a finite pixel position on the image."""
    if entry_px is None:
        return
    x, y = (float(v) for v in entry_px)
    if not (math.isfinite(x) and math.isfinite(y)):
        raise GwtoolError(f"entry ({x:g}, {y:g}) must be finite pixel coordinates X,Y", path)
    h, w = shape[:2]
    if not (0 <= x < w and 0 <= y < h):
        raise GwtoolError(f"entry ({x:g}, {y:g}) is outside the image ({w}x{h} px)", path)


def import_image(image_path: str | Path, out_dir: str | Path | None = None, entry_px=None,
                 mm_per_px: float | None = None, polarity: str = "auto", name: str | None = None,
                 description: str = "", depth_mm: float = 3.0, targets: dict | None = None,
                 zones: dict | None = None, three_d=None, preview: bool = True, write: bool = True,
                 method: str = "auto", vessel_mm: tuple[float, float] | None = None, roi=None,
                 frame: int | None = None):
    """Segment `image_path`, build the phantom and (if `write`) save its folder; returns the Phantom.

    `roi` (x, y, w, h) crops the image first (the phantom's pixels are the crop's; `entry_px` and
    `targets` stay in the full image's pixels). `frame` picks a DICOM frame (default: the frame of
    peak opacification). `vessel_mm` (min, max lumen diameter) sets the vesselness scales with the
    scale. Nothing is written unless every step succeeded; `ph.warnings` lists what the user should
    know (scale assumed, other structures ignored, loops, crossings).
    """
    image_path = Path(image_path)
    suffix = image_path.suffix.lower()

    if suffix in MESH_SUFFIXES:
        if roi is not None or frame is not None:
            raise GwtoolError("--roi and --frame apply to images, not to surface models", image_path)
        return import_mesh(image_path, out_dir, entry_mm=entry_px, name=name, description=description,
                           preview=preview, write=write)
    if entry_px is not None and len(entry_px) != 2:
        raise GwtoolError("the entry of an image is X,Y in pixels", image_path)
    if write and out_dir is not None:
        check_output_folder(Path(out_dir))
    warnings, notes = [], []
    spacing = None
    if suffix in DICOM_SUFFIXES:
        dic = read_dicom(image_path, frame)
        img, spacing = dic.image, dic.mm_per_px
        notes += dic.notes
        if method == "auto":
            method = "vesselness"  # an X-ray: noisy, overlapping, uneven contrast
    else:
        if frame is not None:
            raise GwtoolError("--frame applies to DICOM files (.dcm) only", image_path)
        img = read_image(image_path)
    check_entry(entry_px, img.shape, image_path)
    origin = np.zeros(2)
    if roi is not None:
        img, origin = crop_roi(img, roi, image_path)
        notes.append(f"region of interest {int(origin[0])},{int(origin[1])},{img.shape[1]}x{img.shape[0]} px: "
                     f"phantom pixels are the region's (full-image x, y minus {int(origin[0])}, {int(origin[1])})")
    if mm_per_px is None and spacing is not None:
        mm_per_px = spacing
    if mm_per_px is None:
        mm_per_px = DEFAULT_MM_PER_PX
        notes.append(f"scale not given: assumed {DEFAULT_MM_PER_PX} mm/px (pass --scale)")
    check_import_options(mm_per_px, depth_mm, image_path)
    radius_px = None
    if vessel_mm is not None:
        lo, hi = (float(v) for v in vessel_mm)
        if not 0 < lo <= hi:
            raise GwtoolError(f"vessel diameters must satisfy 0 < MIN <= MAX, not {lo:g},{hi:g}", image_path)
        radius_px = (lo / 2 / mm_per_px, hi / 2 / mm_per_px)
    entry_local = None if entry_px is None else (float(entry_px[0]) - origin[0], float(entry_px[1]) - origin[1])
    seg = segment_lumen(img, entry_px=entry_local, path=image_path,
                        params=SegmentParams(polarity=polarity, method=method, radius_px=radius_px))
    warnings += seg.warnings
    notes += seg.notes
    name = name or image_path.stem
    own_png = roi is not None or suffix in DICOM_SUFFIXES
    doc = S.PhantomDoc(name=name, description=description, image="image.png" if own_png else f"image{suffix}",
                       mm_per_px=mm_per_px, depth_mm=depth_mm, entry_px=entry_local,
                       targets=None if targets is None else
                       {k: S.TargetDoc(position_px=(float(v[0]) - origin[0], float(v[1]) - origin[1]))
                        for k, v in targets.items()},
                       zones=zones, three_d=three_d)
    ph = Phantom.from_mask(seg.mask, doc, image=img, path=image_path)
    ph.warnings = warnings + ph.warnings
    ph.notes = notes + ph.notes
    ph.doc.description = description or (f"imported from {image_path.name} ({seg.method}, {seg.channel} channel, "
                                          f"{seg.polarity} vessels)")
    if write:
        out = Path(out_dir) if out_dir is not None else Path.cwd() / name
        extra = {ph.doc.image: _png(img) if own_png else image_path.read_bytes()}
        if preview:
            extra["preview.png"] = render_preview(ph, img)
        ph.save(out, extra_files=extra)
    return ph
