"""Robot protocol v1 codec: every message kind round-trips bit-exactly; malformed bytes are rejected with the
right error code and never crash the decoder or the virtual robot."""

from __future__ import annotations

import math
import struct
import zlib

import numpy as np
import pytest

from gwtool.robot import protocol as P
from gwtool.robot.protocol import ErrorCode, Kind, StatusFlag


def _frame_bytes(kind: int, seq: int, payload: bytes, version: int = P.VERSION, magic: bytes = P.MAGIC,
                 length: int | None = None) -> bytes:
    head = struct.pack("<2sBBII", magic, version, kind, seq, len(payload) if length is None else length)
    return head + payload + struct.pack("<I", zlib.crc32(head + payload))


@pytest.mark.parametrize("kind,value", [(Kind.ADVANCE, 0.4), (Kind.RETRACT, 0.4), (Kind.ROTATE, -33.0),
                                        (Kind.STOP, None), (Kind.RESET, None), (Kind.CLAMP, None),
                                        (Kind.RELEASE, None), (Kind.STATUS, None), (Kind.FRAME, None)])
def test_requests_round_trip(kind, value):
    for seq in (0, 1, 2**31, 2**32 - 1):
        data = P.encode(P.Request(kind, seq, value))
        assert len(data) == P.OVERHEAD + (8 if value is not None else 0) <= P.MAX_DATAGRAM
        assert P.decode(data) == P.Request(kind, seq, value)
    assert P.encode(P.Request(kind, 2**32 + 5, value)) == P.encode(P.Request(kind, 5, value))  # seq wraps mod 2^32


def test_status_and_frame_round_trip():
    st = P.Status(77, StatusFlag.DONE | StatusFlag.CLAMPED | StatusFlag.STUCK, ErrorCode.NONE, 12345, 12.4, -66.0, 0.0371)
    data = P.encode(st)
    assert len(data) == P.OVERHEAD + 32 and P.decode(data) == st
    got = P.decode(P.encode(P.Status(3, StatusFlag.ERROR, ErrorCode.TRAVEL_LIMIT)))
    assert got.error == ErrorCode.TRAVEL_LIMIT and not got.ok and not got.done and math.isnan(got.force_n)
    img = bytes(np.random.default_rng(0).integers(0, 256, 5000, dtype=np.uint8))
    fr = P.Frame(9, 41, 17, 1234.5, 640, 480, P.Encoding.JPEG, img)
    assert P.decode(P.encode(fr)) == fr


def test_malformed_messages_get_the_right_error_code():
    good = P.encode(P.Request(Kind.ADVANCE, 10, 0.4))
    cases = {
        "short": (good[:7], ErrorCode.MALFORMED, None),
        "magic": (b"XX" + good[2:], ErrorCode.MALFORMED, None),
        "crc": (good[:-1] + bytes([good[-1] ^ 1]), ErrorCode.MALFORMED, 10),
        "payload bit": (good[:13] + bytes([good[13] ^ 0x10]) + good[14:], ErrorCode.MALFORMED, 10),
        "truncated": (good[:-3], ErrorCode.MALFORMED, 10),
        "trailing": (good + b"\0", ErrorCode.MALFORMED, 10),
        "version": (_frame_bytes(Kind.ADVANCE, 10, struct.pack("<d", 0.4), version=2), ErrorCode.VERSION, 10),
        "kind": (_frame_bytes(0x55, 10, b""), ErrorCode.UNKNOWN_KIND, 10),
        "move without value": (_frame_bytes(Kind.ADVANCE, 10, b""), ErrorCode.MALFORMED, 10),
        "stop with payload": (_frame_bytes(Kind.STOP, 10, b"abcd"), ErrorCode.MALFORMED, 10),
        "status wrong size": (_frame_bytes(Kind.STATUS_REPLY, 10, b"\0" * 31), ErrorCode.MALFORMED, 10),
        "unknown error code": (_frame_bytes(Kind.STATUS_REPLY, 10, struct.pack("<HHIddd", 2, 99, 0, 0, 0, 0)),
                               ErrorCode.MALFORMED, 10),
        "frame encoding": (_frame_bytes(Kind.FRAME_REPLY, 10, struct.pack("<IIdHHB", 1, 1, 0.0, 4, 4, 7)),
                           ErrorCode.MALFORMED, 10),
        "frame size": (_frame_bytes(Kind.FRAME_REPLY, 10, struct.pack("<IIdHHB", 1, 1, 0.0, 0, 4, 1)),
                       ErrorCode.MALFORMED, 10),
    }
    for name, (data, code, seq) in cases.items():
        with pytest.raises(P.ProtocolError) as info:
            P.decode(data)
        assert (info.value.code, info.value.seq) == (code, seq), name


def test_stream_reader_checks_the_length_before_reading_the_payload():
    # A header announcing 4 GiB: rejected from the 12 header bytes alone, nothing more is read.
    head = struct.pack("<2sBBII", P.MAGIC, P.VERSION, Kind.FRAME_REPLY, 1, 2**32 - 1)
    asked = []

    def recv(n):
        asked.append(n)
        if len(asked) > 1:
            raise AssertionError("read past a rejected header")
        return head

    with pytest.raises(P.ProtocolError, match="exceeds its maximum"):
        P.read_message(recv)
    assert asked == [P.HEADER.size]
    # A caller's own tighter bound (the client expects a status reply, not a 16 MiB frame).
    big = P.encode(P.Frame(1, 1, 1, 0.0, 8, 8, P.Encoding.PNG, b"x" * 1000))
    buf = memoryview(big)
    pos = [0]

    def recv2(n):
        out = bytes(buf[pos[0]: pos[0] + n])
        pos[0] += n
        return out

    with pytest.raises(P.ProtocolError, match="this side's maximum 32"):
        P.read_message(recv2, max_payload=32)


def test_move_values_are_checked():
    assert P.check_move_value(Kind.ADVANCE, 0.4, 5.0, 90.0) is None
    assert P.check_move_value(Kind.ROTATE, -33.0, 5.0, 90.0) is None
    for kind, v in [(Kind.ADVANCE, 0.0), (Kind.ADVANCE, -0.4), (Kind.RETRACT, 6.0), (Kind.ADVANCE, math.nan),
                    (Kind.ROTATE, 0.0), (Kind.ROTATE, 91.0), (Kind.ROTATE, math.inf)]:
        assert P.check_move_value(kind, v, 5.0, 90.0), (kind, v)


def test_random_and_mutated_bytes_never_escape_as_anything_but_protocol_errors():
    rng = np.random.default_rng(1)
    valid = [P.encode(P.Request(k, 5, 1.0 if k in P.MOVES else None)) for k in P.REQUESTS]
    valid += [P.encode(P.Status(5, StatusFlag.DONE)), P.encode(P.Frame(5, 1, 1, 0.0, 2, 2, P.Encoding.PNG, b"ab"))]
    n_ok = 0
    for i in range(3000):
        if i % 2:
            data = bytes(rng.integers(0, 256, int(rng.integers(0, 80)), dtype=np.uint8))
        else:
            data = bytearray(valid[i % len(valid)])
            for _ in range(int(rng.integers(1, 4))):
                data[int(rng.integers(len(data)))] ^= 1 << int(rng.integers(8))
            data = bytes(data)
        try:
            P.decode(data)
            n_ok += 1
        except P.ProtocolError:
            pass
    assert n_ok == 0  # every flipped bit is caught (by the checksum at the latest)
