"""The agent side of the robot protocol: send a command, wait for the status reply, retry, give a clear error.

UDP (the paper's shape): one datagram per request, one status datagram back. A request that gets no
valid answer within `timeout_s` is sent again with the same sequence number (the robot answers a
repeat from its reply cache without moving twice), up to `retries` more times; then RobotTimeout.
TCP: the same messages framed by their headers over one connection, reconnected on failure.
"""

from __future__ import annotations

import random
import socket
import time
from dataclasses import dataclass
from urllib.parse import urlsplit

from gwtool.errors import GwtoolError
from gwtool.robot import protocol as P

DEFAULT_PORT = 5005


class RobotError(GwtoolError):
    """The robot refused or failed a request (status reply with an error code)."""

    def __init__(self, message: str, code: P.ErrorCode = P.ErrorCode.NONE, status: P.Status | None = None) -> None:
        super().__init__(message)
        self.code = code
        self.status = status


class RobotTimeout(RobotError):
    """No valid answer from the robot after every retry."""


@dataclass(frozen=True)
class Address:
    """Where a robot listens: transport ("udp" | "tcp"), host and port."""

    transport: str
    host: str
    port: int

    def __str__(self) -> str:
        return f"{'robot' if self.transport == 'udp' else 'robot+tcp'}://{self.host}:{self.port}"


def parse_robot_url(url: str) -> Address:
    """robot://HOST[:PORT] (UDP) or robot+tcp://HOST[:PORT]; GwtoolError for anything else."""
    parts = urlsplit(str(url))
    transport = {"robot": "udp", "robot+udp": "udp", "robot+tcp": "tcp"}.get(parts.scheme)
    if transport is None or not parts.hostname:
        raise GwtoolError(f"robot address {url!r} is not robot://HOST:PORT or robot+tcp://HOST:PORT")
    try:
        port = parts.port or DEFAULT_PORT
    except ValueError:
        raise GwtoolError(f"robot address {url!r} has an invalid port") from None
    return Address(transport, parts.hostname, port)


class TcpChannel:
    """One TCP connection carrying protocol messages (commands or camera frames), reconnected on failure."""

    def __init__(self, host: str, port: int, timeout_s: float) -> None:
        self.host, self.port, self.timeout_s = host, port, timeout_s
        self._sock: socket.socket | None = None

    def _connect(self) -> socket.socket:
        if self._sock is None:
            self._sock = socket.create_connection((self.host, self.port), timeout=self.timeout_s)
            self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        return self._sock

    def _recv_exactly(self, n: int) -> bytes:
        sock = self._connect()
        chunks, got = [], 0
        while got < n:
            chunk = sock.recv(min(n - got, 1 << 20))
            if not chunk:
                raise ConnectionError("connection closed by the robot")
            chunks.append(chunk)
            got += len(chunk)
        return b"".join(chunks)

    def exchange(self, data: bytes, seq: int, max_payload: int | None = None) -> P.Message:
        """Send one message and read messages until the reply to `seq` (OSError/ProtocolError on failure)."""
        try:
            self._connect().sendall(data)
            while True:
                msg = P.read_message(self._recv_exactly, max_payload)
                if msg.seq == seq:
                    return msg
        except (OSError, P.ProtocolError):
            self.close()
            raise

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None


class RobotClient:
    """Commands to a robot speaking gwtool robot protocol v1 (docs/robot.md), each answered by a Status."""

    def __init__(self, url: str, timeout_s: float = 0.5, retries: int = 3, reset_timeout_s: float = 30.0) -> None:
        self.address = parse_robot_url(url)
        self.timeout_s = float(timeout_s)
        self.retries = int(retries)
        self.reset_timeout_s = float(reset_timeout_s)
        # A random first sequence number: a restarted client never collides with the robot's reply cache.
        self._seq = random.SystemRandom().randrange(P.SEQ_MOD)
        self.last_status: P.Status | None = None
        self._udp: socket.socket | None = None
        self._tcp: TcpChannel | None = None

    # -- transport ------------------------------------------------------------------------------
    def _next_seq(self) -> int:
        self._seq = (self._seq + 1) % P.SEQ_MOD
        return self._seq

    def _udp_socket(self) -> socket.socket:
        if self._udp is None:
            try:
                infos = socket.getaddrinfo(self.address.host, self.address.port, type=socket.SOCK_DGRAM)
            except socket.gaierror as exc:
                raise GwtoolError(f"cannot resolve robot host {self.address.host!r}: {exc.strerror}") from None
            family, kind, proto, _, addr = infos[0]
            sock = socket.socket(family, kind, proto)
            sock.connect(addr)  # only datagrams from the robot's address reach this socket
            self._udp = sock
        return self._udp

    def _udp_exchange(self, data: bytes, seq: int, timeout_s: float) -> P.Status | None:
        sock = self._udp_socket()
        try:
            sock.send(data)
        except OSError:
            return None
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            sock.settimeout(left)
            try:
                reply = sock.recv(P.MAX_DATAGRAM + 1)
            except socket.timeout:
                return None
            except OSError:  # ICMP port unreachable (nothing listens there): wait out the timeout, then retry
                time.sleep(max(0.0, deadline - time.monotonic()))
                return None
            try:
                msg = P.decode(reply)
            except P.ProtocolError:
                continue  # corrupted or foreign datagram: keep waiting for the real answer
            if isinstance(msg, P.Status) and msg.seq == seq:
                return msg
            # a late answer to an earlier (retried) request: ignore

    def request(self, kind: P.Kind, value: float | None = None, timeout_s: float | None = None) -> P.Status:
        """Send one request and return the robot's Status (error codes included); RobotTimeout if it stays silent."""
        seq = self._next_seq()
        data = P.encode(P.Request(kind, seq, value))
        wait = self.timeout_s if timeout_s is None else float(timeout_s)
        t0 = time.monotonic()
        status: P.Status | None = None
        for _ in range(self.retries + 1):
            if self.address.transport == "udp":
                status = self._udp_exchange(data, seq, wait)
            else:
                status = self._tcp_exchange(data, seq, wait)
            if status is not None:
                break
        if status is None:
            raise RobotTimeout(
                f"robot at {self.address} did not answer {kind.name} (seq {seq}) after {self.retries + 1} tries in "
                f"{time.monotonic() - t0:.1f} s: check that it is powered, running and reachable at this address"
            )
        self.last_status = status
        return status

    def _tcp_exchange(self, data: bytes, seq: int, timeout_s: float) -> P.Status | None:
        if self._tcp is None:
            self._tcp = TcpChannel(self.address.host, self.address.port, timeout_s)
        self._tcp.timeout_s = timeout_s
        try:
            msg = self._tcp.exchange(data, seq, P.MAX_PAYLOAD[P.Kind.STATUS_REPLY])
        except (OSError, P.ProtocolError):
            return None
        return msg if isinstance(msg, P.Status) else None

    def close(self) -> None:
        if self._udp is not None:
            self._udp.close()
            self._udp = None
        if self._tcp is not None:
            self._tcp.close()
            self._tcp = None

    def __enter__(self) -> "RobotClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- commands (raise RobotError when the robot refuses) ------------------------------------------
    def checked(self, kind: P.Kind, value: float | None = None, timeout_s: float | None = None) -> P.Status:
        """A request whose error status raises RobotError naming the command and the robot's reason."""
        status = self.request(kind, value, timeout_s)
        if not status.ok:
            what = kind.name if value is None else f"{kind.name} {value:g}"
            raise RobotError(f"robot at {self.address} refused {what}: {P.ERROR_TEXT[status.error]}", status.error, status)
        return status

    def advance(self, mm: float) -> P.Status:
        return self.checked(P.Kind.ADVANCE, mm)

    def retract(self, mm: float) -> P.Status:
        return self.checked(P.Kind.RETRACT, mm)

    def rotate(self, deg: float) -> P.Status:
        return self.checked(P.Kind.ROTATE, deg)

    def move(self, advance_mm: float, rotate_deg: float) -> P.Status:
        """One env command (signed advance or rotation) as ADVANCE / RETRACT / ROTATE; no exception on refusal."""
        if rotate_deg:
            return self.request(P.Kind.ROTATE, rotate_deg)
        if advance_mm >= 0:
            return self.request(P.Kind.ADVANCE, advance_mm)
        return self.request(P.Kind.RETRACT, -advance_mm)

    def stop(self) -> P.Status:
        return self.checked(P.Kind.STOP)

    def reset(self) -> P.Status:
        return self.checked(P.Kind.RESET, timeout_s=self.reset_timeout_s)

    def clamp(self) -> P.Status:
        return self.checked(P.Kind.CLAMP)

    def release(self) -> P.Status:
        return self.checked(P.Kind.RELEASE)

    def status(self) -> P.Status:
        return self.checked(P.Kind.STATUS)

    def ping(self) -> float:
        """Round-trip time of one STATUS request in seconds."""
        t0 = time.perf_counter()
        self.status()
        return time.perf_counter() - t0
