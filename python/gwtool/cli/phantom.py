"""`gwtool phantom import|build|show|list`: thin wrappers over gwtool.phantom."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from gwtool.errors import GwtoolError


def _parse_xy(text: str | None, opt: str) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise GwtoolError(f"{opt} must be X,Y in pixels, not {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise GwtoolError(f"{opt} must be finite X,Y pixel coordinates, not {text!r}")
    return x, y


def _parse_numbers(text: str | None, opt: str, count: int, what: str) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        vals = ()
    if len(vals) != count:
        raise GwtoolError(f"{opt} must be {what}, not {text!r}")
    return vals


def _summary(ph, title: str) -> None:
    con = Console()
    tab = Table(title=title)
    for col in ("target", "zone", "vessel", "path (mm)", "subgoals", "terminals"):
        tab.add_column(col)
    for row in ph.summary_rows():
        tab.add_row(*row)
    con.print(tab)
    h, w = ph.mask.shape
    con.print(f"{w}x{h} px at {ph.mm_per_px:g} mm/px; entry ({ph.entry_px[0]:.1f}, {ph.entry_px[1]:.1f}); "
              f"{len(ph.vessels)} vessels, main {ph.main_length_px * ph.mm_per_px:.1f} mm; "
              f"stages: " + "; ".join(f"{k}=({', '.join(v)})" for k, v in ph.stages.items()), markup=False)
    for note in ph.notes:
        con.print(f"note: {note}", markup=False)
    for wmsg in ph.warnings:
        con.print(f"warning: {wmsg}", style="yellow", markup=False)


def register(app: typer.Typer, phantom_app: typer.Typer, demo_app: typer.Typer, stats_app: typer.Typer) -> None:
    """Add the phantom commands to the `gwtool phantom` group."""

    @phantom_app.command("import")
    def import_cmd(
        image: Path = typer.Argument(..., help="photo, angiogram or mask (png/jpg/tif/bmp), DICOM angiogram (.dcm) "
                                               "or surface model (.stl/.obj/.ply/.vtk/.vtu/.vtp)"),
        out: Optional[Path] = typer.Option(None, "-o", "--out", help="output folder (default ./<image stem>)"),
        entry: Optional[str] = typer.Option(None, "--entry", help="ostium X,Y in pixels, or X,Y,Z in mm for a surface "
                                                                  "model (default: found)"),
        scale: Optional[float] = typer.Option(None, "--scale", help="mm per pixel (default 0.25, with a warning)"),
        polarity: str = typer.Option("auto", "--polarity", help="auto | dark | bright vessels"),
        name: Optional[str] = typer.Option(None, "--name", help="phantom name (default: image stem)"),
        method: str = typer.Option("auto", "--method", help="auto | vesselness (real images) | threshold (masks, "
                                                            "clean photos)"),
        vessel_mm: Optional[str] = typer.Option(None, "--vessel-mm", help="expected lumen diameters MIN,MAX in mm "
                                                                          "(vesselness scales, with --scale)"),
        roi: Optional[str] = typer.Option(None, "--roi", help="region of interest X,Y,W,H in pixels"),
        frame: Optional[int] = typer.Option(None, "--frame", help="DICOM frame (default: peak opacification)"),
    ) -> None:
        """Segment IMAGE, build the centreline phantom and write DIR/phantom.yaml, mask.png, preview.png."""
        from gwtool.phantom import import_image

        with Progress(transient=True) as prog:
            prog.add_task(f"importing {image.name}", total=None)
            from gwtool.phantom.mesh_import import MESH_SUFFIXES

            at = (_parse_numbers(entry, "--entry", 3, "X,Y,Z in mm for a surface model")
                  if image.suffix.lower() in MESH_SUFFIXES else _parse_xy(entry, "--entry"))
            ph = import_image(image, out, entry_px=at, mm_per_px=scale, polarity=polarity, name=name, method=method,
                              vessel_mm=_parse_numbers(vessel_mm, "--vessel-mm", 2, "MIN,MAX in mm"),
                              roi=_parse_numbers(roi, "--roi", 4, "X,Y,W,H in pixels"), frame=frame)
        _summary(ph, f"{ph.id} -> {ph.folder}")

    @phantom_app.command("build")
    def build_cmd(folder: Path = typer.Argument(..., help="phantom folder with phantom.yaml")) -> None:
        """Recompute graph, catheter, zones, targets' paths, subgoals and terminals after editing phantom.yaml."""
        from gwtool.phantom import Phantom
        from gwtool.phantom.image_io import read_image
        from gwtool.phantom.preview import render_preview

        with Progress(transient=True) as prog:
            prog.add_task(f"rebuilding {folder}", total=None)
            ph = Phantom.build(folder)
            image = read_image(folder / ph.doc.image) if ph.doc.image and (folder / ph.doc.image).is_file() else None
            ph.save(folder, extra_files={"preview.png": render_preview(ph, image)})
        _summary(ph, f"{ph.id} rebuilt in {folder}")

    @phantom_app.command("show")
    def show_cmd(phantom: str = typer.Argument(..., help="bundled name or phantom folder")) -> None:
        """Print a phantom's summary (targets, zones, stages) and where its preview is."""
        from gwtool.phantom import Phantom

        ph = Phantom.load(phantom)
        _summary(ph, f"{ph.id} ({ph.folder}, hash {ph.hash})")
        prev = ph.folder / "preview.png"
        if prev.is_file():
            typer.echo(f"preview: {prev}")

    @phantom_app.command("list")
    def list_cmd() -> None:
        """List the bundled phantoms."""
        from gwtool.phantom import Phantom, list_bundled

        for n in list_bundled():
            ph = Phantom.load(n)
            kind = "3D" if ph.is_3d else "2D"
            typer.echo(f"{n}\t{kind}\t{len(ph.targets)} targets\t{ph.doc.description}")
