"""`gwtool phantom import`: image -> lumen mask -> centreline phantom -> folder (phantom.yaml, mask.png, preview.png)."""

from __future__ import annotations

from pathlib import Path

from gwtool.errors import GwtoolError
from gwtool.fileio import check_output_folder
from gwtool.phantom import schema as S
from gwtool.phantom.image_io import read_image
from gwtool.phantom.phantom import Phantom
from gwtool.phantom.preview import render_preview
from gwtool.phantom.segment import SegmentParams, segment_lumen

DEFAULT_MM_PER_PX = 0.25


def import_image(image_path: str | Path, out_dir: str | Path | None = None, entry_px=None,
                 mm_per_px: float | None = None, polarity: str = "auto", name: str | None = None,
                 description: str = "", depth_mm: float = 3.0, targets: dict | None = None,
                 zones: dict | None = None, three_d=None, preview: bool = True, write: bool = True):
    """Segment `image_path`, build the phantom and (if `write`) save its folder; returns the Phantom.

    Nothing is written unless every step succeeded; `ph.warnings` lists what the user should know
    (scale assumed, other structures ignored, loops).
    """
    image_path = Path(image_path)
    if write and out_dir is not None:
        check_output_folder(Path(out_dir))
    img = read_image(image_path)
    warnings, notes = [], []
    if mm_per_px is None:
        mm_per_px = DEFAULT_MM_PER_PX
        notes.append(f"scale not given: assumed {DEFAULT_MM_PER_PX} mm/px (pass --scale)")
    if not mm_per_px > 0:
        raise GwtoolError(f"scale must be positive, not {mm_per_px}", image_path)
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
            extra["preview.png"] = render_preview(ph, img)
        ph.save(out, extra_files=extra)
    return ph
