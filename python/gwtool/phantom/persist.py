"""Phantom folders on disk: phantom.yaml (schema.PhantomDoc) + mask.png, written atomically."""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from pathlib import Path

import cv2
import networkx as nx
import numpy as np
import yaml

from gwtool import yamlio
from gwtool.errors import GwtoolError
from gwtool.fileio import check_output_folder
from gwtool.phantom import schema as S
from gwtool.phantom.checks import check_in_lumen, check_mask, check_phantom
from gwtool.phantom.image_io import MAX_PIXELS, _header_size
from gwtool.phantom.targets import Target, snap
from gwtool.phantom.vessels import Vessel

HEADER = ("# gwtool phantom, format version 1 (documented in gwtool/phantom/schema.py).\n"
          "# Edit name, mm_per_px, depth_mm, entry_px, catheter, params, zones, target names/positions\n"
          "# or stages, then run `gwtool phantom build DIR` to recompute the derived fields.\n")


def _pts(a) -> list[tuple[float, float]]:
    return [(round(float(x), 2), round(float(y), 2)) for x, y in np.asarray(a, float).reshape(-1, 2)]


def sync_doc(ph) -> None:
    """Write the derived state of `ph` into `ph.doc`."""
    d = ph.doc
    d.entry_px = (round(float(ph.entry_px[0]), 2), round(float(ph.entry_px[1]), 2))
    d.entry_direction = (round(float(ph.entry_direction[0]), 5), round(float(ph.entry_direction[1]), 5))
    d.catheter.path_px = _pts(ph.catheter_path_px)
    d.zones = {k: (round(float(v[0]), 2), round(float(v[1]), 2)) for k, v in ph.zones.items()}
    d.targets = {n: S.TargetDoc(position_px=_pts(t.position_px[None])[0], zone=t.zone, vessel=t.vessel,
                                path_length_px=round(t.path_length_px, 2), path_px=_pts(t.path_px),
                                subgoals_px=_pts(t.subgoals_px), terminals_px=_pts(t.terminals_px))
                 for n, t in ph.targets.items()}
    d.stages = {k: list(v) for k, v in ph.stages.items()}
    t = ph.graph
    d.graph = S.GraphDoc(
        entry=int(min(t.nodes, key=lambda n: t.nodes[n]["dist_px"])),
        nodes=[S.NodeDoc(id=int(n), xy=_pts(a["xy"][None])[0], radius=round(float(a["radius"]), 3),
                         dist_px=round(float(a["dist_px"]), 2)) for n, a in t.nodes(data=True)],
        edges=[S.EdgeDoc(u=int(u), v=int(v), vessel=int(a["vessel"]), length_px=round(float(a["length_px"]), 3),
                         polyline=_pts(a["polyline"]), radii=[round(float(r), 3) for r in a["radii"]])
               for u, v, a in t.edges(data=True)],
        vessels=[S.VesselDoc(id=v.id, parent=v.parent, origin=int(v.origin),
                             edges=[(int(a), int(b)) for a, b in v.edges], length_px=round(v.length_px, 3),
                             mean_radius_px=round(v.mean_radius_px, 3)) for v in ph.vessels],
    )


def dump_yaml(doc: S.PhantomDoc) -> str:
    data = doc.model_dump(mode="json", exclude_none=False)

    class _Dumper(getattr(yaml, "CSafeDumper", yaml.SafeDumper)):
        pass

    def _list(dumper, value):
        flow = all(not isinstance(x, (list, dict)) for x in value)
        return dumper.represent_sequence("tag:yaml.org,2002:seq", value, flow_style=flow)

    _Dumper.add_representer(list, _list)
    return HEADER + yaml.dump(data, Dumper=_Dumper, sort_keys=False, width=120)


def parse_doc(text: str, path: object) -> S.PhantomDoc:
    """Validate phantom.yaml text; errors name the file, the line and the first bad field on one line."""
    data = yamlio.parse_yaml(text, path)
    if not isinstance(data, dict):
        raise GwtoolError("phantom.yaml must be a mapping of fields", path)
    return yamlio.validate(S.PhantomDoc, data, path, text)


def content_hash(yaml_bytes: bytes, mask_bytes: bytes) -> str:
    """Short content hash of a phantom (phantom.yaml + mask.png)."""
    return hashlib.sha256(yaml_bytes + b"\0" + mask_bytes).hexdigest()[:16]


def _read_mask(path: Path) -> np.ndarray:
    if not path.is_file():
        raise GwtoolError("mask file missing", path)
    size = _header_size(path)  # a small PNG can declare gigapixels: refuse before decoding
    if size is not None and size[0] * size[1] > MAX_PIXELS:
        raise GwtoolError(f"mask is {size[0]}x{size[1]} px, over the {MAX_PIXELS // 1_000_000} megapixel limit", path)
    m = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if m is None:
        raise GwtoolError("cannot decode the mask image", path)
    return m > 127


def phantom_from_doc(cls: type, doc: S.PhantomDoc, mask: np.ndarray, folder: Path | None):
    """The in-memory phantom (of class `cls`, gwtool.phantom.Phantom) from a complete document (derived
    fields present)."""
    if doc.graph is None or doc.targets is None or doc.catheter.path_px is None or doc.entry_px is None:
        raise GwtoolError("phantom.yaml lacks derived fields (graph/targets/catheter); run `gwtool phantom build`",
                          folder)
    t = nx.DiGraph()
    for n in doc.graph.nodes:
        t.add_node(n.id, xy=np.array(n.xy, float), radius=n.radius, dist_px=n.dist_px)
    for e in doc.graph.edges:
        t.add_edge(e.u, e.v, polyline=np.array(e.polyline, float), radii=np.array(e.radii, float),
                   length_px=e.length_px, vessel=e.vessel)
    vessels = [Vessel(v.id, [tuple(x) for x in v.edges], v.parent, v.origin, v.length_px, v.mean_radius_px)
               for v in doc.graph.vessels]
    p = doc.params
    targets = {}
    yml = folder / "phantom.yaml" if folder is not None else None
    check_mask(mask, folder / doc.mask if folder is not None else None)
    for name, td in doc.targets.items():
        if td.path_px is None or td.subgoals_px is None or td.terminals_px is None or td.zone is None:
            raise GwtoolError(f"target {name!r} lacks derived fields; run `gwtool phantom build`", folder)
        check_in_lumen(f"targets.{name}.position_px", td.position_px, mask, yml)
        edge, index, _ = snap(t, np.asarray(td.position_px, float))
        path = np.array(td.path_px, float)
        if not np.allclose(path[-1], td.position_px):
            path = np.vstack([path, td.position_px])
        targets[name] = Target(name=name, position_px=np.array(td.position_px, float), zone=td.zone,
                               vessel=int(td.vessel or 0), path_px=path, path_length_px=float(td.path_length_px or 0),
                               subgoals_px=np.array(td.subgoals_px, float).reshape(-1, 2),
                               terminals_px=np.array(td.terminals_px, float).reshape(-1, 2),
                               goal_radius_px=p.goal_radius_px, subgoal_radius_px=p.subgoal_radius_px,
                               terminal_radius_px=p.terminal_radius_px, edge=edge, index=index)
    stages = {k: list(v) for k, v in (doc.stages or {}).items()}
    for stage, names in stages.items():
        missing = [n for n in names if n not in targets]
        if missing:
            raise GwtoolError(f"stage {stage!r} names unknown target(s) {', '.join(missing)}", folder)
    ph = cls(id=doc.name, mask=mask, mm_per_px=doc.mm_per_px, depth_mm=doc.depth_mm,
             entry_px=np.array(doc.entry_px, float), entry_direction=np.array(doc.entry_direction or (1, 0), float),
             catheter_path_px=np.array(doc.catheter.path_px, float),
             catheter_inner_diameter_mm=doc.catheter.inner_diameter_mm, graph=t, vessels=vessels,
             zones={k: list(v) for k, v in (doc.zones or {}).items()}, targets=targets, stages=stages,
             doc=doc, folder=folder)
    check_phantom(ph, yml)
    return ph


def read_source(folder: Path) -> tuple[S.PhantomDoc, np.ndarray, Path, str]:
    """phantom.yaml (validated), the lumen mask, the yaml's path and the content hash of a phantom folder."""
    yml = folder / "phantom.yaml"
    if not folder.is_dir():
        raise GwtoolError("no such phantom (not a bundled name nor a folder)", folder)
    if not yml.is_file():
        raise GwtoolError("phantom.yaml missing in the folder", folder)
    text = yamlio.read_text(yml)  # bounded size, UTF-8
    text_b = text.encode("utf-8")
    doc = parse_doc(text, yml)
    mask_path = folder / doc.mask
    mask = _read_mask(mask_path)
    return doc, mask, yml, content_hash(text_b, mask_path.read_bytes())


def read_folder(cls: type, folder: Path):
    """Load the phantom in `folder` as written (no recomputation), as an instance of `cls`."""
    doc, mask, _, digest = read_source(folder)
    ph = phantom_from_doc(cls, doc, mask, folder)
    ph.hash = digest
    return ph


def encode_png(img: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise GwtoolError("cannot encode PNG")
    return buf.tobytes()


def write_folder(ph, folder: Path, extra_files: dict[str, bytes]) -> Path:
    """Write phantom.yaml + mask.png + extras into a temp folder, then move them into `folder`."""
    sync_doc(ph)
    text = dump_yaml(ph.doc).encode("utf-8")
    mask_b = encode_png(ph.mask.astype(np.uint8) * 255)
    files = {"phantom.yaml": text, ph.doc.mask: mask_b, **extra_files}
    folder = Path(folder)
    for name in files:
        try:
            S.file_in_folder(name)
        except ValueError as exc:
            raise GwtoolError(str(exc), folder) from None
    check_output_folder(folder)
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    except OSError as exc:
        raise GwtoolError(f"cannot write the phantom folder ({exc.strerror})", folder) from None
    try:
        for name, data in files.items():
            (tmp / name).write_bytes(data)
        if not folder.exists():
            os.replace(tmp, folder)
        else:
            for name in files:
                os.replace(tmp / name, folder / name)
            shutil.rmtree(tmp, ignore_errors=True)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise GwtoolError(f"cannot write the phantom folder ({exc.strerror})", folder) from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    ph.folder = folder
    ph.hash = content_hash(text, mask_b)
    return folder
