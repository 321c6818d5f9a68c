"""Only the recorder's own page may drive it (HTTP level; tests/test_recorder_browser.py does the same in
chromium): a foreign Host is refused (DNS rebinding), every POST needs the page's Origin and session
token, idle connections are closed and the number of open connections (threads) is bounded."""

from __future__ import annotations

import http.client
import json
import socket
import threading
import time

import pytest

from gwtool.recorder.server import RecorderServer
from gwtool.recorder.session import RecordingSession

TARGETS = ["prox-main", "prox-side"]


@pytest.fixture(scope="module")
def env():
    from gwtool.env import GuidewireEnv

    e = GuidewireEnv(phantom="lad2d", targets=TARGETS, seed=0, render_mode="rgb_array", max_steps=5)
    yield e
    e.close()


@pytest.fixture()
def served(env, tmp_path):
    session = RecordingSession(env, tmp_path / "demos", TARGETS, episodes_per_target=1, seed=1)
    server = RecorderServer(session, port=0, idle_timeout_s=1.0, max_connections=8).start_background()
    yield session, server
    server.stop()


def _request(server, method, path, headers, body=None):
    host, port = server.server_address[:2]
    conn = http.client.HTTPConnection(host, port, timeout=10)
    try:
        conn.putrequest(method, path, skip_host=True, skip_accept_encoding=True)
        for k, v in headers.items():
            conn.putheader(k, v)
        data = b"" if body is None else body.encode()
        if method == "POST":
            conn.putheader("Content-Length", str(len(data)))
        conn.endheaders(data if method == "POST" else None)
        res = conn.getresponse()
        return res.status, res.getheaders(), res.read()
    finally:
        conn.close()


def _own(server):
    port = server.server_address[1]
    return {"Host": f"127.0.0.1:{port}", **server.client_headers()}


@pytest.mark.parametrize("change, refusal", [
    ({"Origin": None}, "cross-origin request refused (Origin None)"),
    ({"Origin": "http://evil.test"}, "cross-origin request refused"),
    ({"Origin": "null"}, "cross-origin request refused"),
    ({"Origin": "https://127.0.0.1:{port}"}, "cross-origin request refused"),
    ({"Origin": "http://127.0.0.1:{other}"}, "cross-origin request refused"),
    ({"X-Gwtool-Token": None}, "missing or wrong session token"),
    ({"X-Gwtool-Token": "guess"}, "missing or wrong session token"),
    ({"Host": "evil.test:{port}", "Origin": "http://evil.test:{port}"}, "is not this recorder's address"),
])
def test_state_changing_requests_need_the_pages_origin_and_token(served, change, refusal):
    session, server = served
    port = server.server_address[1]
    headers = _own(server)
    for k, v in change.items():
        if v is None:
            headers.pop(k)
        else:
            headers[k] = v.format(port=port, other=port + 1)
    for path, body in (("/api/start", "{}"), ("/api/command", '{"action": "forward"}'), ("/api/finish", "")):
        # a cross-site <form enctype="text/plain"> sends exactly such a body
        status, _, raw = _request(server, "POST", path, {**headers, "Content-Type": "text/plain"}, body)
        assert status == 403 and refusal in json.loads(raw)["error"]
    assert not session.running and session.state()["step"] == 0 and not session.finished.is_set()
    assert not session.out_dir.exists()  # no episode file, aborted or not
    assert server.refused == 3
    status, _, raw = _request(server, "POST", "/api/start", _own(server), "{}")  # the page itself is served
    assert status == 200 and json.loads(raw)["status"] == "running"


@pytest.mark.parametrize("host", ["evil.test:{port}", "127.0.0.1:{other}", "127.0.0.1", "localhost.evil.test:{port}",
                                  "user@127.0.0.1:{port}", ""])
def test_foreign_host_is_refused_on_every_page(served, host):
    _, server = served
    port = server.server_address[1]
    host = host.format(port=port, other=port + 1)
    for path in ("/", "/app.js", "/api/state", "/api/view.png"):
        status, _, raw = _request(server, "GET", path, {"Host": host})
        assert status == 403 and b"is not this recorder's address" in raw
        assert server.token.encode() not in raw  # the page with its token goes only to its own address


def test_own_host_names_are_served_with_the_token_and_no_framing(served):
    _, server = served
    port = server.server_address[1]
    for host in (f"127.0.0.1:{port}", f"localhost:{port}", f"LOCALHOST:{port}"):
        status, headers, raw = _request(server, "GET", "/", {"Host": host})
        assert status == 200 and f'content="{server.token}"'.encode() in raw
        assert dict(headers)["X-Frame-Options"] == "DENY"
        assert "frame-ancestors 'none'" in dict(headers)["Content-Security-Policy"]
        assert dict(headers)["X-Content-Type-Options"] == "nosniff"
    assert server.refused == 0


def test_wildcard_bind_accepts_ip_literals_and_its_names_only(env, tmp_path):
    session = RecordingSession(env, tmp_path / "d", TARGETS, episodes_per_target=1, seed=1)
    server = RecorderServer(session, host="0.0.0.0", port=0)
    try:
        port = server.server_address[1]
        assert server.is_own_host(f"127.0.0.1:{port}") and server.is_own_host(f"192.168.7.9:{port}")
        assert server.is_own_host(f"{socket.gethostname()}:{port}") and server.is_own_host(f"[::1]:{port}")
        assert not server.is_own_host(f"evil.test:{port}") and not server.is_own_host(f"127.0.0.1:{port + 1}")
    finally:
        server.server_close()


def test_idle_connections_time_out_and_connections_are_bounded(served):
    session, server = served
    threads0 = threading.active_count()
    socks = [socket.create_connection(server.server_address[:2], timeout=10) for _ in range(300)]
    try:
        time.sleep(0.2)
        assert threading.active_count() - threads0 <= 8  # one thread per served connection, 8 at most
        t0 = time.monotonic()
        outcomes = []
        for s in socks:  # each is refused at once (503) or served and closed when idle for 1 s
            s.settimeout(10)
            head = s.recv(64)
            outcomes.append("503" if head.startswith(b"HTTP/1.1 503 ") else "closed" if head == b"" else head)
        assert set(outcomes) == {"503", "closed"} and outcomes.count("closed") >= 8
        assert time.monotonic() - t0 < 8
    finally:
        for s in socks:
            s.close()
    deadline = time.monotonic() + 5
    while threading.active_count() > threads0 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert threading.active_count() <= threads0
    status, _, raw = _request(server, "GET", "/api/state", _own(server))  # still serving
    assert status == 200 and json.loads(raw)["status"] == "ready"


def test_a_slow_request_times_out(served):
    _, server = served
    s = socket.create_connection(server.server_address[:2], timeout=10)
    try:
        s.sendall(b"POST /api/start HTTP/1.1\r\nHost: 127.0.0.1\r\n")  # headers never finished
        s.settimeout(5)
        t0 = time.monotonic()
        assert s.recv(64) == b""
        assert 0.8 < time.monotonic() - t0 < 5
    finally:
        s.close()
    assert not server.session.running
