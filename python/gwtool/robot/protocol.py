"""The gwtool robot protocol, version 1: binary messages for commands, status replies and camera frames.

Every message is one frame: a 12-byte header, a payload and a CRC-32 trailer (little endian).

    offset  size  field
    0       2     magic b"GW"
    2       1     version (1)
    3       1     kind (Kind)
    4       4     seq (uint32): a request's number; a reply carries the number of the request it answers
    8       4     payload length n (uint32), at most MAX_PAYLOAD[kind]
    12      n     payload (per kind, below)
    12+n    4     CRC-32 (zlib.crc32) of bytes 0 .. 12+n

Over UDP one datagram holds exactly one message (commands and status: at most MAX_DATAGRAM bytes);
over TCP messages follow each other and the header's length frames them. The paper's robot took one
UDP message per command and answered with its status; this protocol keeps that shape and adds the
version, sequence numbers and a checksum so that lost, repeated and corrupted messages are detected.
The full description (semantics, retries, error codes) is docs/robot.md.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass
from enum import IntEnum, IntFlag

MAGIC = b"GW"
VERSION = 1
HEADER = struct.Struct("<2sBBII")  # magic, version, kind, seq, payload length
TRAILER = struct.Struct("<I")  # CRC-32
OVERHEAD = HEADER.size + TRAILER.size
MAX_DATAGRAM = 256  # bytes; every command and status message is far smaller
MAX_FRAME_BYTES = 16 << 20  # an encoded camera image
MAX_FRAME_SIDE = 8192  # px
SEQ_MOD = 1 << 32


class Kind(IntEnum):
    """Message kinds: requests from the agent side (< 0x80) and replies from the robot (>= 0x80)."""

    ADVANCE = 0x01  # payload <d: distance in mm (> 0), at the roller
    RETRACT = 0x02  # payload <d: distance in mm (> 0)
    ROTATE = 0x03  # payload <d: signed roll angle in degrees at the roller
    STOP = 0x04  # halt now; further moves are refused (STOPPED) until RESET
    RESET = 0x05  # back to the start position (wire retracted to its start, roller at zero), clears STOP
    CLAMP = 0x06  # close the roller grip (moves need it)
    RELEASE = 0x07  # open the roller grip
    STATUS = 0x08  # query: answered with a status reply, changes nothing (also a ping)
    FRAME = 0x10  # TCP only: ask for one camera frame of the current state
    STATUS_REPLY = 0x81
    FRAME_REPLY = 0x90


MOVES = (Kind.ADVANCE, Kind.RETRACT, Kind.ROTATE)
REQUESTS = (Kind.ADVANCE, Kind.RETRACT, Kind.ROTATE, Kind.STOP, Kind.RESET, Kind.CLAMP, Kind.RELEASE, Kind.STATUS,
            Kind.FRAME)


class StatusFlag(IntFlag):
    """Bits of a status reply's flags."""

    DONE = 1  # the request was carried out completely
    ERROR = 2  # it was refused or failed; `error` says why
    STUCK = 4  # the drive sees the wire not following (the robot's own stuck detection)
    CLAMPED = 8  # the roller grip is closed
    STOPPED = 16  # a STOP is latched


class ErrorCode(IntEnum):
    """Why a request failed (status reply `error`; 0 = none)."""

    NONE = 0
    MALFORMED = 1  # bad magic, length, checksum or payload
    VERSION = 2  # the request's protocol version is not the robot's
    UNKNOWN_KIND = 3  # not a request kind this robot knows
    BAD_VALUE = 4  # distance/angle not finite, not positive, or above the robot's per-command maximum
    TRAVEL_LIMIT = 5  # the move would leave the drive's travel range
    NOT_CLAMPED = 6  # a move while the grip is open
    STOPPED = 7  # a move while a STOP is latched (send RESET)
    FAULT = 8  # the drive failed to carry out the move (motor fault; the virtual robot's physics failure)


ERROR_TEXT = {
    ErrorCode.NONE: "no error",
    ErrorCode.MALFORMED: "malformed message",
    ErrorCode.VERSION: "unsupported protocol version",
    ErrorCode.UNKNOWN_KIND: "unknown request kind",
    ErrorCode.BAD_VALUE: "value out of range",
    ErrorCode.TRAVEL_LIMIT: "travel limit reached",
    ErrorCode.NOT_CLAMPED: "roller grip open (send CLAMP)",
    ErrorCode.STOPPED: "stopped (send RESET)",
    ErrorCode.FAULT: "drive fault",
}

_VALUE = struct.Struct("<d")
_STATUS = struct.Struct("<HHIddd")  # flags, error, commands, inserted_mm, roll_deg, force_n
_FRAME = struct.Struct("<IIdHHB")  # frame_id, commands, time_s, width, height, encoding


class Encoding(IntEnum):
    """Image encoding of a frame reply."""

    JPEG = 1
    PNG = 2


MAX_PAYLOAD = {k: 0 for k in Kind}
MAX_PAYLOAD.update({Kind.ADVANCE: _VALUE.size, Kind.RETRACT: _VALUE.size, Kind.ROTATE: _VALUE.size,
                    Kind.STATUS_REPLY: _STATUS.size, Kind.FRAME_REPLY: _FRAME.size + MAX_FRAME_BYTES})


class ProtocolError(ValueError):
    """A message that is not valid protocol version 1 (with the error code a robot answers it with)."""

    def __init__(self, message: str, code: ErrorCode = ErrorCode.MALFORMED, seq: int | None = None,
                 kind: int | None = None) -> None:
        super().__init__(message)
        self.code = code
        self.seq = seq
        self.kind = kind


@dataclass(frozen=True)
class Request:
    """A request from the agent side; `value` is the distance (mm) or angle (deg) of a move, else None."""

    kind: Kind
    seq: int
    value: float | None = None


@dataclass(frozen=True)
class Status:
    """The robot's answer to a request: flags, error code, commands executed, position counters, force."""

    seq: int
    flags: StatusFlag
    error: ErrorCode = ErrorCode.NONE
    commands: int = 0  # moves carried out since power-on
    inserted_mm: float = 0.0  # translation counter at the roller, from the start position
    roll_deg: float = 0.0  # roll counter at the roller, from the start position
    force_n: float = math.nan  # largest drive force of the last move; NaN when the robot has no sensor

    @property
    def done(self) -> bool:
        return bool(self.flags & StatusFlag.DONE)

    @property
    def stuck(self) -> bool:
        return bool(self.flags & StatusFlag.STUCK)

    @property
    def ok(self) -> bool:
        return self.error == ErrorCode.NONE and not self.flags & StatusFlag.ERROR


@dataclass(frozen=True)
class Frame:
    """One camera image: its number, the commands executed when it was taken, time, size and encoded bytes."""

    seq: int
    frame_id: int
    commands: int
    time_s: float
    width: int
    height: int
    encoding: Encoding
    data: bytes


Message = Request | Status | Frame


def _pack(kind: int, seq: int, payload: bytes) -> bytes:
    head = HEADER.pack(MAGIC, VERSION, int(kind), int(seq) % SEQ_MOD, len(payload))
    body = head + payload
    return body + TRAILER.pack(zlib.crc32(body))


def encode(msg: Message) -> bytes:
    """The bytes of one message (a request, a status reply or a frame reply)."""
    if isinstance(msg, Request):
        kind = Kind(msg.kind)
        if kind not in REQUESTS:
            raise ValueError(f"{kind.name} is not a request kind")
        if kind in MOVES:
            if msg.value is None:
                raise ValueError(f"{kind.name} needs a value")
            return _pack(kind, msg.seq, _VALUE.pack(float(msg.value)))
        return _pack(kind, msg.seq, b"")
    if isinstance(msg, Status):
        payload = _STATUS.pack(int(msg.flags), int(msg.error), int(msg.commands) % SEQ_MOD, float(msg.inserted_mm),
                               float(msg.roll_deg), float(msg.force_n))
        return _pack(Kind.STATUS_REPLY, msg.seq, payload)
    if isinstance(msg, Frame):
        if len(msg.data) > MAX_FRAME_BYTES:
            raise ValueError(f"frame of {len(msg.data)} bytes exceeds {MAX_FRAME_BYTES}")
        head = _FRAME.pack(msg.frame_id % SEQ_MOD, msg.commands % SEQ_MOD, float(msg.time_s), msg.width, msg.height,
                           int(msg.encoding))
        return _pack(Kind.FRAME_REPLY, msg.seq, head + msg.data)
    raise TypeError(f"cannot encode {type(msg).__name__}")


@dataclass(frozen=True)
class Header:
    version: int
    kind: int
    seq: int
    length: int


def decode_header(data: bytes) -> Header:
    """Check magic, version, kind and the length bound of a message's first HEADER.size bytes."""
    if len(data) < HEADER.size:
        raise ProtocolError(f"message of {len(data)} bytes is shorter than the {HEADER.size}-byte header")
    magic, version, kind, seq, length = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise ProtocolError(f"bad magic {magic!r} (expected {MAGIC!r})")
    if version != VERSION:
        raise ProtocolError(f"protocol version {version}, this side speaks {VERSION}", ErrorCode.VERSION, seq, kind)
    try:
        k = Kind(kind)
    except ValueError:
        raise ProtocolError(f"unknown message kind 0x{kind:02x}", ErrorCode.UNKNOWN_KIND, seq, kind) from None
    if length > MAX_PAYLOAD[k]:
        raise ProtocolError(f"{k.name} payload of {length} bytes exceeds its maximum {MAX_PAYLOAD[k]}", seq=seq, kind=kind)
    return Header(version, kind, seq, length)


def decode(data: bytes) -> Message:
    """One whole message from bytes; ProtocolError (with the code to answer) for anything invalid."""
    h = decode_header(data)
    if len(data) != OVERHEAD + h.length:
        raise ProtocolError(f"message of {len(data)} bytes, its header announces {OVERHEAD + h.length}",
                            seq=h.seq, kind=h.kind)
    end = HEADER.size + h.length
    (crc,) = TRAILER.unpack_from(data, end)
    if crc != zlib.crc32(data[:end]):
        raise ProtocolError("checksum mismatch", seq=h.seq, kind=h.kind)
    payload = memoryview(data)[HEADER.size:end]
    kind = Kind(h.kind)
    if kind in MOVES:
        if h.length != _VALUE.size:
            raise ProtocolError(f"{kind.name} needs an 8-byte value, got {h.length} bytes", seq=h.seq, kind=h.kind)
        return Request(kind, h.seq, _VALUE.unpack(payload)[0])
    if kind in REQUESTS:
        if h.length:
            raise ProtocolError(f"{kind.name} takes no payload, got {h.length} bytes", seq=h.seq, kind=h.kind)
        return Request(kind, h.seq)
    if kind == Kind.STATUS_REPLY:
        if h.length != _STATUS.size:
            raise ProtocolError(f"status reply of {h.length} bytes (expected {_STATUS.size})", seq=h.seq, kind=h.kind)
        flags, error, commands, inserted, roll, force = _STATUS.unpack(payload)
        try:
            code = ErrorCode(error)
        except ValueError:
            raise ProtocolError(f"unknown error code {error}", seq=h.seq, kind=h.kind) from None
        return Status(h.seq, StatusFlag(flags & 0x1F), code, commands, inserted, roll, force)
    if h.length < _FRAME.size:
        raise ProtocolError(f"frame reply of {h.length} bytes is shorter than its {_FRAME.size}-byte head",
                            seq=h.seq, kind=h.kind)
    frame_id, commands, t, width, height, enc = _FRAME.unpack_from(payload)
    try:
        encoding = Encoding(enc)
    except ValueError:
        raise ProtocolError(f"unknown image encoding {enc}", seq=h.seq, kind=h.kind) from None
    if not (0 < width <= MAX_FRAME_SIDE and 0 < height <= MAX_FRAME_SIDE):
        raise ProtocolError(f"frame size {width}x{height} outside 1..{MAX_FRAME_SIDE}", seq=h.seq, kind=h.kind)
    return Frame(h.seq, frame_id, commands, t, width, height, encoding, bytes(payload[_FRAME.size:]))


def read_message(recv_exactly, max_payload: int | None = None) -> Message:
    """Read one message from a stream (TCP): `recv_exactly(n)` returns n bytes or raises.

    The header is checked before the payload is read, so a peer cannot make this side allocate more than
    the kind's maximum (or `max_payload`, when smaller).
    """
    head = recv_exactly(HEADER.size)
    h = decode_header(head)
    if max_payload is not None and h.length > max_payload:
        raise ProtocolError(f"payload of {h.length} bytes exceeds this side's maximum {max_payload}", seq=h.seq, kind=h.kind)
    return decode(head + recv_exactly(h.length + TRAILER.size))


def check_move_value(kind: Kind, value: float, max_distance_mm: float, max_angle_deg: float) -> str | None:
    """Why a move's value is refused (BAD_VALUE), or None: finite, distances > 0, within the per-command maxima."""
    if not math.isfinite(value):
        return f"{kind.name} value {value} is not finite"
    if kind in (Kind.ADVANCE, Kind.RETRACT):
        if not 0 < value <= max_distance_mm:
            return f"{kind.name} distance {value} mm outside (0, {max_distance_mm}]"
    elif not 0 < abs(value) <= max_angle_deg:
        return f"ROTATE angle {value} deg outside 0 < |a| <= {max_angle_deg}"
    return None
