"""The robot client against silent, lossy and misbehaving robots: clear timeouts, retries that never move
the wire twice, robot-side refusals, and a virtual robot that survives garbage."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest

from gwtool.errors import GwtoolError
from gwtool.robot import protocol as P
from gwtool.robot.client import RobotClient, RobotError, RobotTimeout, parse_robot_url
from gwtool.robot.protocol import ErrorCode, Kind

try:
    from gwtool.rodsim import Wire  # noqa: F401
except ImportError:
    pytest.skip("rodsim is not built", allow_module_level=True)

from gwtool.phantom.cache import load_cached  # noqa: E402
from gwtool.robot.virtual import VirtualRobot, VirtualRobotConfig  # noqa: E402


@pytest.fixture(scope="module")
def phantom():
    return load_cached("lad2d")


def test_urls():
    assert str(parse_robot_url("robot://10.0.0.2:7000")) == "robot://10.0.0.2:7000"
    assert parse_robot_url("robot+tcp://host").port == 5005
    for bad in ("http://x:1", "robot://", "robot://h:99999", "10.0.0.2:7000"):
        with pytest.raises(GwtoolError):
            parse_robot_url(bad)


def test_silent_udp_port_times_out_with_a_clear_error():
    silent = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    silent.bind(("127.0.0.1", 0))  # receives, never answers
    port = silent.getsockname()[1]
    try:
        client = RobotClient(f"robot://127.0.0.1:{port}", timeout_s=0.1, retries=2)
        t0 = time.monotonic()
        with pytest.raises(RobotTimeout) as info:
            client.advance(0.4)
        elapsed = time.monotonic() - t0
        msg = str(info.value)
        assert f"robot://127.0.0.1:{port}" in msg and "ADVANCE" in msg and "3 tries" in msg
        assert 0.3 <= elapsed < 2.0
        # The robot saw the same request three times (same sequence number), as the protocol says.
        silent.settimeout(0.5)
        seqs = {P.decode(silent.recv(512)).seq for _ in range(3)}
        assert len(seqs) == 1
        client.close()
    finally:
        silent.close()


def test_nothing_listening_and_silent_tcp_time_out():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens here now (ICMP port unreachable)
    with pytest.raises(RobotTimeout, match="did not answer STATUS"):
        RobotClient(f"robot://127.0.0.1:{port}", timeout_s=0.05, retries=1).status()
    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listener.bind(("127.0.0.1", 0))
    listener.listen(1)  # accepts (the kernel does), never answers
    try:
        with pytest.raises(RobotTimeout, match="robot\\+tcp://"):
            RobotClient(f"robot+tcp://127.0.0.1:{listener.getsockname()[1]}", timeout_s=0.1, retries=1).status()
    finally:
        listener.close()


def test_corrupted_and_stale_replies_are_ignored():
    """A fake robot first answers garbage and a reply to another sequence number, then the real status."""
    srv = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    srv.bind(("127.0.0.1", 0))

    def serve():
        data, peer = srv.recvfrom(512)
        req = P.decode(data)
        srv.sendto(b"GW\x01garbage", peer)
        srv.sendto(P.encode(P.Status(req.seq - 1, P.StatusFlag.DONE, commands=999)), peer)
        good = P.encode(P.Status(req.seq, P.StatusFlag.DONE | P.StatusFlag.CLAMPED, commands=1, inserted_mm=0.4))
        srv.sendto(good[:-1] + bytes([good[-1] ^ 0xFF]), peer)  # bad checksum
        srv.sendto(good, peer)

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    try:
        st = RobotClient(f"robot://127.0.0.1:{srv.getsockname()[1]}", timeout_s=1.0, retries=0).advance(0.4)
        assert (st.commands, st.inserted_mm) == (1, 0.4)
    finally:
        t.join(2)
        srv.close()


@pytest.mark.parametrize("transport", ["robot", "robot+tcp"])
def test_lossy_link_every_command_exactly_once(phantom, transport):
    cfg = VirtualRobotConfig(drop_rate=0.4 if transport == "robot" else 0.0)
    with VirtualRobot(phantom, seed=0, config=cfg) as robot:
        client = RobotClient(f"{transport}://127.0.0.1:{robot.port}", timeout_s=0.15, retries=8)
        client.reset()
        for _ in range(10):
            client.advance(0.4)
        st = client.rotate(33.0)
        # 11 moves reached the wire, no retry moved it twice.
        assert st.commands == robot.commands == 11
        assert st.inserted_mm == pytest.approx(4.0) and st.roll_deg == pytest.approx(33.0)
        assert robot.sim.wire.inserted_mm == pytest.approx(4.0)
        client.close()


def test_robot_side_refusals(phantom):
    with VirtualRobot(phantom, seed=0, config=VirtualRobotConfig(travel_mm=(-1.0, 1.0))) as robot:
        c = RobotClient(robot.url, timeout_s=0.5)
        assert c.status().flags & P.StatusFlag.CLAMPED
        with pytest.raises(RobotError, match="value out of range") as info:
            c.advance(50.0)  # above the per-command maximum
        assert info.value.code == ErrorCode.BAD_VALUE
        c.advance(0.8)
        with pytest.raises(RobotError, match="travel limit"):
            c.advance(0.4)
        c.release()
        with pytest.raises(RobotError, match="grip open"):
            c.retract(0.4)
        c.clamp()
        c.stop()
        with pytest.raises(RobotError, match="stopped") as info:
            c.rotate(33.0)
        assert info.value.status.flags & P.StatusFlag.STOPPED
        st = c.reset()  # clears the stop and goes back to the start
        assert (st.inserted_mm, st.roll_deg) == (0.0, 0.0) and not st.flags & P.StatusFlag.STOPPED
        assert robot.sim.wire.inserted_mm == pytest.approx(0.0) and robot.commands == 1
        c.close()


def test_virtual_robot_survives_garbage_on_both_transports(phantom):
    rng = np.random.default_rng(0)
    with VirtualRobot(phantom, seed=0) as robot:
        udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        udp.settimeout(0.5)
        for n in (0, 3, 12, 40, 300, 2000):
            udp.sendto(bytes(rng.integers(0, 256, n, dtype=np.uint8)), (robot.host, robot.port))
        # A wrong version gets an error status naming its sequence number.
        head = P.HEADER.pack(P.MAGIC, 9, Kind.STATUS, 4242, 0)
        import zlib

        udp.sendto(head + P.TRAILER.pack(zlib.crc32(head)), (robot.host, robot.port))
        reply = P.decode(udp.recv(512))
        assert (reply.seq, reply.error) == (4242, ErrorCode.VERSION)
        # FRAME is refused over UDP (a frame does not fit a datagram).
        udp.sendto(P.encode(P.Request(Kind.FRAME, 5)), (robot.host, robot.port))
        assert P.decode(udp.recv(512)).error == ErrorCode.UNKNOWN_KIND
        udp.close()
        tcp = socket.create_connection((robot.host, robot.port), timeout=2)
        tcp.sendall(P.HEADER.pack(P.MAGIC, 1, Kind.ADVANCE, 7, 1 << 30))  # absurd length: answered, then hung up
        reply = P.decode(tcp.recv(512))
        assert (reply.seq, reply.error) == (7, ErrorCode.MALFORMED)
        assert tcp.recv(10) == b""
        tcp.close()
        assert robot.malformed >= 7
        # Still serving.
        st = RobotClient(robot.url).advance(0.4)
        assert st.ok and st.commands == 1
