"""The virtual robot: a protocol server over the rodsim wire, with a camera that films the phantom.

It answers robot protocol v1 (docs/robot.md) on a UDP port and on the TCP port of the same number
(commands, and FRAME requests for photo-like camera frames rendered by gwtool.camera.synthetic), moving
the simulated wire exactly as GuidewireEnv's simulator backend does. The whole real path (protocol,
camera, registration, tracker, env) then runs on one machine: `gwtool robot sim`, the tests, the
benchmark. It behaves like a careful robot: repeated requests (same sequence number and content) are
answered from a reply cache without moving twice, malformed ones get an error status or are dropped,
moves are refused while the grip is open, after STOP, past the travel range or above the per-command
maximum. `drop_rate` and `reply_delay_s` imitate a lossy, slow link for tests of the client's retries.
"""

from __future__ import annotations

import socket
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from gwtool.camera.synthetic import CameraPose, FrameStyle, SyntheticCamera
from gwtool.env.backend import SimBackend
from gwtool.robot import protocol as P
from gwtool.robot.protocol import ErrorCode, Kind, StatusFlag
from gwtool.rodsim import Command


@dataclass
class VirtualRobotConfig:
    """Limits, link imperfections and camera of the virtual robot."""

    max_distance_mm: float = 5.0  # per ADVANCE/RETRACT
    max_angle_deg: float = 90.0  # per ROTATE
    travel_mm: tuple[float, float] = (-20.0, 250.0)  # the drive's range around the start position
    drop_rate: float = 0.0  # fraction of incoming UDP requests silently ignored
    reply_delay_s: float = 0.0
    jpeg_quality: int = 92
    encoding: P.Encoding = P.Encoding.JPEG
    pose: CameraPose = field(default_factory=CameraPose)
    style: FrameStyle = field(default_factory=FrameStyle)
    max_tcp_clients: int = 8
    reply_cache: int = 256


class VirtualRobot:
    """Serves the robot protocol for a simulated wire in `phantom` (a loaded Phantom)."""

    def __init__(self, phantom, device: Any = None, seed: int = 0, host: str = "127.0.0.1", port: int = 0,
                 config: VirtualRobotConfig | None = None) -> None:
        self.config = cfg = config or VirtualRobotConfig()
        self.phantom = phantom
        self.sim = SimBackend(phantom, device, seed)
        self.camera = SyntheticCamera(phantom, cfg.pose, cfg.style)
        self._lock = threading.Lock()
        self._rng = np.random.default_rng(seed)
        self._frames = 0
        self._seed = seed
        self.commands = 0
        self.clamped = True
        self.stopped = False
        self.inserted_mm = 0.0
        self.roll_deg = 0.0
        self.malformed = 0  # requests rejected as malformed (for tests and the CLI's report)
        self._cache: OrderedDict[tuple, bytes] = OrderedDict()
        self._udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._udp.bind((host, port))
        self.host, self.port = self._udp.getsockname()[:2]
        self._tcp = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._tcp.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._tcp.bind((host, self.port))
        self._tcp.listen(cfg.max_tcp_clients)
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._clients = threading.BoundedSemaphore(cfg.max_tcp_clients)

    @property
    def url(self) -> str:
        return f"robot://{self.host}:{self.port}"

    # -- life cycle ---------------------------------------------------------------------------------
    def start(self) -> "VirtualRobot":
        """Serve in background threads (UDP loop, TCP accept loop); returns self."""
        for target in (self._serve_udp, self._serve_tcp):
            t = threading.Thread(target=target, daemon=True, name=f"virtual-robot-{target.__name__}")
            t.start()
            self._threads.append(t)
        return self

    def serve_forever(self) -> None:
        """Serve until stop() (or Ctrl-C in the caller)."""
        self.start()
        try:
            while not self._stop.wait(0.2):
                pass
        finally:
            self.stop()

    def stop(self) -> None:
        self._stop.set()
        for s in (self._udp, self._tcp):
            try:
                s.close()
            except OSError:
                pass
        for t in self._threads:
            if t is not threading.current_thread():
                t.join(timeout=2.0)

    def __enter__(self) -> "VirtualRobot":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- transports ---------------------------------------------------------------------------------
    def _serve_udp(self) -> None:
        self._udp.settimeout(0.2)
        while not self._stop.is_set():
            try:
                data, peer = self._udp.recvfrom(P.MAX_DATAGRAM + 1)
            except socket.timeout:
                continue
            except OSError:
                return
            if self.config.drop_rate and self._rng.random() < self.config.drop_rate:
                continue
            reply = self.handle(data, datagram=True)
            if reply is None:
                continue
            if self.config.reply_delay_s:
                time.sleep(self.config.reply_delay_s)
            try:
                self._udp.sendto(reply, peer)
            except OSError:
                pass

    def _serve_tcp(self) -> None:
        self._tcp.settimeout(0.2)
        while not self._stop.is_set():
            try:
                conn, _ = self._tcp.accept()
            except socket.timeout:
                continue
            except OSError:
                return
            if not self._clients.acquire(blocking=False):
                conn.close()  # too many clients: refuse rather than grow without bound
                continue
            t = threading.Thread(target=self._serve_connection, args=(conn,), daemon=True)
            t.start()

    def _serve_connection(self, conn: socket.socket) -> None:
        conn.settimeout(0.5)
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

        def recv_exactly(n: int) -> bytes:
            buf = bytearray()
            while len(buf) < n:
                if self._stop.is_set():
                    raise ConnectionError("server stopping")
                try:
                    chunk = conn.recv(n - len(buf))
                except socket.timeout:
                    if buf:
                        continue
                    raise
                if not chunk:
                    raise ConnectionError("peer closed")
                buf += chunk
            return bytes(buf)

        try:
            while not self._stop.is_set():
                try:
                    head = recv_exactly(P.HEADER.size)
                except socket.timeout:
                    continue
                try:
                    h = P.decode_header(head)
                    if h.length > P.MAX_DATAGRAM:
                        raise P.ProtocolError(f"request payload of {h.length} bytes", seq=h.seq, kind=h.kind)
                    data = head + recv_exactly(h.length + P.TRAILER.size)
                except P.ProtocolError as exc:
                    # A stream cannot resynchronise after a bad header: answer if possible, then hang up.
                    self.malformed += 1
                    if exc.seq is not None:
                        conn.sendall(P.encode(self._status(exc.seq, exc.code)))
                    return
                reply = self.handle(data, datagram=False)
                if reply is not None:
                    conn.sendall(reply)
        except (OSError, ConnectionError):
            pass
        finally:
            conn.close()
            self._clients.release()

    # -- the robot ---------------------------------------------------------------------------------------
    def handle(self, data: bytes, datagram: bool = True) -> bytes | None:
        """The reply to one request message (None: dropped, e.g. not even a protocol header)."""
        if len(data) > P.MAX_DATAGRAM:
            self.malformed += 1
            return None
        try:
            msg = P.decode(data)
        except P.ProtocolError as exc:
            self.malformed += 1
            return None if exc.seq is None else P.encode(self._status(exc.seq, exc.code))
        if not isinstance(msg, P.Request):
            self.malformed += 1
            return P.encode(self._status(msg.seq, ErrorCode.UNKNOWN_KIND))
        if msg.kind == Kind.FRAME:
            if datagram:
                return P.encode(self._status(msg.seq, ErrorCode.UNKNOWN_KIND))  # frames are too big for a datagram
            return P.encode(self._frame(msg.seq))
        key = (msg.seq, int(msg.kind), msg.value)
        with self._lock:
            cached = self._cache.get(key)
            if cached is not None:
                return cached  # a repeat (the client retried): answer again, do not move again
            reply = P.encode(self._execute(msg))
            self._cache[key] = reply
            while len(self._cache) > self.config.reply_cache:
                self._cache.popitem(last=False)
        return reply

    def _execute(self, msg: P.Request) -> P.Status:
        cfg = self.config
        kind = msg.kind
        if kind == Kind.STATUS:
            return self._status(msg.seq)
        if kind == Kind.STOP:
            self.stopped = True
            return self._status(msg.seq)
        if kind == Kind.RESET:
            self.sim.start([])
            self.inserted_mm = self.roll_deg = 0.0
            self.stopped = False
            return self._status(msg.seq)
        if kind in (Kind.CLAMP, Kind.RELEASE):
            self.clamped = kind == Kind.CLAMP
            return self._status(msg.seq)
        # moves
        value = float(msg.value)
        if P.check_move_value(kind, value, cfg.max_distance_mm, cfg.max_angle_deg):
            return self._status(msg.seq, ErrorCode.BAD_VALUE)
        if self.stopped:
            return self._status(msg.seq, ErrorCode.STOPPED)
        if not self.clamped:
            return self._status(msg.seq, ErrorCode.NOT_CLAMPED)
        adv = value if kind == Kind.ADVANCE else -value if kind == Kind.RETRACT else 0.0
        rot = value if kind == Kind.ROTATE else 0.0
        lo, hi = cfg.travel_mm
        if not lo <= self.inserted_mm + adv <= hi:
            return self._status(msg.seq, ErrorCode.TRAVEL_LIMIT)
        if not self.sim.apply(Command(advance_mm=adv, rotate_deg=rot)):
            return self._status(msg.seq, ErrorCode.FAULT)  # the physics rolled the command back
        self.inserted_mm += adv
        self.roll_deg += rot
        self.commands += 1
        return self._status(msg.seq)

    def _status(self, seq: int, error: ErrorCode = ErrorCode.NONE) -> P.Status:
        flags = StatusFlag.ERROR if error else StatusFlag.DONE
        wire = self.sim.wire
        if wire.flags.stuck:
            flags |= StatusFlag.STUCK
        if self.clamped:
            flags |= StatusFlag.CLAMPED
        if self.stopped:
            flags |= StatusFlag.STOPPED
        return P.Status(seq, flags, error, self.commands, self.inserted_mm, self.roll_deg, float(wire.max_wall_force))

    def render(self) -> np.ndarray:
        """A camera frame (BGR uint8) of the current state; each frame has its own noise."""
        with self._lock:
            wire_px = self.sim.view().wire_px
            radius = self.sim.wire_radius_px()
            self._frames += 1
            n = self._frames
        return self.camera.render(wire_px, radius, seed=self._seed * 1_000_003 + n)

    def _frame(self, seq: int) -> P.Frame:
        img = self.render()
        if self.config.encoding == P.Encoding.JPEG:
            ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(self.config.jpeg_quality)])
        else:
            ok, buf = cv2.imencode(".png", img)
        h, w = img.shape[:2]
        return P.Frame(seq, self._frames, self.commands, time.time(), w, h, self.config.encoding, buf.tobytes())

    def truth_tip_px(self) -> np.ndarray:
        """The simulated tip in phantom px (what the tracker should find)."""
        with self._lock:
            return self.sim.view().tip_px.copy()
