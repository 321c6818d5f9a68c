"""DICOM angiograms: frame of peak opacification, pixel spacing from the tags, MONOCHROME1, and a real
DICOM file's header (pydicom's CT_small.dcm). No real XA with a shippable licence is reachable, so the
angiogram series is synthetic (known geometry), written with pydicom as a scanner would."""

from __future__ import annotations

import numpy as np
import pytest

pydicom = pytest.importorskip("pydicom")

from gwtool.phantom import import_image  # noqa: E402
from gwtool.phantom.dicom_io import read_dicom  # noqa: E402
from gwtool.phantom.generate import VesselSpec, rasterise, sample_tree, tree_truth  # noqa: E402
from gwtool.phantom.render import coverage_from_supersampled, render_variant  # noqa: E402
from gwtool.phantom.topology import compare_topology  # noqa: E402

OPACITY = (0.0, 0.25, 0.6, 1.0, 0.7, 0.35)  # contrast wash-in and wash-out: frame 3 is the peak


def _tree():
    specs = [VesselSpec(name="main", points_mm=[(0.0, 60.0), (120.0, 110.0), (250.0, 200.0)], length_mm=260.0,
                        diameter_mm=(10.0, 7.0)),
             VesselSpec(name="a", parent="main", origin_mm=100.0, angle_deg=-50.0, length_mm=100.0,
                        diameter_mm=(7.0, 5.0))]
    tree = sample_tree(specs, step_mm=0.05)
    return specs, tree, coverage_from_supersampled(rasterise(tree, (300, 300), 1.0, 4), 4)


def write_xa(path, frames: np.ndarray, monochrome1: bool = False, **tags) -> None:
    """A multi-frame X-ray angiography file (uint16, explicit VR little endian) with the given tags."""
    from pydicom.dataset import FileMetaDataset
    from pydicom.uid import ExplicitVRLittleEndian, XRayAngiographicImageStorage, generate_uid

    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = XRayAngiographicImageStorage
    meta.MediaStorageSOPInstanceUID = generate_uid()
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    ds = pydicom.Dataset()
    ds.file_meta = meta
    ds.SOPClassUID, ds.SOPInstanceUID = meta.MediaStorageSOPClassUID, meta.MediaStorageSOPInstanceUID
    ds.Modality = "XA"
    ds.Rows, ds.Columns = frames.shape[1:]
    ds.NumberOfFrames = len(frames)
    ds.SamplesPerPixel, ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 1, 16, 12, 11, 0
    ds.PhotometricInterpretation = "MONOCHROME1" if monochrome1 else "MONOCHROME2"
    for k, v in tags.items():
        setattr(ds, k, v)
    data = (4095 - frames) if monochrome1 else frames
    ds.PixelData = data.astype(np.uint16).tobytes()
    ds.save_as(path, enforce_file_format=True)


def _series(cov) -> np.ndarray:
    return np.stack([render_variant(cov * a, "angiogram", seed=10 + k).astype(np.uint16) * 16
                     for k, a in enumerate(OPACITY)])


def test_peak_opacification_frame_and_spacing_tags(tmp_path):
    specs, tree, cov = _tree()
    frames = _series(cov)
    cases = {
        "PixelSpacing": (dict(PixelSpacing=[0.3, 0.3], ImagerPixelSpacing=[0.4, 0.4]), 0.3),
        "magnification": (dict(ImagerPixelSpacing=[0.4, 0.4], EstimatedRadiographicMagnificationFactor=1.6), 0.25),
        "distances": (dict(ImagerPixelSpacing=[0.4, 0.4], DistanceSourceToDetector=1200.0,
                           DistanceSourceToPatient=800.0), 0.4 * 800 / 1200),
        "detector": (dict(ImagerPixelSpacing=[0.2, 0.2]), 0.2),
        "none": ({}, None),
    }
    for name, (tags, mm) in cases.items():
        path = tmp_path / f"{name}.dcm"
        write_xa(path, frames, **tags)
        d = read_dicom(path)
        assert d.frame == 3 and d.n_frames == len(OPACITY), name
        assert (d.mm_per_px is None) if mm is None else d.mm_per_px == pytest.approx(mm), name
        assert d.image.shape == (300, 300) and 0.0 <= d.image.min() and d.image.max() <= 1.0
        assert read_dicom(path, frame=1).frame == 1


def test_dicom_import_uses_the_tags_and_finds_the_tree(tmp_path):
    specs, tree, cov = _tree()
    path = tmp_path / "run.dcm"
    write_xa(path, _series(cov), monochrome1=True, ImagerPixelSpacing=[0.5, 0.5],
             EstimatedRadiographicMagnificationFactor=0.5)  # 1 mm/px at the vessels: the rendered geometry
    ph = import_image(path, tmp_path / "out")
    assert ph.mm_per_px == pytest.approx(1.0)
    assert any("frame 3 of 6" in n for n in ph.notes) and any("EstimatedRadiographic" in n for n in ph.notes)
    assert "vesselness" in ph.doc.description and "dark vessels" in ph.doc.description  # MONOCHROME1 inverted
    rep = compare_topology(ph, tree_truth(specs, tree, 1.0))
    assert rep.ok, rep.text()
    assert (tmp_path / "out" / "image.png").is_file() and ph.doc.image == "image.png"
    # a faint early frame on request: still found, but the chosen frame is the user's
    early = import_image(path, write=False, frame=2)
    assert not any("peak opacification" in n for n in early.notes)


def test_real_dicom_file_header_and_pixels():
    """pydicom's bundled CT_small.dcm (a real CT slice): spacing from PixelSpacing, pixels in [0, 1]."""
    from pydicom.data import get_testdata_file

    path = get_testdata_file("CT_small.dcm")
    d = read_dicom(path)
    ds = pydicom.dcmread(path)
    assert d.mm_per_px == pytest.approx(float(np.mean([float(v) for v in ds.PixelSpacing])))
    assert d.image.shape == (ds.Rows, ds.Columns) and d.n_frames == 1
    assert d.image.std() > 0.05
