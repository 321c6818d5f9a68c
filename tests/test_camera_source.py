"""Frame sources: an image folder and a video file through OpenCV VideoCapture give the frames that were written,
and bad camera specs are one-line errors."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from gwtool.camera.source import FolderSource, VideoSource, open_source
from gwtool.errors import GwtoolError


def _frames(n=4):
    rng = np.random.default_rng(0)
    base = cv2.GaussianBlur(rng.integers(0, 255, (120, 160, 3), dtype=np.uint8), (0, 0), 3)
    return [np.roll(base, 7 * k, axis=1) for k in range(n)]


def test_folder_and_video_file(tmp_path):
    frames = _frames()
    folder = tmp_path / "frames"
    folder.mkdir()
    for k, f in enumerate(frames):
        cv2.imwrite(str(folder / f"frame_{k:03d}.png"), f)
    (folder / "notes.txt").write_text("ignored")
    src = open_source(str(folder))
    assert isinstance(src, FolderSource)
    for f in frames:
        assert np.array_equal(src.read(), f)
    with pytest.raises(GwtoolError, match="no more frames"):
        src.read()
    video = tmp_path / "run.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10, (160, 120))
    assert writer.isOpened()
    for f in frames:
        writer.write(f)
    writer.release()
    src = open_source(str(video))
    assert isinstance(src, VideoSource) and not src.live
    for f in frames:
        got = src.read()
        assert got.shape == f.shape and np.abs(got.astype(int) - f).mean() < 6  # MJPG is lossy
    with pytest.raises(GwtoolError, match="no frame from video file"):
        src.read()
    src.close()


def test_bad_specs(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(GwtoolError, match="no images"):
        open_source(str(tmp_path / "empty"))
    with pytest.raises(GwtoolError, match="is not a camera index"):
        open_source(str(tmp_path / "missing.mp4"))
    with pytest.raises(GwtoolError, match="needs a robot address"):
        open_source("robot")
    with pytest.raises(GwtoolError, match="gwcam://HOST:PORT"):
        open_source("gwcam://nohost")
    (tmp_path / "junk.avi").write_bytes(b"not a video")
    with pytest.raises(GwtoolError, match="cannot open video file"):
        open_source(str(tmp_path / "junk.avi"))
