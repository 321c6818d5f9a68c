"""`gwtool phantom import`: image -> lumen mask -> centreline phantom -> folder (phantom.yaml, mask.png, preview.png)."""

from __future__ import annotations

import math
from pathlib import Path

from gwtool.errors import GwtoolError
from gwtool.phantom import schema as S
from gwtool.phantom.image_io import read_image
from gwtool.phantom.segment import SegmentParams, segment_lumen

DEFAULT_MM_PER_PX = 0.25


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
                 zones: dict | None = None, three_d=None, preview: bool = True, write: bool = True):
    """Segment `image_path`, build the phantom and (if `write`) save its folder; returns the Phantom.

    Nothing is written unless every step succeeded; `ph.warnings` lists what the user should know
    (scale assumed, other structures ignored, loops).
    """
    from gwtool.phantom.phantom import Phantom

    from gwtool.fileio import check_output_folder

    image_path = Path(image_path)
    if write and out_dir is not None:
        check_output_folder(Path(out_dir))
    warnings, notes = [], []
    if mm_per_px is None:
        mm_per_px = DEFAULT_MM_PER_PX
        notes.append(f"scale not given: assumed {DEFAULT_MM_PER_PX} mm/px (pass --scale)")
    check_import_options(mm_per_px, depth_mm, image_path)
    img = read_image(image_path)
    check_entry(entry_px, img.shape, image_path)
    seg = segment_lumen(img, entry_px=entry_px, params=SegmentParams(polarity=polarity), path=image_path)
    warnings += seg.warnings
    name = name or image_path.stem
    doc = S.PhantomDoc(name=name, description=description, image=f"image{image_path.suffix.lower()}",
                       mm_per_px=mm_per_px, depth_mm=depth_mm,
                       entry_px=None if entry_px is None else (float(entry_px[0]), float(entry_px[1])),
                       targets=None if targets is None else {k: S.TargetDoc(position_px=tuple(v)) for k, v in targets.items()},
                       zones=zones, three_d=three_d)
    ph = Phantom.from_mask(seg.mask, doc, image=img, path=image_path)
    ph.warnings = warnings + ph.warnings
    ph.notes = notes + ph.notes
    ph.doc.description = description or f"imported from {image_path.name} ({seg.channel} channel, {seg.polarity} vessels)"
    if write:
        out = Path(out_dir) if out_dir is not None else Path.cwd() / name
        extra = {ph.doc.image: image_path.read_bytes()}
        if preview:
            from gwtool.phantom.preview import render_preview

            extra["preview.png"] = render_preview(ph, img)
        ph.save(out, extra_files=extra)
    return ph
