"""Where camera frames come from: an OpenCV VideoCapture (camera index or video file), an image folder,
or a robot's frame stream (gwtool robot protocol FRAME requests over TCP; the virtual robot serves one).

`open_source(spec, robot_url)`: None or "robot" = the robot's own stream; "gwcam://HOST:PORT" a frame
stream elsewhere; an integer ("0") a camera; a folder its images in name order; a file a video.
Every source returns BGR uint8 frames taken after the last command had finished.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Protocol
from urllib.parse import urlsplit

import cv2
import numpy as np

from gwtool.errors import GwtoolError
from gwtool.phantom.image_io import read_image
from gwtool.robot import protocol as P
from gwtool.robot.client import TcpChannel, parse_robot_url

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


class FrameSource(Protocol):
    """A camera: `read()` the newest frame (BGR uint8), `close()`."""

    def read(self) -> np.ndarray: ...

    def close(self) -> None: ...


class VideoSource:
    """cv2.VideoCapture of a camera index or a video file; a live camera drops `flush` buffered frames per read."""

    def __init__(self, spec: int | str, flush: int = 2) -> None:
        self.spec = spec
        self.live = isinstance(spec, int)
        self.flush = flush if self.live else 0
        self.cap = cv2.VideoCapture(spec)
        if not self.cap.isOpened():
            what = f"camera {spec}" if self.live else f"video file {spec}"
            raise GwtoolError(f"cannot open {what} with OpenCV VideoCapture")

    def read(self) -> np.ndarray:
        for _ in range(self.flush):
            self.cap.grab()  # frames buffered while the robot moved are stale
        ok, frame = self.cap.read()
        if not ok or frame is None:
            raise GwtoolError(f"no frame from {'camera' if self.live else 'video file'} {self.spec} (ended or unplugged)")
        return frame if frame.ndim == 3 else cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)

    def close(self) -> None:
        self.cap.release()


class FolderSource:
    """The images of a folder in name order, one per read (recorded frames, tests)."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.files = sorted(p for p in self.folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.files:
            raise GwtoolError("no images (png/jpg/bmp/tif) in the folder", self.folder)
        self.index = 0

    def read(self) -> np.ndarray:
        if self.index >= len(self.files):
            raise GwtoolError(f"no more frames (all {len(self.files)} images read)", self.folder)
        self.index += 1
        return read_frame(self.files[self.index - 1])

    def close(self) -> None:
        pass


def read_frame(path: str | Path) -> np.ndarray:
    """One image file as a BGR uint8 frame (size-checked, one-line errors naming the file)."""
    img = read_image(path)  # float32 RGB or grey in [0, 1]
    img = np.repeat(img[..., None], 3, axis=2) if img.ndim == 2 else img[..., ::-1]
    return (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)


class RobotStreamSource:
    """Frames from a robot's TCP frame stream (FRAME request -> FRAME_REPLY with a JPEG/PNG image)."""

    def __init__(self, host: str, port: int, timeout_s: float = 2.0, retries: int = 2) -> None:
        self.host, self.port, self.retries = host, port, retries
        self.channel = TcpChannel(host, port, timeout_s)
        self._seq = 0
        self.last: P.Frame | None = None

    def read(self) -> np.ndarray:
        for attempt in range(self.retries + 1):
            self._seq = (self._seq + 1) % P.SEQ_MOD
            try:
                msg = self.channel.exchange(P.encode(P.Request(P.Kind.FRAME, self._seq)), self._seq)
            except (OSError, P.ProtocolError) as exc:
                if attempt == self.retries:
                    raise GwtoolError(f"no camera frame from gwcam://{self.host}:{self.port}: {exc}") from None
                time.sleep(0.05)
                continue
            if not isinstance(msg, P.Frame):
                raise GwtoolError(f"gwcam://{self.host}:{self.port} answered a frame request with {type(msg).__name__}")
            img = cv2.imdecode(np.frombuffer(msg.data, np.uint8), cv2.IMREAD_COLOR)
            if img is None or img.shape[1] != msg.width or img.shape[0] != msg.height:
                raise GwtoolError(f"gwcam://{self.host}:{self.port} sent an undecodable {msg.width}x{msg.height} frame")
            self.last = msg
            return img
        raise AssertionError("unreachable")

    def close(self) -> None:
        self.channel.close()


def open_source(spec: str | int | None, robot_url: str | None = None) -> FrameSource:
    """A frame source from a camera spec (see the module docstring)."""
    if spec is None or spec == "robot":
        if robot_url is None:
            raise GwtoolError("camera 'robot' needs a robot address")
        address = parse_robot_url(robot_url)
        return RobotStreamSource(address.host, address.port)
    if isinstance(spec, int) or (isinstance(spec, str) and spec.isdigit()):
        return VideoSource(int(spec))
    text = str(spec)
    if text.startswith("gwcam://"):
        parts = urlsplit(text)
        if not parts.hostname or not parts.port:
            raise GwtoolError(f"camera stream {text!r} is not gwcam://HOST:PORT")
        return RobotStreamSource(parts.hostname, parts.port)
    path = Path(text)
    if path.is_dir():
        return FolderSource(path)
    if path.is_file():
        return VideoSource(str(path))
    raise GwtoolError(f"camera {text!r} is not a camera index, a folder of images, a video file, 'robot' or gwcam://HOST:PORT")
